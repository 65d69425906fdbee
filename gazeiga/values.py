"""What a plain value must be, asked the same way by every layer (settings, events, files, options).

Python's bool is an int (`True + True == 2`), so a `true` in a JSON or TOML file, or a `True` passed by
a caller, would pass for a count or a seed: every check here refuses bools.
"""

from __future__ import annotations

import math
import numbers


def is_whole(value, minimum: int | None = None) -> bool:
    """An integer (Python's or numpy's), not a bool, and at least `minimum` if one is given."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        return False
    return minimum is None or bool(value >= minimum)


def is_number(value) -> bool:
    """A finite real number, not a bool; an integer too large for a float is not one (a 5000-digit
    number in a file)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def is_unit(value) -> bool:
    """A number in [0, 1] (a gene in the GA's normalised space)."""
    return is_number(value) and bool(0.0 <= value <= 1.0)
