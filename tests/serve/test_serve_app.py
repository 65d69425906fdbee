"""The real server (`gazeiga serve` in a subprocess on 127.0.0.1) refusing what it must: each refused
request gets a 4xx and a short reason, and the run's journal is byte for byte what it was."""

import concurrent.futures as cf
import json

import pytest
from serve_harness import Server, tiny_run

from conftest import copy_run
from gazeiga.review.run import Run
from gazeiga.serve.tokens import TOKEN_BYTES, read_links

pytestmark = [pytest.mark.gl, pytest.mark.timeout(300)]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    return tiny_run(tmp_path_factory.mktemp("served"))


@pytest.fixture
def server(rendered, tmp_path):
    srv = Server(copy_run(rendered, tmp_path / "run"), "ann", "bob")
    yield srv
    srv.stop()


def test_every_refused_request_is_a_4xx_with_a_reason_and_changes_nothing(server):
    ann, data = server.links["ann"], server.state("ann")
    m1 = data["matches"][0]
    journal = (server.run_dir / "journal.jsonl").read_bytes()
    good = {"generation": data["generation"], "round": data["round"], "match": 1, "a": m1["a"], "b": m1["b"],
            "vote": "A-2"}
    json_post = {"Content-Type": "application/json", "Origin": server.base}

    def post(body, headers=json_post, path=ann + "vote"):
        return server.request("POST", path, body if isinstance(body, bytes) else json.dumps(body).encode(), headers)

    refused = {
        "a wrong token": server.get("/r/" + "x" * 32 + "/state"),
        "the operator's token on a rater's page": server.get(server.operator.replace("/o/", "/r/") + "state"),
        "a rater's token on the operator's page": server.get(ann.replace("/r/", "/o/") + "status.json"),
        "a path leaving the run": server.get(ann + "../../journal.jsonl"),
        "an encoded path leaving the run": server.get(ann + "%2e%2e%2f%2e%2e%2fjournal.jsonl"),
        "a run file by name": server.get(ann + "journal.jsonl"),
        "a pair by its file name": server.get(ann + Run(server.run_dir).open_round().videos[1]),
        "a folder": server.get("/r/"),
        "the root": server.get("/"),
        "a vote as another rater": post({**good, "rater": "bob"}),
        "a vote for another round": post({**good, "round": 2}),
        "a vote for another generation": post({**good, "generation": 1}),
        "a vote with the wrong individuals": post({**good, "a": m1["b"], "b": m1["a"]}),
        "a vote for no match": post({**good, "match": 9}),
        "junk": post(b"\x00\xffnot json at all"),
        "a JSON list": post([1, 2, 3]),
        "an unknown answer": post({**good, "vote": "C-3"}),
        "an unknown field": post({**good, "admin": True}),
        "an oversized body": post({**good, "comment": "x" * 8000}),
        "a cross-origin post": post(good, {"Content-Type": "application/json", "Origin": "http://evil.example"}),
        "a cross-site fetch": post(good, {**json_post, "Sec-Fetch-Site": "cross-site"}),
        "a post with no origin": post(good, {"Content-Type": "application/json"}),
        "a form post": post(b"vote=A-1", {"Content-Type": "application/x-www-form-urlencoded",
                                          "Origin": server.base}),
        "a GET of the vote": server.get(ann + "vote"),
    }
    for what, (status, reply) in refused.items():
        assert 400 <= status < 500, (what, status, reply)
        assert isinstance(reply, dict) and 0 < len(reply["error"]) < 120, (what, reply)
    assert refused["an oversized body"][0] == 413 and refused["a cross-origin post"][0] == 403
    assert refused["a vote for another round"][0] == 409 and "closed" in refused["a vote for another round"][1]["error"]
    assert (server.run_dir / "journal.jsonl").read_bytes() == journal

    assert post(good)[0] == 200                       # the same vote, as the page sends it, is taken
    assert post({**good, "vote": "B-1"})[0] == 200    # and a changed answer replaces it
    votes = Run(server.run_dir).state.open_round.votes
    assert [(v.rater, v.match, v.vote) for v in votes] == [("ann", 1, "B-1")]
    assert server.state("ann")["serve"]["votes"] == {"1": "B-1"}
    assert Run(server.run_dir).state.open_round.sources == {"ann": ["page"]}


def test_a_match_with_its_quorum_is_not_handed_out_and_a_vote_beyond_it_is_refused(server):
    """Quorum 1: once ann answered match 1, bob's page no longer shows it and his POST of it is a 409 that
    records nothing; ann changing her own answer is not a new vote and is taken."""
    data = server.state("bob")
    m1, m2 = data["matches"]
    assert server.vote("ann", m1, data, "A-2")[0] == 200
    assert [m["match"] for m in server.state("bob")["matches"]] == [2]        # only what needs bob's vote
    assert [m["match"] for m in server.state("ann")["matches"]] == [1, 2]     # ann's own answer, to change it
    journal = (server.run_dir / "journal.jsonl").read_bytes()
    status, reply = server.vote("bob", m1, data, "B-1")                      # bob's page was stale
    assert status == 409 and reply["error"] == ("match 1 of generation 1 round 1 is decided already: your answer "
                                                "was not recorded; the page shows what needs your vote next")
    assert (server.run_dir / "journal.jsonl").read_bytes() == journal
    assert server.vote("ann", m1, data, "B-2")[0] == 200                     # a change of her own answer
    votes = Run(server.run_dir).state.open_round.votes
    assert [(v.rater, v.match, v.vote) for v in votes] == [("ann", 1, "B-2")]
    assert server.vote("bob", m2, data, "A-1")[0] == 200


def test_a_token_is_rate_limited_and_links_stay_the_same_across_restarts(server):
    ann = server.links["ann"]
    with cf.ThreadPoolExecutor(8) as pool:   # 120 requests at once: more than a page ever sends
        statuses = list(pool.map(lambda _: server.get(ann + "state")[0], range(120)))
    assert 429 in statuses and 200 in statuses and set(statuses) == {200, 429}, statuses
    assert server.get(server.links["bob"] + "state")[0] == 200    # another token is not slowed down
    links = read_links(server.run_dir)
    assert all(len(t) >= TOKEN_BYTES * 4 // 3 for t in [links.operator, *links.raters.values()])
    server.stop()
    again = Server(server.run_dir, "cem")
    try:
        assert again.links["ann"] == ann and set(again.links) == {"ann", "bob", "cem"}
        assert again.get(ann + "state")[0] == 200
    finally:
        again.stop()


def test_a_rater_added_or_removed_while_the_server_runs(server):
    from conftest import invoke

    out = invoke("serve", server.run_dir, "--rater", "dan", "--remove-rater", "bob", "--links-only").output
    lines = dict(line.split() for line in out.splitlines())
    assert set(lines) == {"ann", "dan", "operator"}
    assert lines["dan"].startswith(server.base + "/r/")   # the running server's address, not the default port
    dan = lines["dan"].split(str(server.port), 1)[1]
    assert server.get(dan + "state")[0] == 200          # the running server reads the new links
    assert server.get(server.links["bob"] + "state")[0] == 404
    bad = invoke("serve", server.run_dir, "--remove-rater", "zed", "--links-only", ok=False)
    assert bad.exit_code == 1 and "no rater 'zed' to remove" in bad.output


def test_an_auto_quorum_hands_out_what_needs_a_vote_and_the_round_closes_once_decided(tmp_path):
    """--quorum auto, served: a clear first answer decides its match (nobody else is asked for it), a
    narrow one asks for a second, two that disagree for a third (the cap); the third closes the round and
    the server renders the next by itself."""
    srv = Server(tiny_run(tmp_path, quorum="auto"), "ann", "bob", "cy")
    try:
        data = srv.state("ann")
        m1, m2 = data["matches"]
        assert srv.vote("ann", m1, data, "A-1")[0] == 200                   # clear: decided on one vote
        assert srv.vote("ann", m2, data, "A-2")[0] == 200                   # narrow: another is needed
        assert [m["match"] for m in srv.state("bob")["matches"]] == [2]
        status, reply = srv.vote("bob", m1, data, "B-1")
        assert status == 409 and "decided already" in reply["error"]
        assert srv.vote("bob", m2, data, "B-2")[0] == 200                   # a split: a third is needed
        assert [m["match"] for m in srv.state("cy")["matches"]] == [2]
        assert Run(srv.run_dir).state.open_round.number == 1
        assert srv.vote("cy", m2, data, "A-2")[0] == 200                    # the cap: the round is decided
        data = srv.wait_state("cy", lambda d: d["round"] == 2 and d["serve"]["phase"] == "open")
        votes = Run(srv.run_dir).state.current.rounds[0].votes
        assert sorted((v.match, v.rater) for v in votes) == [(1, "ann"), (2, "ann"), (2, "bob"), (2, "cy")]
    finally:
        srv.stop()
