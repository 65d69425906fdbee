"""A real Chromium page on the real server when the network fails: the server goes away while the rater
answers (never shown as recorded; after it is back, page and journal agree without a reload), and a reply
lost after the vote was recorded (the page sends it again and the run holds it once)."""

import re

import pytest
from serve_harness import Server, tiny_run

from gazeiga.review.run import Run

pytestmark = [pytest.mark.gl, pytest.mark.browser, pytest.mark.timeout(600)]

# Every text #progress, #answer-now and #message showed, as the page changed it (not only when we looked).
WATCH = """() => { window.seen = [];
  const note = () => window.seen.push(['progress', 'answer-now', 'message'].map(id => document.getElementById(id).textContent));
  new MutationObserver(note).observe(document.body, { subtree: true, childList: true, characterData: true });
  note(); }"""


def votes_of(run_dir, rater):
    return {v.match: v.vote for v in Run(run_dir).state.open_round.votes if v.rater == rater}


def test_an_answer_given_while_the_server_is_away_is_never_shown_as_recorded(tmp_path, open_page):
    srv = Server(tiny_run(tmp_path, quorum=2), "ann", "bob")
    port = srv.port
    page = open_page(srv.base + srv.links["ann"])
    page.wait_for_function("() => document.getElementById('progress').textContent.includes('0 of 2 rated')")
    page.evaluate(WATCH)
    srv.kill()                                                   # the server goes away
    page.keyboard.press("1")
    page.wait_for_function("() => document.getElementById('message').textContent.startsWith('Not recorded')",
                           timeout=60000)
    assert page.is_visible("#message")                           # in served mode too
    page.keyboard.press("ArrowLeft")
    assert page.text_content("#answer-now") == "Not rated yet"
    seen = page.evaluate("() => window.seen")
    assert any(m.startswith("Match 1: sending A clearly more suitable") for _, _, m in seen)   # pending while sent
    assert not any("1 of 2 rated" in p or a.startswith("Your answer") or m.endswith("recorded.")
                   for p, a, m in seen), seen
    srv.log.close()

    srv = Server(srv.run_dir, port=port)                        # back: the page polls it, no reload
    try:
        assert votes_of(srv.run_dir, "ann") == {}
        page.keyboard.press("2")
        page.wait_for_function("() => document.getElementById('message').textContent === 'Match 1: A more suitable "
                               "recorded.'", timeout=30000)
        assert votes_of(srv.run_dir, "ann") == {1: "A-2"}
        srv.vote("ann", srv.state("ann")["matches"][0], srv.state("ann"), "B-1")   # changed elsewhere (a 2nd tab)
        page.wait_for_function("() => document.getElementById('progress').textContent.includes('1 of 2 rated')")
        page.keyboard.press("ArrowLeft")
        page.wait_for_function("() => document.getElementById('answer-now').textContent === "
                               "'Your answer: B clearly more suitable'", timeout=10000)
        assert page.problems == []
    finally:
        srv.stop()


def test_a_reply_lost_after_the_vote_was_recorded_is_sent_again_and_recorded_once(tmp_path, open_page):
    srv = Server(tiny_run(tmp_path, quorum=2), "ann", "bob")
    try:
        page = open_page(srv.base + srv.links["ann"])
        page.wait_for_function("() => document.getElementById('progress').textContent.includes('0 of 2 rated')")
        posts = []

        def lose_the_first_reply(route):
            posts.append(route.request.post_data)
            if len(posts) == 1:
                route.fetch()          # it reaches the server, which records it ...
                route.abort("connectionreset")   # ... and the reply is lost on the way back
            else:
                route.continue_()

        page.route(re.compile(r".*/vote$"), lose_the_first_reply)
        journal = srv.run_dir / "journal.jsonl"
        lines = len(journal.read_text().splitlines())
        page.keyboard.press("4")
        page.wait_for_function("() => document.getElementById('message').textContent === 'Match 1: B clearly more "
                               "suitable recorded.'", timeout=30000)
        assert len(posts) == 2 and posts[0] == posts[1]
        assert votes_of(srv.run_dir, "ann") == {1: "B-1"}
        assert len(journal.read_text().splitlines()) == lines + 1   # one vote, one line
        assert page.problems == []
    finally:
        srv.stop()
