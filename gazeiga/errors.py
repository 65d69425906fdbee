"""Domain errors. Each message is one line a user can act on: the file (and line or key) and the fix.

The CLI turns every `GazeigaError` into `Error: <message>` and exit status 1; anything else is a bug.
A library message says what happened and what is needed, never which command or option to type: it is a
sequence of parts, text and the settings and steps it names as data (an `Option`, a `Need`), and each
front end words those its own way (the CLI as `--shifts` and as its command, `gazeiga.cli.common`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Need:
    """What the user must do next: `step` (a key of the workflow: "advance", "render", "fresh-ballot", ...,
    or a scene key to set: "character.scale" with its `value`), `text` the library's own words for it (a
    command words it as its own option), `run` the run directory it concerns ("" when none)."""

    step: str
    text: str
    run: str = ""
    value: object = None


@dataclass(frozen=True)
class Option:
    """A setting a message names: `name` its key ("shifts", "max-votes"), the library's own word for it;
    the CLI words it as its option (`--shifts`)."""

    name: str


def own_words(part) -> str:
    """The library's words for a part of a message: a need's text, an option's name."""
    if isinstance(part, Need):
        return part.text
    if isinstance(part, Option):
        return part.name
    return str(part)


def worded(parts, words: Callable = own_words) -> str:
    """`parts` (text, `Need`s, `Option`s) as one line, each need and option in `words`."""
    return "".join(p if isinstance(p, str) else words(p) for p in parts)


class GazeigaError(Exception):
    """Base of every user-facing error. Its message is `parts`: text, and the `Option`s and `Need`s it
    names; `need` is the workflow step that fixes it, if one is named."""

    def __init__(self, *parts):
        super().__init__(*parts)
        self.parts = parts

    @property
    def need(self) -> Need | None:
        return next((p for p in self.parts if isinstance(p, Need)), None)

    @property
    def options(self) -> tuple:
        """The names of the settings the message names (`Option.name`), in order."""
        return tuple(p.name for p in self.parts if isinstance(p, Option))

    def worded(self, words: Callable = own_words) -> str:
        """The message with its needs and options in a front end's `words` (the library's by default)."""
        return worded(self.parts, words)

    def __str__(self) -> str:
        return self.worded()


class SceneError(GazeigaError):
    """A scene TOML file is missing, malformed or out of range."""


class GenomeError(GazeigaError):
    """A genome (JSON file or value) is malformed or out of range. `where` names what was read, `key`
    the genome key at fault ("blend.head", "offset[1]"), so a file reader can add that key's line;
    `reason` the message after `where` in the library's words, `reason_parts` its parts."""

    def __init__(self, *reason, where: str = "", key: str = ""):
        super().__init__(*((f"{where}: ",) if where else ()), *reason)
        self.reason, self.reason_parts, self.where, self.key = worded(reason), reason, where, key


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
