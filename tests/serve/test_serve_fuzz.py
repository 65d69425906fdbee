"""Property-based fuzzing of the real server (hypothesis): random JSON bodies, field values and types,
paths, headers and methods, sent as raw HTTP. After every example the server answers a valid vote, no
answer is a 5xx but a declared one (503: busy or not answered in time), no request hangs, and at the end
every acknowledged vote is in the journal, which replays.

`make fuzz-serve` is the longer profile: GAZEIGA_FUZZ_EXAMPLES=10000 (a few hundred in `make test`)."""

import json
import os
import socket
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from serve_harness import HOST, Server, tiny_run

from gazeiga.review.run import Run

pytestmark = [pytest.mark.gl, pytest.mark.timeout(7200)]

EXAMPLES = int(os.environ.get("GAZEIGA_FUZZ_EXAMPLES", "250"))
PANEL = [f"p{k:02d}" for k in range(40)]    # voters of the probe votes (their rate limits spread)
FUZZERS = ["ann", *(f"f{k:02d}" for k in range(10))]   # whose links the random requests use
DECLARED_5XX = {503}
FIELDS = ["generation", "round", "match", "a", "b", "vote", "comment", "seconds", "rater"]

json_scalars = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70), st.floats(allow_nan=True),
                         st.text(max_size=30), st.sampled_from(["A-1", "A-2", "B-2", "B-1", "a-1", "", "\ud800"]))
json_values = st.recursive(json_scalars, lambda inner: st.lists(inner, max_size=4) |
                           st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12)


@st.composite
def vote_bodies(draw, base):
    """A vote body near a valid one: some fields dropped, some replaced by random JSON, some added."""
    body = dict(base)
    for key in draw(st.lists(st.sampled_from(FIELDS), max_size=4, unique=True)):
        if draw(st.booleans()):
            body.pop(key, None)
        else:
            body[key] = draw(json_values)
    body.update(draw(st.dictionaries(st.text(max_size=10), json_values, max_size=2)))
    return body


@st.composite
def requests_(draw, links: dict, base: dict, port: int) -> bytes:
    """One raw HTTP/1.1 request: a method, a path (a real or forged token, real or random tail), headers
    (content type in any case, origins, lengths that lie) and a body (JSON, near-valid votes or bytes)."""
    token = draw(st.sampled_from([*links.values(), "/r/" + "x" * 32 + "/", "/o/abc/", "/"]))
    tails = st.sampled_from(["state", "", "g000-r1-m1.mp4", "../journal.jsonl", "%2e%2e/run.toml", "status.json",
                             "fitness.png", "export/0", "export/-1"]) | \
        st.text(st.characters(min_codepoint=33, max_codepoint=126), max_size=20)
    tail = draw(tails) if draw(st.booleans()) else "vote"   # hypothesis favours False: most go to the vote
    path = (token + tail).replace(" ", "%20")
    method = draw(st.sampled_from(["POST"] * 6 + ["GET", "HEAD", "PUT", "DELETE", "OPTIONS", "PATCH", "BREW"]))
    kind = draw(st.sampled_from(["vote", "json", "bytes"]))
    if kind == "vote":
        body = json.dumps(draw(vote_bodies(base))).encode()
    elif kind == "json":
        body = json.dumps(draw(json_values)).encode()
    else:
        body = draw(st.binary(max_size=300))
    headers = {"Host": f"{HOST}:{port}"}
    ctype = draw(st.sampled_from(["application/json", "APPLICATION/JSON", "application/json; charset=utf-8",
                                  "text/plain", "multipart/form-data", None]))
    if ctype:
        headers["Content-Type"] = ctype
    origin = draw(st.sampled_from([f"http://{HOST}:{port}", "http://evil.example", "null", None]))
    if origin:
        headers["Origin"] = origin
    if draw(st.booleans()):
        headers["Sec-Fetch-Site"] = draw(st.sampled_from(["same-origin", "cross-site", "none", "x" * 40]))
    length = draw(st.sampled_from(["right", "right", "longer-body", "missing", "huge", "junk"]))
    if length == "right":
        headers["Content-Length"] = str(len(body))
    elif length == "longer-body":
        headers["Content-Length"] = str(max(0, len(body) - 3))
    elif length == "huge":
        headers["Content-Length"] = "99999999"
    elif length == "junk":
        headers["Content-Length"] = "-1"
    headers["Connection"] = "close"
    head = f"{method} {path} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in headers.items()) + "\r\n"
    return head.encode("utf-8", "surrogateescape") + body


def send(data: bytes, timeout_s: float = 30.0):
    """(status, reply body, seconds) of one raw request; status None when the server closed without an answer."""
    start = time.monotonic()
    with socket.create_connection((HOST, PORT[0]), timeout=timeout_s) as s:
        try:
            s.sendall(data)
            reply = b""
            while chunk := s.recv(65536):
                reply += chunk
        except ConnectionResetError:
            reply = b""
    status = int(reply.split(b" ", 2)[1]) if reply.startswith(b"HTTP/1.1 ") else None
    return status, reply.split(b"\r\n\r\n", 1)[-1], time.monotonic() - start


PORT = [0]


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    run_dir = tiny_run(tmp_path_factory.mktemp("fuzz"), quorum=len(FUZZERS) + len(PANEL) + 1)   # never decided
    srv = Server(run_dir, *FUZZERS, *PANEL)
    PORT[0] = srv.port
    yield srv
    srv.stop()


def test_random_requests_never_stop_the_study(served):
    srv = served
    data = srv.state("ann")
    m1 = data["matches"][0]
    base = {"generation": data["generation"], "round": data["round"], "match": 1, "a": m1["a"], "b": m1["b"],
            "vote": "A-2", "comment": "", "seconds": 1.0}
    links = {name: srv.links[name] for name in FUZZERS}
    by_token = {path: name for name, path in links.items()}
    tally = {"requests": 0, "statuses": {}, "acknowledged": {}, "slowest_s": 0.0}
    answers = ["A-1", "B-2"]

    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                     HealthCheck.data_too_large])
    @given(st.data())
    def one(draw):
        request = draw.draw(requests_(links, base, srv.port))
        status, body, took = send(request)
        tally["requests"] += 1
        if status == 200 and request.split(b" ", 2)[1].endswith(b"/vote"):   # a random request that voted
            rater = by_token[request.split(b" ", 2)[1].decode()[:-len("vote")]]
            tally["acknowledged"][rater] = json.loads(body)["recorded"]
        tally["statuses"][status] = tally["statuses"].get(status, 0) + 1
        tally["slowest_s"] = max(tally["slowest_s"], took)
        assert status is not None and (status < 500 or status in DECLARED_5XX), (status, request[:300])
        # the study still records a valid vote, from a rater of the panel in turn
        k = tally["requests"]
        rater, answer = PANEL[k % len(PANEL)], answers[(k // len(PANEL)) % 2]
        status, reply = srv.vote(rater, m1, data, answer)
        assert status == 200 and reply["recorded"] == answer, (status, reply)
        tally["acknowledged"][rater] = answer

    one()
    run = Run(srv.run_dir)                                   # the journal replays
    held = {v.rater: v.vote for v in run.state.open_round.votes if v.match == 1}
    assert {r: held.get(r) for r in tally["acknowledged"]} == tally["acknowledged"]
    print(f"\nfuzz: {tally['requests']} random requests, {tally['requests']} probe votes; statuses "
          f"{dict(sorted(tally['statuses'].items(), key=str))}; slowest {tally['slowest_s']:.2f} s; 0 hung; "
          f"every acknowledged vote in the journal")
