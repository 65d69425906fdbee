"""Domain errors. Each message is one line a user can act on: the file (and line or key) and the fix.

The CLI turns every `GazeigaError` into `Error: <message>` and exit status 1; anything else is a bug.
A library message says what happened and what is needed, never which command to run: an error whose
fix is a step of the workflow carries it as a `Need`, which each front end words its own way (the CLI
names its command, `gazeiga.cli.common.NEXT_STEPS`).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Need:
    """What the user must do next: `step` (a key of the workflow: "advance", "render", "fresh-ballot", ...,
    or a scene key to set: "character.scale" with its `value`), `text` the library's own words for it (they
    appear in the message once: `[character] scale = 0.39`, which a command words as its own option),
    `run` the run directory it concerns ("" when none)."""

    step: str
    text: str
    run: str = ""
    value: object = None

    def worded(self, message: str, words: str) -> str:
        """`message` with the library's words for this need replaced by a front end's `words`."""
        return message.replace(self.text, words, 1)


class GazeigaError(Exception):
    """Base of every user-facing error; `need`: the workflow step that fixes it, if it is one."""

    def __init__(self, *args, need: Need | None = None):
        super().__init__(*args)
        self.need = need


class SceneError(GazeigaError):
    """A scene TOML file is missing, malformed or out of range."""


class GenomeError(GazeigaError):
    """A genome (JSON file or value) is malformed or out of range. `where` names what was read, `key`
    the genome key at fault ("blend.head", "offset[1]"), so a file reader can add that key's line."""

    def __init__(self, reason: str, *, where: str = "", key: str = ""):
        super().__init__(f"{where}: {reason}" if where else reason)
        self.reason, self.where, self.key = reason, where, key


class BallotError(GazeigaError):
    """A ballot/vote CSV file is malformed or does not match the run."""


class MotionError(GazeigaError):
    """A motion file (BVH) is malformed, or its skeleton cannot be mapped to the gaze joints."""


class RunError(GazeigaError):
    """A run directory is missing, locked, corrupted, or not in the state a command needs."""


class RenderError(GazeigaError):
    """Rendering could not start (no GL backend) or a clip failed to render."""


class VideoError(GazeigaError):
    """An MP4 could not be written or read back as expected."""


class ClipMismatch(VideoError):
    """A clip given to a pair is not what the pair was told to expect (size or length): `clip` names it."""

    def __init__(self, message: str, clip):
        super().__init__(message)
        self.clip = clip


class FarmError(GazeigaError):
    """A render job failed on every retry, or the cluster could not be reached."""


class ReviewError(GazeigaError):
    """A review folder cannot be written: a bad rater name, pairs not rendered, or a folder in the way."""


class FileError(GazeigaError):
    """A file or folder cannot be read or written: missing, not a regular file, too large, on a full
    disk or a read-only file system (`gazeiga.fsio` words every OSError this way)."""
