"""The real server for the tests: `gazeiga serve` in a subprocess on 127.0.0.1 and a free port, its
links read from what it prints, raw HTTP requests (http.client: paths are sent as written), and a
tiny quorum-1 run (or another quorum) rendered once per module."""

import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from conftest import CROSSING, TINY, copy_run, invoke

HOST = "127.0.0.1"


def tiny_run(folder: Path, generations: int = 2, quorum=1) -> Path:
    """Population 4 (2 + 1 matches a generation), quorum 1 (or `quorum`), 96x72 at 5 fps, round 1 rendered."""
    run_dir = folder / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 5, "--population", 4, "--generations", generations,
           "--quorum", quorum, "--workers", 1, "--silent", *TINY)
    return run_dir


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


class Server:
    """One `gazeiga serve` process of a run; `links` name -> URL path (`/r/<token>/`), `operator` too."""

    def __init__(self, run_dir: Path, *raters: str, port: int | None = None):
        self.run_dir, self.port = Path(run_dir), port or free_port()
        args = [sys.executable, "-m", "gazeiga", "serve", str(run_dir), "--port", str(self.port), "--workers", "1"]
        for name in raters:
            args += ["--rater", name]
        self.log = open(self.run_dir.parent / f"serve-{self.port}.log", "ab")
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=self.log, env={**os.environ})
        self.links = {}
        while True:   # `NAME URL` lines, the operator's last
            line = self.proc.stdout.readline().decode()
            if not line:
                raise AssertionError(f"gazeiga serve ended: {self.proc.wait()}")
            name, url = line.split()
            self.links[name] = url.split(str(self.port), 1)[1]
            if name == "operator":
                break
        self.operator = self.links.pop("operator")
        self.base = f"http://{HOST}:{self.port}"
        deadline = time.monotonic() + 30
        while True:
            try:
                if self.get(self.operator + "status.json")[0] == 200:
                    break
            except OSError:
                pass
            assert time.monotonic() < deadline and self.proc.poll() is None, "the server did not start"
            time.sleep(0.1)

    def request(self, method: str, path: str, body: bytes | None = None, headers: dict | None = None):
        """(status, parsed JSON or raw bytes) of one request, sent as written."""
        conn = http.client.HTTPConnection(HOST, self.port, timeout=20)
        try:
            conn.request(method, path, body=body, headers=headers or {})
            reply = conn.getresponse()
            data = reply.read()
        finally:
            conn.close()
        kind = reply.getheader("Content-Type", "")
        return reply.status, json.loads(data) if kind.startswith("application/json") else data

    def get(self, path: str):
        return self.request("GET", path)

    def vote(self, rater: str, match: dict, data: dict, vote: str = "A-2", **changes):
        """POST a vote of `rater` for `match` of the state `data`, as the page does (same origin)."""
        body = {"generation": data["generation"], "round": data["round"], "match": match["match"], "a": match["a"],
                "b": match["b"], "vote": vote, "comment": "", "seconds": 1.5, **changes}
        return self.request("POST", self.links[rater] + "vote", json.dumps(body).encode(),
                            {"Content-Type": "application/json", "Origin": self.base})

    def state(self, rater: str) -> dict:
        status, data = self.get(self.links[rater] + "state")
        assert status == 200, data
        return data

    def wait_state(self, rater: str, done, timeout_s: float = 120.0) -> dict:
        deadline = time.monotonic() + timeout_s
        while True:
            data = self.state(rater)
            if done(data):
                return data
            assert time.monotonic() < deadline, data["serve"]
            time.sleep(0.2)

    def kill(self) -> None:
        """kill -9, as a crash would."""
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.kill()
        self.log.close()


def workers_of(run_dir: Path) -> list:
    """Pids of advance workers of this run still alive (read from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                words = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"gazeiga.serve.worker" in words and str(run_dir).encode() in words:
                found.append(int(entry.name))
    return found


__all__ = ["Server", "copy_run", "tiny_run", "workers_of"]
