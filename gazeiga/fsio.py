"""Atomic file writes: temp file in the same folder + fsync + rename, so a killed process never
leaves a half-written file under a final name.

Temp names start with a dot and contain ``.partial-``; nothing in gazeiga ever reads such a name as a
finished file.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import time
from pathlib import Path
from typing import Iterator

PARTIAL_MARK = ".partial-"


def partial_path(path: Path) -> Path:
    """A unique temp name beside `path`, keeping its suffix (ffmpeg picks the format from it)."""
    path = Path(path)
    return path.with_name(f".{path.stem}{PARTIAL_MARK}{os.getpid()}-{secrets.token_hex(4)}{path.suffix}")


def fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_output(path: Path | str) -> Iterator[Path]:
    """Yield a temp path to write; on clean exit it becomes `path` atomically, on error it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(path)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        fsync_dir(path.parent)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_bytes(path: Path | str, data: bytes) -> None:
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: Path | str, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def append_line_durably(path: Path | str, line: str) -> None:
    """Append one text line (no newline inside) and fsync: the journal's only write."""
    if "\n" in line:
        raise ValueError("a journal line cannot contain a newline")
    with open(path, "ab") as f:
        f.write(line.encode("utf-8") + b"\n")
        f.flush()
        os.fsync(f.fileno())


def sweep_partials(folder: Path | str, older_than_s: float = 3600.0) -> list:
    """Remove temp files that a killed writer left in `folder` (never read as finished files anyway).
    Only files older than `older_than_s` go: a writer on another farm node may still own a fresh one."""
    folder, cutoff = Path(folder), time.time() - older_than_s
    removed = []
    for path in folder.glob(f".*{PARTIAL_MARK}*") if folder.is_dir() else ():
        try:
            if path.stat().st_mtime < cutoff:
                path.unlink()
                removed.append(path)
        except FileNotFoundError:  # its writer renamed or removed it meanwhile
            pass
    return removed
