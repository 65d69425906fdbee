"""Load on the served review: N raters (50) vote at once on a real `gazeiga serve` (a subprocess on
127.0.0.1 and a free port) while its worker renders the round, each rater on its own connection
the first answers all at once (a barrier), then an answer every 0-2 s (a seeded draw). Reports the time to record a vote (request sent to
reply read) for all votes and for those made while the render ran: median, p95, max; and checks that
no vote is lost (every (rater, match) acknowledged is in the journal, and the round closes by itself).
Bounded: N x matches votes, a 300 s limit; traffic to 127.0.0.1 only. Goal: p95 < 100 ms.

    .venv/bin/python benchmarks/bench_serve.py [--raters 50] [--size 320x240] [--fps 15]
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import numpy as np  # noqa: E402

from gazeiga.review.run import Run  # noqa: E402

HOST = "127.0.0.1"
LIMIT_S = 300.0
SEED = 28
THINK_S = 1.0   # mean seconds between a rater's answers after the first (uniform 0-2 s: a fast rater)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--raters", type=int, default=50)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--fps", default="15")
    args = ap.parse_args()
    raters = [f"r{k:02d}" for k in range(args.raters)]
    with tempfile.TemporaryDirectory(prefix="bench-serve-") as tmp:
        run_dir = Path(tmp) / "run"
        gz = [sys.executable, "-m", "gazeiga"]
        subprocess.run([*gz, "new", str(run_dir), "--scene", str(ROOT / "scenes" / "crossing.toml"), "--seed", "3",
                        "--quorum", str(args.raters), "--size", args.size, "--fps", args.fps, "--no-render"],
                       check=True, stdout=subprocess.DEVNULL)
        with socket.socket() as s:
            s.bind((HOST, 0))
            port = s.getsockname()[1]
        cmd = [*gz, "serve", str(run_dir), "--port", str(port), "--workers", "1"]
        for name in raters:
            cmd += ["--rater", name]
        server = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        try:
            return measure(server, run_dir, port, raters)
        finally:
            server.terminate()
            server.wait(20)


def measure(server, run_dir: Path, port: int, raters: list) -> int:
    links = {}
    while len(links) < len(raters) + 1:
        name, url = server.stdout.readline().decode().split()
        links[name] = url.split(str(port), 1)[1]
    wait_for(port, links[raters[0]] + "state", lambda d: d.get("serve", {}).get("phase") == "rendering")
    run = Run(run_dir)
    rnd = run.state.open_round
    matches = [{"match": n, "a": m.a, "b": m.b} for n, m in sorted(rnd.matches.items())]
    rendering = threading.Event()
    rendering.set()
    timings, errors = [], []
    start = threading.Barrier(len(raters))

    def rater(name: str, think_s: list) -> None:
        conn = http.client.HTTPConnection(HOST, port, timeout=60)
        conn.connect()
        start.wait()                      # the first answers of all raters at once; then each rater's pace
        for m, pause in zip(matches, think_s):
            time.sleep(pause)
            body = json.dumps({"generation": rnd.generation, "round": rnd.number, **m, "vote": "A-2",
                               "comment": "", "seconds": 3.0}).encode()
            during, first = rendering.is_set(), m is matches[0]
            t0 = time.perf_counter()
            conn.request("POST", links[name] + "vote", body, {"Content-Type": "application/json",
                                                              "Origin": f"http://{HOST}:{port}"})
            reply = conn.getresponse()
            reply.read()
            elapsed = time.perf_counter() - t0
            (timings if reply.status == 200 else errors).append((name, m["match"], elapsed, during, reply.status,
                                                                 first))
        conn.close()

    def watch_render() -> None:   # clears `rendering` when the round's pairs are all there
        while True:
            try:
                d = get_json(port, links[raters[0]] + "state")
            except (OSError, ValueError):
                return
            if d["serve"]["phase"] != "rendering":
                rendering.clear()
                return
            time.sleep(0.1)

    watcher = threading.Thread(target=watch_render, daemon=True)
    watcher.start()
    rng = np.random.default_rng(SEED)
    paces = rng.uniform(0.0, 2.0 * THINK_S, size=(len(raters), len(matches)))
    paces[:, 0] = 0.0
    threads = [threading.Thread(target=rater, args=(name, list(pace))) for name, pace in zip(raters, paces)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join(LIMIT_S)
    wall = time.perf_counter() - t0
    closed = wait_for(port, links[raters[0]] + "state", lambda d: d["round"] == 2 or d["serve"]["phase"] != "open"
                      and (d["round"] or 0) != 1, limit_s=LIMIT_S)
    journal = Run(run_dir).state.generations[0].rounds[0]
    recorded = {(v.rater, v.match) for v in journal.votes}
    lost = {(n, m) for n, m, *_ in timings} - recorded
    report(timings, errors, lost, wall, len(raters), len(matches), closed)
    return 0 if not lost and not errors else 1


def report(timings, errors, lost, wall, n_raters, n_matches, closed) -> None:
    def line(label, xs):
        if not xs:
            return f"{label:<28} (none)"
        xs = sorted(xs)
        p95 = xs[min(len(xs) - 1, int(round(0.95 * (len(xs) - 1))))]
        return (f"{label:<28} n={len(xs):4d}  median {1000 * statistics.median(xs):6.1f} ms  p95 {1000 * p95:6.1f} ms  "
                f"max {1000 * xs[-1]:6.1f} ms")
    print(f"{n_raters} raters x {n_matches} matches, all at once, in {wall:.1f} s")
    print(line("every vote", [t[2] for t in timings]))
    print(line("the first, all at once", [t[2] for t in timings if t[5]]))
    print(line("while the round rendered", [t[2] for t in timings if t[3]]))
    print(line("after the render", [t[2] for t in timings if not t[3]]))
    print(f"refused: {len(errors)}  lost: {len(lost)}  round closed by itself: "
          f"{'yes' if closed['round'] != 1 or closed['serve']['phase'] != 'open' else 'no'}")


def get_json(port: int, path: str) -> dict:
    conn = http.client.HTTPConnection(HOST, port, timeout=30)
    try:
        conn.request("GET", path)
        return json.loads(conn.getresponse().read())
    finally:
        conn.close()


def wait_for(port: int, path: str, done, limit_s: float = 120.0) -> dict:
    deadline = time.monotonic() + limit_s
    while True:
        try:
            d = get_json(port, path)
            if done(d):
                return d
        except (OSError, ValueError):
            pass
        if time.monotonic() > deadline:
            raise SystemExit(f"bench-serve: gave up after {limit_s:.0f} s waiting for {path}")
        time.sleep(0.1)


if __name__ == "__main__":
    sys.exit(main())
