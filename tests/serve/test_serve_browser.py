"""Raters on the real server in real Chromium pages (Debian's /usr/bin/chromium through playwright):
two raters at once on a quorum-1 run; each answer is recorded at once, a changed one replaces the
earlier, a vote on a match that closed while the rater watched is refused and the page says so, the
next round appears in both pages without a reload and with no other command, and a finished study
says thanks; the operator's page shows the panel."""

import re

import pytest
from serve_harness import Server, tiny_run

from gazeiga.review.run import Run

pytestmark = [pytest.mark.gl, pytest.mark.browser, pytest.mark.timeout(900)]


def playing(page, match):
    page.wait_for_function("m => { const v = document.querySelector('video'); return v.dataset.match === String(m) "
                           "&& v.readyState >= 3 && v.currentTime > 0.1 && !v.error; }", arg=match, timeout=30000)


def round_info(page):
    return page.text_content("#round-info")


def wait_round(page, generation, rnd, timeout=180000):
    page.wait_for_function("t => document.getElementById('round-info').textContent.includes(t) && "
                           "!document.getElementById('stage').hidden",
                           arg=f"generation {generation}, round {rnd} ", timeout=timeout)


def test_two_raters_vote_and_the_study_runs_itself_to_the_end(tmp_path, open_page):
    srv = Server(tiny_run(tmp_path), "ann", "bob")
    try:
        ann, bob = (open_page(srv.base + srv.links[r]) for r in ("ann", "bob"))
        for page in (ann, bob):
            assert round_info(page).startswith("Run \u201crun\u201d \u00b7 generation 1, round 1 (g000-r1)")
            assert page.is_hidden("#download-row") and page.text_content("#progress") == "Match 1 of 2 \u00b7 0 of 2 rated"
        playing(ann, 1)
        ann.click("#play")                                  # the player works as on the file page
        assert ann.evaluate("() => document.querySelector('video').paused")
        ann.click("#play")
        ann.click("#slow")
        assert ann.evaluate("() => document.querySelector('video').playbackRate") == 0.5

        bob.route(re.compile(r".*/state$"), lambda route: route.abort())   # bob's page hears nothing new
        ann.keyboard.press("1")                             # recorded at once
        ann.wait_for_function("() => document.getElementById('message').textContent.includes('recorded')")
        ann.keyboard.press("ArrowLeft")
        ann.keyboard.press("4")                             # a changed answer replaces the earlier one
        ann.wait_for_function("() => document.getElementById('message').textContent === 'Match 1: B clearly more "
                              "suitable recorded.'")
        votes = Run(srv.run_dir).state.open_round.votes
        assert [(v.rater, v.match, v.vote) for v in votes] == [("ann", 1, "B-1")]

        playing(bob, 1)
        bob.keyboard.press("s")                             # bob skips to match 2 and watches it
        ann.keyboard.press("2")                             # meanwhile ann's vote closes the round (quorum 1)
        ann.wait_for_function("() => document.getElementById('message').textContent.includes('recorded')")
        srv.wait_state("ann", lambda d: d["round"] == 2 or d["serve"]["phase"] != "open")
        bob.keyboard.press("3")                             # too late: refused, and the page says so
        bob.wait_for_function("() => document.getElementById('message').textContent.startsWith('Not recorded: match 2 "
                              "of generation 1 round 1 is closed')")
        assert "bob" not in {v.rater for g in Run(srv.run_dir).state.generations for r in g.rounds for v in r.votes}

        bob.unroute(re.compile(r".*/state$"))
        for page in (ann, bob):                             # round 2 appears without a reload
            wait_round(page, 1, 2)
            assert page.text_content("#progress") == "Match 1 of 1 \u00b7 0 of 1 rated"
        playing(bob, 1)
        bob.keyboard.press("2")                             # bob's answer closes the final: generation 2 is bred
        seen = set()
        for _ in range(600):                                # the page says what is happening meanwhile
            seen.add(ann.text_content("#served-status"))
            if "generation 2, round 1 " in round_info(ann) and not ann.is_hidden("#stage"):
                break
            ann.wait_for_timeout(100)
        wait_round(ann, 2, 1)
        assert any(re.search(r"being (rendered|prepared)", s or "") for s in seen), seen
        for rnd, matches in ((1, 2), (2, 1)):               # ann rates generation 2 to the end
            wait_round(ann, 2, rnd)
            for _ in range(matches):
                ann.keyboard.press("1")
                ann.wait_for_timeout(300)
        ann.wait_for_function("() => document.getElementById('served-status').textContent.includes('thank you')",
                              timeout=120000)
        assert ann.is_hidden("#stage") and Run(srv.run_dir).state.finished

        for _ in range(300):                                # the worker writes the export after the last step
            if srv.get(srv.operator + "status.json")[1]["export"]:
                break
            ann.wait_for_timeout(200)
        operator = open_page(srv.base + srv.operator)
        assert "finished after generation 2 of 2" in operator.text_content("#summary")
        rows = operator.locator("#raters tr").all_inner_texts()
        assert any(r.startswith("ann") for r in rows) and any(r.startswith("bob") for r in rows)
        assert operator.locator("#export a").count() >= 3
        assert operator.evaluate("() => document.querySelector('img').naturalWidth") == 640
        assert ann.problems == [] and bob.problems == [] and operator.problems == []
    finally:
        srv.stop()
