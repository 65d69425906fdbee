"""File-system I/O every stage shares: atomic writes, checked reads of the files people hand us, the
temp files of killed writers, and claims on a file being made.

- A write goes to a temp file beside its target, is fsynced and renamed over it, so a killed process
  never leaves a half-written file under a final name. Only a regular file (or a new path) is ever
  replaced: a symlink is followed and the file it points to replaced; a device, FIFO, socket or folder
  is refused (`PATH: not a regular file`), so `-o /dev/null` can never replace a device node.
- Temp names are `.<stem>.partial-<host>-<pid>-<token><suffix>`: hidden, never read as finished files,
  and naming their writer, so a sweep removes those of dead writers at once.
- An input file is read only if it is a regular file of at most MAX_INPUT_BYTES, checked before it is
  opened: a FIFO would block forever, /dev/zero never ends.
- Every OSError becomes a FileError `PATH: reason; fix`. A disk that is full says so (an encoder that
  ran out of space otherwise shows up as a file that "cannot be decoded").
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import functools
import os
import re
import secrets
import shutil
import socket
import stat
import time
from pathlib import Path
from typing import Iterator

from gazeiga.errors import FileError

PARTIAL_MARK = ".partial-"
CLAIM_SUFFIX = ".claim"             # `.<name>.claim`: the claim on making <name> (see `claim`)
MAX_INPUT_BYTES = 16 << 20          # a ballot, genome or scene file larger than this is not one
DISK_FULL_BYTES = 1 << 20           # less free space than this after a failed write: the disk is full
FOREIGN_PARTIAL_AGE_S = 3600.0      # another host's temp file is swept only when this old
DISK_FULL = "the disk is full; free some space and run the command again (nothing was lost)"
_PARTIAL_NAME = re.compile(re.escape(PARTIAL_MARK) + r"(?P<host>.+)-(?P<pid>[0-9]+)-[0-9a-f]{8}")

_REASONS = {
    errno.ENOSPC: DISK_FULL,
    errno.EDQUOT: "the disk quota is used up; free some space and run the command again (nothing was lost)",
    errno.EROFS: "the file system is read-only; remount it read-write, or work on a copy on a writable disk",
    errno.EACCES: "permission denied; check the owner and mode of the file and its folder",
    errno.EPERM: "permission denied; check the owner and mode of the file and its folder",
    errno.ENOENT: "no such file or folder; check the path",
    errno.ENOTDIR: "a part of the path is not a folder; check the path",
    errno.EISDIR: "is a folder; give the path of a file",
    errno.ENAMETOOLONG: "the name is too long; choose a shorter one",
    errno.ELOOP: "too many levels of symbolic links; check the links",
    errno.EIO: "input/output error; check the disk",
}


def os_error_message(path: Path | str, e: OSError) -> str:
    """`PATH: reason; fix` for an OSError met while reading or writing `path`."""
    return f"{path}: {_REASONS.get(e.errno) or f'{e.strerror or e}; check the path'}"


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISDIR(mode):
        return "a folder"
    return "a socket" if stat.S_ISSOCK(mode) else "not a file"


@functools.lru_cache(maxsize=1)
def _host() -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", socket.gethostname()) or "host"


def partial_path(path: Path | str) -> Path:
    """A unique temp name beside `path` naming its writer, keeping the suffix (ffmpeg picks the format
    from it)."""
    path = Path(path)
    token = secrets.token_hex(4)
    return path.with_name(f".{path.stem}{PARTIAL_MARK}{_host()}-{os.getpid()}-{token}{path.suffix}")


def fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def disk_full(folder: Path | str) -> bool:
    """True if the file system holding `folder` has (next to) no space left for this user."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return False
    return (st.f_bfree if os.geteuid() == 0 else st.f_bavail) * st.f_frsize < DISK_FULL_BYTES


# ---------------------------------------------------------------------------------------------- write

def output_target(path: Path | str) -> Path:
    """The file a write to `path` replaces: `path`, or the file its symlink points to. FileError if it
    exists and is not a regular file. Writes nothing."""
    path = Path(path)
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        st = None
    except OSError as e:
        raise FileError(os_error_message(path, e)) from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise FileError(f"{path}: not a regular file ({_kind(st.st_mode)}); give the path of a file to write")
    return Path(os.path.realpath(path)) if os.path.islink(path) else path


def make_folder(folder: Path, what: Path | str) -> None:
    """Create `folder` (and its parents) for writing `what`; FileError naming `what` if impossible."""
    probe = Path(folder)
    while not os.path.lexists(probe) and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise FileError(f"{what}: {probe} is not a folder; check the path")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        if e.errno in _REASONS and e.errno not in (errno.ENOENT, errno.ENOTDIR):
            raise FileError(os_error_message(what, e)) from None
        raise FileError(f"{what}: cannot create the folder {folder} ({e.strerror}); check the path") from None


@contextlib.contextmanager
def atomic_output(path: Path | str) -> Iterator[Path]:
    """Yield a temp path to write; on clean exit it replaces `path` (see the module doc), on error it is
    removed. OSErrors, and any error on a disk that is full, become one-line FileErrors."""
    path = Path(path)
    target = output_target(path)
    make_folder(target.parent, path)
    tmp = partial_path(target)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, target)
        fsync_dir(target.parent)
    except OSError as e:
        named = path if e.filename in (None, str(tmp), tmp) else e.filename
        raise FileError(os_error_message(named, e)) from None
    except Exception:
        if disk_full(target.parent):  # e.g. ffmpeg ran out of space: its file "cannot be decoded"
            raise FileError(f"{path}: {DISK_FULL}") from None
        raise
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


def atomic_write_bytes(path: Path | str, data: bytes, *, private: bool = False) -> None:
    """Write `data` to `path` atomically; `private`: readable by its owner only (0600) from its first byte."""
    with atomic_output(path) as tmp:
        if private:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "wb") as f:
                os.fchmod(f.fileno(), 0o600)   # whatever the umask
                f.write(data)
        else:
            tmp.write_bytes(data)


def atomic_write_text(path: Path | str, text: str, *, private: bool = False) -> None:
    atomic_write_bytes(path, text.encode("utf-8"), private=private)


def write_if_changed(path: Path | str, text: str) -> bool:
    """Write `text` atomically unless `path` already holds exactly it; True if it wrote."""
    try:
        if Path(path).read_bytes() == text.encode("utf-8"):
            return False
    except OSError:
        pass
    atomic_write_text(path, text)
    return True


def append_line_durably(path: Path | str, line: str) -> None:
    """Append one text line (no newline inside) and fsync: the journal's only write."""
    if "\n" in line:
        raise ValueError("a journal line cannot contain a newline")
    append_bytes_durably(path, line.encode("utf-8") + b"\n")


def append_bytes_durably(path: Path | str, data: bytes) -> None:
    """Append `data` and fsync. If that fails (a full disk) the file is cut back to where it was, so no
    torn line is left behind, and FileError says why."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
    except OSError as e:
        raise FileError(os_error_message(path, e)) from None
    try:
        size = os.fstat(fd).st_size
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    except OSError as e:
        with contextlib.suppress(OSError):
            os.ftruncate(fd, size)
        raise FileError(os_error_message(path, e)) from None
    finally:
        os.close(fd)


def replace_folder(new: Path | str, target: Path | str) -> None:
    """Put the folder `new` at `target` in one step, removing what was there: an existing folder is
    exchanged with it atomically (renameat2 RENAME_EXCHANGE) where the file system can, else renamed
    aside just before. A reader sees the old folder or the new one, never a mix."""
    new, target = Path(new), Path(target)
    try:
        if not os.path.lexists(target):
            os.rename(new, target)
        elif _exchange(new, target):
            shutil.rmtree(new)  # it now holds the old folder
        else:
            old = partial_path(target)
            os.rename(target, old)
            os.rename(new, target)
            shutil.rmtree(old)
        fsync_dir(target.parent)
    except OSError as e:
        raise FileError(os_error_message(target, e)) from None


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2); False where the system or file system cannot."""
    rename = getattr(_libc(), "renameat2", None)
    if rename is None:
        return False
    at_fdcwd, rename_exchange = -100, 2
    if rename(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


@functools.lru_cache(maxsize=1)
def _libc():
    return ctypes.CDLL(None, use_errno=True)


# ---------------------------------------------------------------------------------------------- read

def read_input(path: Path | str, what: str, max_bytes: int = MAX_INPUT_BYTES, error: type = FileError) -> bytes:
    """The bytes of a file a person handed us (a `what`: "ballot", "genome", "scene"). `error` (a
    GazeigaError class, e.g. the format's own) if it cannot be read, is not a regular file or is larger
    than `max_bytes`; a FIFO or device is never opened."""
    path = Path(path)
    try:
        _check_input(path, os.stat(path), what, max_bytes, error)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
        with os.fdopen(fd, "rb") as f:
            _check_input(path, os.fstat(fd), what, max_bytes, error)  # the path may have been swapped meanwhile
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise error(f"{path}: cannot read the {what} file ({e.strerror}); check the path") from None
    if len(data) > max_bytes:
        raise error(f"{path}: it grew past {max_bytes >> 20} MB while being read; is this the right file?")
    return data


def _check_input(path: Path, st: os.stat_result, what: str, max_bytes: int, error: type) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: not a regular file ({_kind(st.st_mode)}); give the {what} file itself")
    if st.st_size > max_bytes:
        raise error(f"{path}: {st.st_size / (1 << 20):.1f} MB is too large for a {what} (at most "
                    f"{max_bytes >> 20} MB); is this the right file?")


# ---------------------------------------------------------------------------------------------- sweep

def partial_writer(name: str) -> tuple[str, int] | None:
    """(host, pid) of the process that made temp file `name` (see `partial_path`), None if not one."""
    match = _PARTIAL_NAME.search(name)
    return None if match is None else (match["host"], int(match["pid"]))


def _writer_alive(name: str) -> bool | None:
    """Whether the process that owns temp file `name` still runs: None if it ran on another host."""
    writer = partial_writer(name)
    if writer is None or writer[0] != _host():
        return None
    try:
        os.kill(writer[1], 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return not _exited(writer[1])


def _exited(pid: int) -> bool:
    """Whether `pid` has exited but not been reaped yet (a zombie: a killed pool worker whose parent
    died too waits for init); False where /proc cannot tell."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] in (b"Z", b"X")
    except (OSError, IndexError):
        return False


def sweep_partials(folder: Path | str, older_than_s: float = FOREIGN_PARTIAL_AGE_S) -> list:
    """Remove the temp files (and temp folders) that killed writers left in `folder`: at once if their
    writer ran on this host and is dead, after `older_than_s` if it ran on another host (a farm node
    cannot be asked). A live writer's temp file is never touched."""
    folder, removed = Path(folder), []
    cutoff = time.time() - older_than_s
    for path in folder.glob(f".*{PARTIAL_MARK}*") if folder.is_dir() else ():
        alive = _writer_alive(path.name)
        try:
            if alive is False or (alive is None and path.lstat().st_mtime < cutoff):
                shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()
                removed.append(path)
        except FileNotFoundError:  # its writer renamed or removed it meanwhile
            pass
    for path in folder.glob(f".*{CLAIM_SUFFIX}") if folder.is_dir() else ():
        if _remove_unheld_claim(path):
            removed.append(path)
    return removed


def _remove_unheld_claim(lock: Path) -> bool:
    """Remove a claim file nobody holds (its holder was killed). Safe beside claimants: one that opened
    it meanwhile sees it gone once it holds the lock, and makes a new one (see `claim`)."""
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.unlink(lock)
        return True
    except OSError:  # held: its claimant is alive
        return False
    finally:
        os.close(fd)


def sweep_tree(root: Path | str) -> list:
    """sweep_partials in `root` and every folder below it (symlinks are not followed)."""
    removed = []
    for folder, subfolders, _ in os.walk(root):
        removed += sweep_partials(folder)
        subfolders[:] = [s for s in subfolders if PARTIAL_MARK not in s]
    return removed


# ---------------------------------------------------------------------------------------------- claims

@contextlib.contextmanager
def claim(path: Path | str) -> Iterator[None]:
    """Hold the claim on making `path`: one process at a time, the others wait here. The claim is an
    flock on `.<name>.claim` beside it (holding `host:pid`), so it ends with its holder, even on kill -9;
    the last holder removes the file."""
    path = Path(path)
    lock = path.with_name(f".{path.name}{CLAIM_SUFFIX}")
    make_folder(path.parent, path)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise FileError(os_error_message(lock, e)) from None
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                break  # the file we hold is still the claim (not one a previous holder removed)
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        with contextlib.suppress(OSError):  # who holds it, for people; a full disk must not stop the claim
            os.ftruncate(fd, 0)
            os.write(fd, f"{_host()}:{os.getpid()}\n".encode())
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)
