"""What one field of a file or journal line must hold, checked one way for every reader: the scene TOML,
the genome JSON, the ballot CSV and the run's journal events.

Each check returns the value it was given, or raises `Bad`, whose text says what the field must be and
what it holds (`must be a number, got 'x'`); the reader puts where it is in front (`file:line: key: `,
`field votes[0].vote: `) and, where there is one, the fix after. Bools are never numbers (`values`).
"""

from __future__ import annotations

import re

from gazeiga.formats import shown
from gazeiga.values import is_number, is_whole

_WHOLE_CELL = re.compile(r"[0-9]{1,18}")   # longer is not an id or a count, and int() refuses 4300+ digits


class Bad(ValueError):
    """One field's value is not what it must be: `must be ..., got ...` (without where it is)."""


def _bad(must: str, value) -> Bad:
    return Bad(f"must be {must}, got {shown(value)}")


def number(value):
    """A finite number (not a bool)."""
    if not is_number(value):
        raise _bad("a number", value)
    return value


def whole(value, minimum: int = 0) -> int:
    """A whole number >= `minimum` (not a bool)."""
    if not is_whole(value, minimum):
        raise _bad(f"a whole number >= {minimum}", value)
    return value


def whole_text(cell: str) -> int:
    """A CSV cell holding a whole number (digits only), as an int."""
    if not _WHOLE_CELL.fullmatch(cell):
        raise _bad("a whole number", cell)
    return int(cell)


def text(value, *, empty: bool = True, called: str = "text") -> str:
    """A string (`called` names it as the format does: "text", "a string"); not empty unless `empty`."""
    if not isinstance(value, str) or (not empty and not value):
        raise _bad(f"{called}{'' if empty else ' (not empty)'}", value)
    return value


def flag(value) -> bool:
    if not isinstance(value, bool):
        raise _bad("true or false", value)
    return value


def table(value, called: str = "an object") -> dict:
    """A mapping (`called`: "an object" in JSON, "a table" in TOML)."""
    if not isinstance(value, dict):
        raise _bad(called, value)
    return value


def items(value) -> list:
    if not isinstance(value, list):
        raise _bad("a list", value)
    return value


def vector(value, like: str = "like [0.0, 1.0, 2.0]"):
    """A list of 3 numbers (`like`: an example, or what they are)."""
    if not (isinstance(value, (list, tuple)) and len(value) == 3 and all(is_number(x) for x in value)):
        raise _bad(f"a list of 3 numbers {like}", value)
    return value


def choice(value, allowed, fold=None):
    """One of `allowed`, as `fold(value)` if a fold is given (a ballot's `a-1` is A-1): the folded value;
    the error shows the value as written."""
    try:
        found = fold(value) if fold is not None else value
        known = not isinstance(value, bool) and found in allowed
    except TypeError:        # a list or table where a name belongs
        known = False
    if not known:
        raise _bad(f"one of {', '.join(map(str, allowed))}", value)
    return found
