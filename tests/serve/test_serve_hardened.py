"""The real server (`gazeiga serve` in a subprocess) against crafted requests: each gets a 4xx and the next
valid vote is recorded within a second; every answer, the server's own included, carries the security
headers; a slow body is cut off; SIGTERM stops it in seconds; tokens match only byte for byte; the links
file is its owner's alone."""

import json
import os
import socket
import stat
import time

import pytest
from serve_harness import HOST, Server, tiny_run

from gazeiga.review.run import Run
from gazeiga.serve.app import HEADERS

pytestmark = [pytest.mark.gl, pytest.mark.timeout(300)]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    return tiny_run(tmp_path_factory.mktemp("hardened"), quorum=3)


@pytest.fixture
def server(rendered, tmp_path):
    from conftest import copy_run

    srv = Server(copy_run(rendered, tmp_path / "run"), "ann", "bob", "cem")
    yield srv
    srv.stop()


def raw(server, data: bytes, timeout=10) -> bytes:
    """What the server answers to bytes sent as they are on one connection."""
    with socket.create_connection((HOST, server.port), timeout=timeout) as s:
        s.sendall(data)
        reply = b""
        while chunk := s.recv(65536):
            reply += chunk
    return reply


def headers_of(reply: bytes) -> dict:
    head = reply.split(b"\r\n\r\n", 1)[0].decode("latin-1").split("\r\n")[1:]
    return {k.strip().lower(): v.strip() for k, v in (line.split(":", 1) for line in head)}


def secure(headers: dict) -> bool:
    return all(headers.get(k.lower()) == v for k, v in HEADERS.items())


def test_crafted_votes_get_a_4xx_and_the_next_valid_vote_is_recorded_within_a_second(server):
    data = server.state("ann")
    m1 = data["matches"][0]
    journal = (server.run_dir / "journal.jsonl").read_bytes()
    crafted = [{"match": 0}, {"round": 0}, {"a": m1["a"], "b": m1["a"]}, {"comment": "\ud800"}, {"generation": 2**70},
               {"match": 1.5}, {"a": None}, {"vote": {"$gt": ""}}, {"seconds": "1e400"}, {"comment": ["x"] * 3}]
    for changes in crafted:
        body = {"generation": data["generation"], "round": data["round"], "match": m1["match"], "a": m1["a"],
                "b": m1["b"], "vote": "A-2", "comment": "", "seconds": 1.0, **changes}
        status, reply = server.request("POST", server.links["ann"] + "vote", json.dumps(body).encode(),
                                       {"Content-Type": "application/json", "Origin": server.base})
        assert status == 400 and reply["error"].startswith("field"), (changes, status, reply)
    assert (server.run_dir / "journal.jsonl").read_bytes() == journal
    start = time.monotonic()
    status, reply = server.vote("bob", m1, data, "B-1")
    assert status == 200 and reply == {"recorded": "B-1", "match": 1}
    assert time.monotonic() - start < 1.0
    assert [(v.rater, v.vote) for v in Run(server.run_dir).state.open_round.votes] == [("bob", "B-1")]
    ok = server.request("POST", server.links["cem"] + "vote", json.dumps(
        {"generation": data["generation"], "round": data["round"], "match": 1, "a": m1["a"], "b": m1["b"],
         "vote": "A-1"}).encode(), {"Content-Type": "APPLICATION/JSON; charset=UTF-8", "Origin": server.base})
    assert ok[0] == 200                                     # media types are case-insensitive


def test_every_answer_carries_the_security_headers_the_servers_own_too(server):
    ann = server.links["ann"]
    video = server.state("ann")["matches"][0]["file"]
    get = f"GET {{}} HTTP/1.1\r\nHost: {HOST}:{server.port}\r\nConnection: close\r\n{{}}\r\n"
    answers = {
        "the page": raw(server, get.format(ann, "").encode()),
        "a video": raw(server, get.format(ann + video, "").encode()),
        "a range of it": raw(server, get.format(ann + video, "Range: bytes=0-99\r\n").encode()),
        "a range past its end": raw(server, get.format(ann + video, "Range: bytes=99999999-\r\n").encode()),
        "a malformed range": raw(server, get.format(ann + video, "Range: bytes=a-b,,\r\n").encode()),
        "no such page": raw(server, get.format("/nothing", "").encode()),
        "a wrong method": raw(server, f"DELETE {ann}vote HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".encode()),
        "the slash redirect": raw(server, f"GET {ann[:-1]} HTTP/1.1\r\nHost: evil.example\r\nConnection: close"
                                  "\r\n\r\n".encode()),
        "not HTTP at all": raw(server, b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03 garbage\r\n\r\n"),
        "a header too large": raw(server, f"GET {ann} HTTP/1.1\r\nX-Big: {'x' * 20000}".encode()),   # never ends
    }
    statuses = {what: int(reply.split(b" ", 2)[1]) for what, reply in answers.items()}
    assert statuses == {"the page": 200, "a video": 200, "a range of it": 206, "a range past its end": 416,
                        "a malformed range": 400, "no such page": 404, "a wrong method": 405,
                        "the slash redirect": 307, "not HTTP at all": 400, "a header too large": 400}, statuses
    for what, reply in answers.items():
        assert secure(headers_of(reply)), (what, headers_of(reply))
    assert headers_of(answers["the slash redirect"])["location"] == ann      # a path: the Host header is not echoed
    assert headers_of(answers["a video"])["cache-control"] == "no-store"     # its URL holds the token

    crowd = []   # more connections than the server takes at once: its own 503 is as secure
    try:
        for _ in range(400):
            crowd.append(socket.create_connection((HOST, server.port), timeout=10))
        busy = raw(server, get.format(ann + "state", "").encode())
    finally:
        for s in crowd:
            s.close()
    assert busy.startswith(b"HTTP/1.1 503") and secure(headers_of(busy)), busy[:300]


def test_a_body_shorter_than_it_claims_is_cut_off_and_sigterm_stops_the_server_in_seconds(server):
    ann = server.links["ann"]
    head = (f"POST {ann}vote HTTP/1.1\r\nHost: {HOST}:{server.port}\r\nOrigin: {server.base}\r\n"
            "Content-Type: application/json\r\nContent-Length: 200\r\nConnection: close\r\n\r\n{\"match\":")
    start = time.monotonic()
    reply = raw(server, head.encode(), timeout=30)
    assert reply.startswith(b"HTTP/1.1 408") and 9 < time.monotonic() - start < 20
    slow = socket.create_connection((HOST, server.port))   # one more left hanging when the server is told to stop
    slow.sendall(head.encode())
    time.sleep(0.3)
    start = time.monotonic()
    server.proc.terminate()
    server.proc.wait(10)
    assert time.monotonic() - start < 6
    slow.close()


def test_a_token_matches_only_byte_for_byte_and_the_links_file_is_private(server):
    token = server.links["ann"].split("/")[2]
    assert server.get(f"/r/{token}/state")[0] == 200
    for other in {token.swapcase(), token.upper(), token.lower(), token[:-1], token + "x", token[1:] + token[0]}:
        if other != token:
            assert server.get(f"/r/{other}/state")[0] == 404, other
    mode = stat.S_IMODE(os.stat(server.run_dir / "serve" / "links.json").st_mode)
    assert mode == 0o600, oct(mode)
