"""The review page in a real Chromium (Debian's /usr/bin/chromium, driven by playwright: no browser
download), opened from file:// as a rater would: the pair video plays, keys and buttons vote, a reload
keeps the votes, the downloaded ballot is byte for byte gazeiga's ballot and closes the round through
`ingest` and `advance`; the bad states (a missing pair file, nothing to download); the layout at
1280x720 and on a phone."""

import shutil
import time
from pathlib import Path

import pytest

from conftest import TINY, copy_run, invoke, new_run
from gazeiga.formats.ballot_csv import ballot_text
from gazeiga.review.page import embedded_data, folder_name
from gazeiga.review.run import Run

pytestmark = [pytest.mark.gl, pytest.mark.browser, pytest.mark.timeout(600)]
VIDEO = "() => { const v = document.querySelector('video'); return {ready: v.readyState, t: v.currentTime, " \
        "error: v.error && v.error.code, paused: v.paused, rate: v.playbackRate, hidden: v.hidden, " \
        "match: v.dataset.match}; }"


def review_page(run_dir, rater="ann"):
    """`gazeiga review` for `rater`; the page's file URL and its embedded data."""
    invoke("review", run_dir, "--rater", rater)
    run = Run(run_dir)
    folder = run.layout.review / folder_name(run.open_round(), rater)
    return (folder / "index.html").as_uri(), embedded_data(folder / "index.html")


def wait_playing(page, match):
    """The video of `match` is loaded (readyState >= 3), free of media errors, and its time advances."""
    page.wait_for_function("m => { const v = document.querySelector('video'); return v.dataset.match === String(m) "
                           "&& v.readyState >= 3 && v.currentTime > 0.1; }", arg=match, timeout=15000)
    before = page.evaluate(VIDEO)
    page.wait_for_timeout(300)
    after = page.evaluate(VIDEO)
    assert after["error"] is None and not after["paused"] and after["t"] != before["t"], (before, after)
    return after


def progress(page):
    return page.text_content("#progress")


def download(page, folder):
    with page.expect_download() as info:
        page.click("#download")
    path = folder / info.value.suggested_filename
    info.value.save_as(path)
    return path


def test_a_rater_votes_reloads_downloads_and_the_round_closes(rendered_round, tmp_path, open_page):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    started = time.perf_counter()
    url, _ = review_page(run_dir)
    page = open_page(url)
    assert page.text_content("#round-info").startswith("Run \u201crun\u201d \u00b7 generation 1, round 1 (g000-r1) "
                                                       "\u00b7 rater ann")
    assert progress(page) == "Match 1 of 4 \u00b7 0 of 4 rated"
    wait_playing(page, 1)
    page.click("#play")  # pause and play again
    assert page.evaluate(VIDEO)["paused"] and page.text_content("#play") == "Play"
    page.click("#play")
    page.click("#slow")
    assert page.evaluate(VIDEO)["rate"] == 0.5 and page.get_attribute("#slow", "aria-pressed") == "true"
    page.wait_for_timeout(1200)
    page.focus("#scrub")
    page.keyboard.press("Home")  # scrub back to the start; arrows on the slider scrub, not navigate
    page.keyboard.press("ArrowRight")
    state = page.evaluate(VIDEO)
    assert state["match"] == "1" and state["t"] < 0.6, state

    page.keyboard.press("1")  # keys vote (and move on)
    assert progress(page) == "Match 2 of 4 \u00b7 1 of 4 rated"
    assert wait_playing(page, 2)["rate"] == 0.5  # the slower speed stays on
    page.get_by_role("button", name="A more suitable").click()  # and so do the buttons
    assert progress(page) == "Match 3 of 4 \u00b7 2 of 4 rated"

    page.reload()  # votes and place are kept
    assert progress(page) == "Match 3 of 4 \u00b7 2 of 4 rated"
    page.keyboard.press("ArrowLeft")
    assert progress(page).startswith("Match 2 of 4")
    assert page.text_content("#answer-now") == "Your answer: A more suitable"
    assert page.get_attribute("button[data-code='A-2']", "aria-pressed") == "true"
    page.keyboard.press("ArrowRight")
    comment = 'Head turns late, "stiff"; =SUM(A1)\n</script><!-- <b>x</b>'
    page.fill("#comment", comment)
    page.type("#comment", " 1 s")  # typing a comment never votes or skips
    assert progress(page) == "Match 3 of 4 \u00b7 2 of 4 rated"
    page.keyboard.press("Escape")
    page.keyboard.press("4")
    page.keyboard.press("s")  # the last match: skipping stays
    assert progress(page) == "Match 4 of 4 \u00b7 3 of 4 rated"
    assert page.text_content("#message") == "This is the last match."

    votes = {1: ("A-1", ""), 2: ("A-2", ""), 3: ("B-1", comment + " 1 s")}
    partial = download(page, tmp_path)
    assert partial.name == "run-g000-r1-ann.csv"
    assert partial.read_bytes() == ballot_text(Run(run_dir).open_round(), "ann", votes).encode()
    page.get_by_role("button", name="B more suitable").click()
    votes[4] = ("B-2", "")
    ballot = download(page, tmp_path)
    elapsed = time.perf_counter() - started
    print(f"\nreview -> downloaded ballot (4 matches, in Chromium): {elapsed:.2f} s")
    assert page.text_content("#message").startswith("Saved run-g000-r1-ann.csv (4 of 4 rated)")
    assert ballot.read_bytes() == ballot_text(Run(run_dir).open_round(), "ann", votes).encode()
    assert page.problems == []
    bob, _ = review_page(run_dir, "bob")  # file:// pages share one origin: answers are kept per rater
    page.goto(bob)
    assert progress(page) == "Match 1 of 4 \u00b7 0 of 4 rated"

    assert "recorded 4 votes" in invoke("ingest", run_dir, ballot).output
    assert "ballots back: ann (4 of 4 matches: run-g000-r1-ann.csv)" in invoke("status", run_dir).output
    assert "closed generation 1 round 1" in invoke("advance", run_dir, "--no-render").output
    again = invoke("ingest", run_dir, ballot, ok=False)  # the page of a closed round
    assert again.exit_code == 1 and "this row's round is closed (generation 1 round 1" in again.output


COMMENTS = ["=1+2", "-x", "@SUM(A1)", "\tTab", "\rCR first", "a,b", 'say "hi"', "two\nlines",
            "crlf\r\nend", "'=quoted", " padded ", "\u65e5\u672c\u8a9e \U0001F642", "</script><!--", "+", "", "ok"]


def test_the_downloaded_ballot_is_gazeigas_byte_for_byte_whatever_the_comments(rendered_round, tmp_path, open_page):
    """Answers kept in the browser (as the page stores them) with every kind of cell a CSV writer or a
    spreadsheet treats specially, and a rater name made to look like a formula."""
    run_dir = copy_run(rendered_round, tmp_path / "run")
    rater = '@ann "the, rater" </script>'
    url, data = review_page(run_dir, rater)
    page = open_page(url)
    open_round = Run(run_dir).open_round()
    codes = ["A-1", "A-2", "B-2", "B-1", ""]
    for batch in range(4):
        comments = {m: COMMENTS[4 * batch + m - 1] for m in range(1, 5)}
        votes = {m: codes[(batch + m) % 5] for m in range(1, 5)}
        saved = {"at": 0, "votes": {m: v for m, v in votes.items() if v}, "comments": comments}
        page.evaluate("([key, saved]) => localStorage.setItem(key, JSON.stringify(saved))",
                      [data["storage_key"], saved])
        page.reload()
        ballot = download(page, tmp_path)
        assert ballot.read_bytes() == ballot_text(open_round, rater, {m: (votes[m], comments[m])
                                                                      for m in votes}).encode(), batch
    assert page.text_content("#round-info").endswith("rater " + rater + " \u00b7 A is the clip on the left, "
                                                                        "B on the right.")
    assert page.problems == []
    assert "recorded" in invoke("ingest", run_dir, ballot).output


def test_a_run_name_holding_a_carriage_return_quotes_every_row_as_gazeiga_does(rendered_round, tmp_path, open_page):
    run_dir = new_run(tmp_path, *TINY, name='trial\r=1,"x"')
    for folder in ("clips", "pairs"):  # the same seed and settings render the same files
        shutil.copytree(rendered_round / folder, run_dir / folder, dirs_exist_ok=True)
    url, data = review_page(run_dir)
    assert all(m["cr"] for m in data["matches"])
    page = open_page(url)
    page.keyboard.press("2")
    page.fill("#comment", "fine, I think")
    ballot = download(page, tmp_path)
    expected = ballot_text(Run(run_dir).open_round(), "ann", {1: ("A-2", ""), 2: ("", "fine, I think")})
    assert ballot.read_bytes() == expected.encode() and expected.split("\n")[2].startswith('"trial\r=1,""x""#')
    assert "recorded 1 vote" in invoke("ingest", run_dir, ballot).output
    assert page.problems == []


def test_a_missing_pair_file_and_nothing_to_download(rendered_round, tmp_path, open_page):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    url, _ = review_page(run_dir)
    second = Path(Run(run_dir).open_round().videos[2]).name
    (Path(url.removeprefix("file://")).parent / second).unlink()  # lost on the way to the rater
    page = open_page(url)
    downloads = []
    page.on("download", lambda d: downloads.append(d))
    page.click("#download")
    assert page.text_content("#message").startswith("Nothing to download yet: rate at least one match first")
    page.wait_for_timeout(300)
    assert downloads == []
    wait_playing(page, 1)
    page.keyboard.press("ArrowRight")
    page.wait_for_selector("#missing", state="visible")
    assert page.text_content("#missing").startswith(f"The video of match 2 ({second}) cannot be played: it "
                                                    "is missing from this folder or damaged.")
    assert page.evaluate(VIDEO)["hidden"] and page.is_disabled("button[data-code='A-1']")
    page.keyboard.press("1")  # no vote on a match nobody could see
    assert progress(page) == "Match 2 of 4 \u00b7 0 of 4 rated"
    page.keyboard.press("s")
    assert not page.is_visible("#missing")
    wait_playing(page, 3)
    page.keyboard.press("ArrowLeft")
    assert page.is_visible("#missing") and progress(page).startswith("Match 2 of 4")
    assert page.problems == []


@pytest.mark.parametrize("viewport", [(1280, 720), (375, 667)], ids=["1280x720", "phone"])
def test_fits_the_screen_with_real_buttons_and_visible_focus(rendered_round, tmp_path, open_page, viewport):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    url, _ = review_page(run_dir)
    page = open_page(url, viewport)
    wait_playing(page, 1)
    boxes = page.evaluate("""() => [...document.querySelectorAll('button, textarea, input, video')].map(el => {
        const r = el.getBoundingClientRect();
        return {id: el.id || el.textContent, tag: el.tagName, left: r.left, right: r.right, top: r.top,
                bottom: r.bottom + scrollY, width: r.width, height: r.height}; })""")
    width, height, scroll_width = page.evaluate("() => [innerWidth, innerHeight, document.documentElement.scrollWidth]")
    assert scroll_width <= width  # nothing sideways
    for box in boxes:
        assert box["left"] >= 0 and box["right"] <= width, box
        if box["tag"] == "BUTTON":
            assert box["height"] >= 40 and box["width"] >= 44, box
    video = next(b for b in boxes if b["tag"] == "VIDEO")
    if viewport == (1280, 720):  # everything on one screen
        assert all(b["bottom"] <= height for b in boxes), [b for b in boxes if b["bottom"] > height]
        assert video["height"] >= 300
    else:
        assert video["width"] >= width - 40
    names = page.evaluate("() => [...document.querySelectorAll('button')].map(b => b.textContent.trim())")
    assert names == ["Pause", "0.5\u00d7 speed", "1A clearly more suitable", "2A more suitable", "3B more suitable",
                     "4B clearly more suitable", "\u2190 Previous", "Skip", "Next \u2192", "Download ballot"]
    for _ in range(4):  # keyboard focus reaches the first answer (after play, speed, slider) and shows a ring
        page.keyboard.press("Tab")
    focus = page.evaluate("""() => { const el = document.activeElement, s = getComputedStyle(el);
        return [el.dataset.code, el.matches(':focus-visible'), s.outlineStyle, parseFloat(s.outlineWidth)]; }""")
    assert focus[:3] == ["A-1", True, "solid"] and focus[3] >= 2
    assert page.problems == []
