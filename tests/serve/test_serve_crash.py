"""kill -9 the real server mid-vote and mid-render, start it again: every vote it acknowledged is in the
journal, the advance worker and its renders died with it, no half-written clip is taken as done, the
links are the same and the study goes on by itself."""

import concurrent.futures as cf
import http.client
import json
import time

import pytest
from serve_harness import Server, tiny_run, workers_of

from gazeiga.farm.jobs import is_finished
from gazeiga.review.rendering import clip_jobs
from gazeiga.review.run import Run

pytestmark = [pytest.mark.gl, pytest.mark.timeout(900)]


def journalled(run_dir) -> set:
    """(rater, match) of every vote in the journal."""
    return {(v["rater"], v["match"]) for line in (run_dir / "journal.jsonl").read_text().splitlines()
            if '"event":"votes"' in line for v in json.loads(line)["votes"]}


def test_kill_9_mid_vote_and_mid_render_then_the_study_goes_on(tmp_path):
    panel = [f"r{k:03d}" for k in range(150)]
    run_dir = tiny_run(tmp_path, quorum=len(panel) + 1)   # every vote of the panel counts (a quorum takes no more)
    srv = Server(run_dir, "ann", *panel)
    links = dict(srv.links)
    data = srv.state("ann")
    m1 = data["matches"][0]
    acknowledged = []

    def one(name):   # each of the panel votes once on match 1 (the round stays open) while the server is killed
        if srv.vote(name, m1, data)[0] == 200:
            acknowledged.append((name, 1))

    with cf.ThreadPoolExecutor(4) as pool:
        futures = [pool.submit(one, name) for name in panel]
        while len(acknowledged) < 10:
            time.sleep(0.01)
        srv.kill()                                          # mid-vote
        for f in futures:
            try:
                f.result()
            except (OSError, http.client.HTTPException):
                pass                                        # the requests in flight when it died (refused,
                                                            # reset, or cut after the headers: IncompleteRead)
    srv.log.close()
    assert len(acknowledged) < len(panel)                   # it was killed while votes were coming in
    assert set(acknowledged) <= journalled(run_dir)         # and every vote it acknowledged is in the journal

    srv = Server(run_dir, port=srv.port)                   # restarted: the same links work
    try:
        assert srv.links == links
        assert srv.state(panel[0])["serve"]["votes"] == {"1": "A-2"}
        everyone = ["ann", *panel]

        def all_vote(match, data):   # the whole panel answers (again: the same answer changes nothing)
            with cf.ThreadPoolExecutor(8) as pool:
                assert set(pool.map(lambda name: srv.vote(name, match, data)[0], everyone)) == {200}

        all_vote(m1, data)
        all_vote(data["matches"][1], data)                  # the round closes by itself: round 2 is rendered
        data = srv.wait_state("ann", lambda d: d["round"] == 2 and d["serve"]["phase"] == "open")
        run = Run(run_dir)
        assert run.pair_path(0, run.state.open_round.matches[1]).is_file()

        all_vote(data["matches"][0], data)                  # the final: generation 2 is bred, rendered
        srv.wait_state("ann", lambda d: d["serve"]["phase"] == "rendering", timeout_s=60)
        srv.kill()                                          # mid-render
        deadline = time.monotonic() + 20
        while workers_of(run_dir) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert workers_of(run_dir) == []                    # the worker (and its renders) died with the server
        srv.log.close()

        srv = Server(run_dir, port=srv.port)
        data = srv.wait_state("ann", lambda d: d["generation"] == 1 and d["serve"]["phase"] == "open")
        run = Run(run_dir)
        assert (run.state.current.number, run.state.open_round.number) == (1, 1)
        jobs = clip_jobs(run, list(run.state.current.individuals))
        assert all(is_finished(job) for job in jobs)        # every clip under its final name is whole
        assert all(run.pair_path(1, m).is_file() for m in run.state.open_round.matches.values())
    finally:
        srv.stop()
