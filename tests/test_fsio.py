import multiprocessing
import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from gazeiga.errors import FileError
from gazeiga.fsio import (
    MAX_INPUT_BYTES,
    PARTIAL_MARK,
    atomic_output,
    atomic_write_text,
    claim,
    output_target,
    partial_path,
    read_input,
    sweep_partials,
    sweep_tree,
)


def test_atomic_write_replaces_whole_files_and_cleans_up_on_error(tmp_path):
    path = tmp_path / "a.txt"
    atomic_write_text(path, "one")
    with pytest.raises(RuntimeError):
        with atomic_output(path) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert path.read_text() == "one" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_partial_names_are_hidden_and_keep_the_suffix(tmp_path):
    p = partial_path(tmp_path / "clip.mp4")
    assert p.name.startswith(".clip") and PARTIAL_MARK in p.name and p.suffix == ".mp4"


def test_sweep_removes_another_hosts_partials_only_when_old(tmp_path):
    """A writer on another farm node cannot be asked whether it is alive: its files go after an hour."""
    old, fresh = (tmp_path / f".{n}.partial-node-2-{4242 + k}-0123abcd.mp4" for k, n in enumerate("ab"))
    clip = tmp_path / "c.mp4"
    for p in (old, fresh, clip):
        p.write_bytes(b"x")
    past = time.time() - 7200
    os.utime(old, (past, past))
    os.utime(clip, (past, past))
    assert sweep_partials(tmp_path) == [old]
    assert fresh.exists() and clip.exists() and not old.exists()
    assert sweep_partials(tmp_path / "missing") == []


# ------------------------------------------------------------------ outputs that are not regular files

def test_a_fifo_output_is_refused_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "out.csv"
    os.mkfifo(fifo)
    with pytest.raises(FileError, match=rf"^{fifo}: not a regular file"):
        atomic_write_text(fifo, "data")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


def test_a_device_output_is_refused_without_writing():
    # Only checks: output_target never writes, so no code path here can reach a rename over /dev/null.
    for device in ("/dev/null", "/dev/full", "/dev/zero"):
        if os.path.exists(device):
            with pytest.raises(FileError, match=rf"^{device}: not a regular file"):
                output_target(device)
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


@pytest.mark.skipif(os.geteuid() != 0, reason="making a device node needs root")
def test_a_device_node_output_is_refused_and_stays_a_device(tmp_path):
    node = tmp_path / "null"   # our own node (the null device's numbers) in the test's folder, never /dev's
    os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    with pytest.raises(FileError, match="not a regular file"):
        atomic_write_text(node, "data")
    assert stat.S_ISCHR(os.lstat(node).st_mode)


def test_a_folder_output_is_refused(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(FileError, match="not a regular file"):
        atomic_write_text(tmp_path / "d", "data")


def test_a_symlink_output_replaces_its_target_and_stays_a_link(tmp_path):
    target, link = tmp_path / "target.csv", tmp_path / "link.csv"
    target.write_text("old")
    link.symlink_to(target.name)
    atomic_write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    dangling = tmp_path / "dangling.csv"
    dangling.symlink_to("made.csv")
    atomic_write_text(dangling, "made")
    assert dangling.is_symlink() and (tmp_path / "made.csv").read_text() == "made"


@pytest.mark.parametrize("where, reason", [("/proc/nope/b.csv", "cannot create the folder /proc/nope"),
                                           ("/etc/passwd/x.csv", "/etc/passwd is not a folder")])
def test_an_output_in_an_impossible_folder_is_one_line(where, reason):
    with pytest.raises(FileError, match=rf"^{where}: {reason}"):
        atomic_write_text(where, "data")


# ------------------------------------------------------------------ inputs

def test_inputs_that_are_not_regular_files_or_too_large_are_refused(tmp_path):
    fifo = tmp_path / "ballot.csv"
    os.mkfifo(fifo)
    with pytest.raises(FileError, match=rf"^{fifo}: not a regular file \(a FIFO\)"):
        read_input(fifo, "ballot")   # returns at once: a FIFO is never opened
    with pytest.raises(FileError, match=r"^/dev/zero: not a regular file \(a device\)"):
        read_input("/dev/zero", "ballot")
    big = tmp_path / "big.csv"
    with open(big, "wb") as f:
        f.truncate(MAX_INPUT_BYTES + 1)   # sparse: takes no disk space
    with pytest.raises(FileError, match=r"big.csv: 16.0 MB is too large for a ballot \(at most 16 MB\)"):
        read_input(big, "ballot")
    with pytest.raises(FileError, match=r"missing.csv: cannot read the ballot file \(No such file or directory\)"):
        read_input(tmp_path / "missing.csv", "ballot")
    (tmp_path / "ok.csv").write_bytes(b"x,y\n")
    assert read_input(tmp_path / "ok.csv", "ballot") == b"x,y\n"


# ------------------------------------------------------------------ temp files of dead writers

def _partial_of_a_dead_writer(path):
    """A temp file made by another process that has exited since (a killed writer)."""
    code = f"from gazeiga.fsio import partial_path; p = partial_path({str(path)!r}); p.write_bytes(b'x'); print(p)"
    return Path(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip())


def test_sweep_removes_the_partials_of_dead_writers_at_once_and_keeps_live_ones(tmp_path):
    dead = _partial_of_a_dead_writer(tmp_path / "a.mp4")
    mine = partial_path(tmp_path / "b.mp4")
    mine.write_bytes(b"x")
    elsewhere = tmp_path / ".c.partial-farm-node-7-4242-0123abcd.mp4"   # another host: only the age rule
    elsewhere.write_bytes(b"x")
    dead_dir = _partial_of_a_dead_writer(tmp_path / "export")
    dead_dir.unlink()
    dead_dir.mkdir()
    (dead_dir / "best.json").write_text("{}")
    assert sorted(sweep_partials(tmp_path)) == sorted([dead, dead_dir])
    assert mine.exists() and elsewhere.exists()


def test_the_partial_of_a_writer_that_exited_but_is_not_reaped_yet_is_swept(tmp_path):
    """A pool worker killed with its parent is a zombie until init reaps it: `kill(pid, 0)` still finds
    it, but it writes no more (a `render` re-run at once after a kill -9 left its temp clip)."""
    code = f"from gazeiga.fsio import partial_path; p = partial_path({str(tmp_path / 'a.mp4')!r}); p.write_bytes(b'x')"
    child = subprocess.Popen([sys.executable, "-c", code])
    try:
        deadline = time.monotonic() + 60
        while Path(f"/proc/{child.pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":  # exited, not reaped
            assert time.monotonic() < deadline
            time.sleep(0.02)
        left = list(tmp_path.glob(".a.partial-*"))
        assert len(left) == 1 and sweep_partials(tmp_path) == left
    finally:
        child.wait()


def test_sweep_tree_reaches_every_folder_of_a_run(tmp_path):
    (tmp_path / "gen-000").mkdir()
    dead = [_partial_of_a_dead_writer(tmp_path / f) for f in ("gen-000/population.json", "population.json")]
    assert sorted(sweep_tree(tmp_path)) == sorted(dead)


# ------------------------------------------------------------------ claims

def _hold_claim(path, started):
    with claim(path):
        started.set()
        time.sleep(60)


def test_a_claim_is_exclusive_and_expires_when_its_holder_is_killed(tmp_path):
    out = tmp_path / "clip.mp4"
    started = multiprocessing.Event()
    holder = multiprocessing.Process(target=_hold_claim, args=(out, started))
    holder.start()
    try:
        assert started.wait(30)
        got = threading.Event()

        def take():
            with claim(out):
                got.set()

        taker = threading.Thread(target=take, daemon=True)
        taker.start()
        assert not got.wait(0.5)                  # held by a live process: we wait
        assert sweep_partials(tmp_path) == []     # and a sweep leaves it alone
        os.kill(holder.pid, signal.SIGKILL)       # a crashed claimant: its claim expires with it
        assert got.wait(10)
        taker.join(10)
    finally:
        holder.kill()
        holder.join()
    assert not list(tmp_path.iterdir())           # the claim file goes with the last holder


def test_a_sweep_removes_the_claim_file_a_killed_holder_left(tmp_path):
    out = tmp_path / "clip.mp4"
    started = multiprocessing.Event()
    holder = multiprocessing.Process(target=_hold_claim, args=(out, started))
    holder.start()
    assert started.wait(30)
    os.kill(holder.pid, signal.SIGKILL)
    holder.join()
    left = [p.name for p in tmp_path.iterdir()]
    assert left == [".clip.mp4.claim"]
    assert [p.name for p in sweep_partials(tmp_path)] == left and not list(tmp_path.iterdir())


_WRITE_PAST_A_SIZE_LIMIT = """
import resource, signal, sys
from gazeiga.errors import FileError
from gazeiga.fsio import atomic_write_bytes, atomic_write_text
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # a write past the limit fails with EFBIG instead of killing us
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
write = atomic_write_text if sys.argv[2] == "text" else atomic_write_bytes
data = "x" * 100_000 if sys.argv[2] == "text" else b"x" * 100_000
try:
    write(sys.argv[1], data)
except FileError as e:
    print(e)
    sys.exit(3)
"""


@pytest.mark.parametrize("kind", ["bytes", "text"])
def test_a_write_that_fails_half_way_leaves_the_old_file_whole_and_no_partial(tmp_path, kind):
    """A write cut off after 4 KiB (the process's file size limit: the disk filling up mid-write) fails
    with one line, and the final name still holds the old file whole: the bytes go to a partial that is
    renamed only once complete, never to the final name directly."""
    path = tmp_path / "ballot.csv"
    path.write_text("the old ballot\n")
    proc = subprocess.run([sys.executable, "-c", _WRITE_PAST_A_SIZE_LIMIT, str(path), kind],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3, proc.stderr
    assert proc.stdout.startswith(f"{path}: ") and proc.stdout.count("\n") == 1, proc.stdout
    assert path.read_text() == "the old ballot\n"
    assert [p.name for p in tmp_path.iterdir()] == ["ballot.csv"]


def test_a_write_that_fails_half_way_leaves_no_file_where_there_was_none(tmp_path):
    path = tmp_path / "genome.json"
    proc = subprocess.run([sys.executable, "-c", _WRITE_PAST_A_SIZE_LIMIT, str(path), "bytes"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3, proc.stderr
    assert list(tmp_path.iterdir()) == []
