"""Every file format gazeiga reads or writes, each with its round-trip test: scene TOML, genome JSON,
BVH, gaze curves CSV, ballot CSV."""

import math


def is_number(value) -> bool:
    """A finite JSON/TOML number (not a bool); an integer too large for a float is not one."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def shown(value, limit: int = 40) -> str:
    """`repr(value)`, shortened for a message (a 5000-digit number or a long string)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit - 12]}... ({len(text)} characters)"
