"""Run `gazeiga render RUN` as a child of this process, made a subreaper so every descendant that the
render leaves behind becomes our child; SIGKILL the render once a worker is writing a clip; wait up to
WAIT_S (less if everything is gone); print (JSON) the command lines of the descendants still alive, then
kill and reap them (nothing outlives us).

Usage: python orphan_harness.py RUN_DIR WAIT_S"""

import ctypes
import json
import os
import signal
import subprocess
import sys
import time

PR_SET_CHILD_SUBREAPER = 36


def children() -> list:
    pids = []
    for task in os.listdir("/proc/self/task"):
        with open(f"/proc/self/task/{task}/children") as f:
            pids += [int(p) for p in f.read().split()]
    return pids


def describe(pid: int) -> tuple:
    """(state letter, command line) of a process, or None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rpartition(")")[2].split()[0]
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            cmdline = f.read().replace(b"\0", b" ").decode(errors="replace").strip()
    except OSError:
        return None
    return state, cmdline


def reap() -> None:
    while True:
        try:
            if os.waitpid(-1, os.WNOHANG)[0] == 0:
                return
        except ChildProcessError:
            return


def main(run_dir: str, wait_s: float) -> None:
    assert ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    render = subprocess.Popen([sys.executable, "-m", "gazeiga", "render", run_dir, "--workers", "2", "--silent"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    clips, deadline = os.path.join(run_dir, "clips"), time.monotonic() + 120
    while not (os.path.isdir(clips) and any(".partial-" in n and n.endswith(".mp4") for n in os.listdir(clips))):
        assert time.monotonic() < deadline and render.poll() is None, "no worker started a clip"
        time.sleep(0.01)
    os.kill(render.pid, signal.SIGKILL)
    render.wait()
    deadline = time.monotonic() + wait_s   # done early once nothing is left
    while True:
        reap()
        alive = [d for d in map(describe, children()) if d is not None and d[0] != "Z"]
        if not alive or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    for pid in children():
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    time.sleep(0.2)
    reap()
    print(json.dumps([cmdline for _, cmdline in alive]))


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]))
