"""The run's journal: append-only events (the source of truth) and the lock every mutation holds.

Each journal line is one JSON event with a sequence number and a CRC-32 of its canonical form, so a
truncated or corrupted line is detected and reported with its line number. Events carry no clock
time: replaying the same decisions gives the same bytes, which is how kill-and-resume is tested.
A torn LAST line (a write interrupted by a crash) is moved aside to `journal.torn-<n>.jsonl` and
reported when the next mutation takes the lock; a last line that is a whole event (checksum and
sequence number right) and lacks only its newline is kept, and completed by the next mutation. A bad
line anywhere else stops the command.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import time
import zlib
from pathlib import Path
from typing import Iterator

from gazeiga.errors import FileError, Need, RunError
from gazeiga.fsio import (
    append_bytes_durably,
    append_line_durably,
    atomic_write_bytes,
    fsync_dir,
    os_error_message,
    sweep_tree,
)
from gazeiga.review.layout import JOURNAL
from gazeiga.review.state import RunState, replay

LOCK = "run.lock"
LOCK_TIMEOUT_S = 120.0


def _canonical(event: dict) -> str:
    return json.dumps(event, sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def encode_event(seq: int, kind: str, data: dict) -> str:
    body = {"seq": seq, "event": kind, **data}
    return _canonical({**body, "crc": f"{zlib.crc32(_canonical(body).encode()):08x}"})


def decode_line(text: str, where: str) -> dict:
    try:
        event = json.loads(text)
        crc = event.pop("crc")
    except (ValueError, RecursionError, AttributeError, KeyError, TypeError):  # ValueError: 4300+ digit numbers
        raise RunError(f"{where}: corrupted journal line (not a complete event); restore the run from a "
                       f"backup or ask for help: nothing after this line can be trusted") from None
    if f"{zlib.crc32(_canonical(event).encode()):08x}" != crc:
        raise RunError(f"{where}: journal line fails its checksum (the file was edited or damaged); "
                       f"restore the run from a backup")
    return event


def _not_a_run(run_dir) -> RunError:
    need = Need("create-run", "create a run there first", str(run_dir))
    return RunError(f"{run_dir}: not a gazeiga run (no {JOURNAL}); ", need)


def read_journal(run_dir: Path, warnings: list | None = None) -> list:
    """Every event, in order. RunError names a bad line. A torn LAST line (an interrupted append) is an
    error too, unless `warnings` is given: then it is left out and a warning is added to the list."""
    path = Path(run_dir) / JOURNAL
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise _not_a_run(run_dir) from None
    lines = raw.split(b"\n")
    if lines[-1] and _complete(lines[-1], len(lines)):
        lines.append(b"")  # only its newline is missing: the event is whole (the next mutation adds it)
    if lines[-1]:
        message = f"{path}:{len(lines)}: the last journal line is incomplete (an interrupted write)"
        if warnings is None:
            need = Need("set-aside", "the next change to the run sets it aside", str(run_dir))
            raise RunError(f"{message}; ", need)
        warnings.append(f"{message}: ignored; the next change to the run sets it aside")
    events = []
    for number, line in enumerate(lines[:-1], start=1):
        event = decode_line(line.decode("utf-8", "replace"), f"{path}:{number}")
        if event.get("seq") != number:
            raise RunError(f"{path}:{number}: journal sequence number {event.get('seq')} where {number} "
                           f"was expected (lines were lost or reordered); restore the run from a backup")
        events.append(event)
    return events


def _complete(line: bytes, number: int) -> bool:
    """True if `line` (the last, without its newline) is a whole event: it parses, its CRC is right and
    its sequence number is its line number."""
    try:
        return decode_line(line.decode("utf-8", "replace"), "").get("seq") == number
    except RunError:
        return False


def _set_aside_torn_line(run_dir: Path) -> str | None:
    """Called under the lock: a last line without its newline is completed if it is a whole event, else
    moved aside to journal.torn-<n>.jsonl. Returns a notice for the user, or None."""
    path = run_dir / JOURNAL
    raw = path.read_bytes()
    if not raw or raw.endswith(b"\n"):
        return None
    keep = raw[: raw.rfind(b"\n") + 1]
    n = keep.count(b"\n") + 1
    if _complete(raw[len(keep):], n):
        append_bytes_durably(path, b"\n")
        return None
    aside = run_dir / f"journal.torn-{n}.jsonl"
    atomic_write_bytes(aside, raw[len(keep):])
    with open(path, "rb+") as f:
        f.truncate(len(keep))
        os.fsync(f.fileno())
    fsync_dir(run_dir)
    return f"{path}:{n}: set aside an interrupted journal write in {aside.name}"


@contextlib.contextmanager
def locked(run_dir: Path, timeout_s: float = LOCK_TIMEOUT_S, *, write: bool = True) -> Iterator[list]:
    """Hold the run's lock (flock: released even on kill -9). Yields a list of notices for the user.

    write=True (a mutation): the run directory must be writable; the temp files of dead writers are
    swept and a torn last journal line is set aside first. write=False: a reader (export) that wants
    a consistent view, possible on a read-only run too."""
    run_dir = Path(run_dir)
    if not (run_dir / JOURNAL).exists():
        raise _not_a_run(run_dir)
    with _open_lock(run_dir, write) as f:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise RunError(f"{run_dir}: another gazeiga command has held the run's lock for "
                                   f"{timeout_s:.0f} s; wait for it to finish and try again") from None
                time.sleep(0.05)
        try:
            notices = []
            if write:
                sweep_tree(run_dir)
                notice = _set_aside_torn_line(run_dir)
                notices = [notice] if notice else []
            yield notices
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def _open_lock(run_dir: Path, write: bool):
    read_only = (errno.EROFS, errno.EACCES, errno.EPERM)
    try:
        return open(run_dir / LOCK, "a+")
    except OSError as e:
        if not write and e.errno in read_only and (run_dir / LOCK).exists():
            return open(run_dir / LOCK)
        if e.errno in read_only:
            raise RunError(f"{run_dir}: the run directory is read-only ({e.strerror}); this command changes "
                           "the run: make it writable, or copy the run to a writable disk") from None
        raise FileError(os_error_message(run_dir / LOCK, e)) from None


def append_event(run_dir: Path, kind: str, data: dict, seq: int) -> dict:
    """Append one event (the caller holds the lock and passes the next sequence number)."""
    append_line_durably(Path(run_dir) / JOURNAL, encode_event(seq, kind, data))
    return {"seq": seq, "event": kind, **data}


def load_state(run_dir: Path, warnings: list | None = None) -> RunState:
    """The run's state, replayed from its journal."""
    return replay(read_journal(Path(run_dir), warnings), str(Path(run_dir) / JOURNAL))
