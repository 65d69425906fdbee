"""Genome JSON: read and validate a hand-written genome; errors name the file, the line and the key.

Format (angles in degrees, times in seconds, targets by their scene name): see README.md, "Genome JSON".
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from gazeiga.anim.genome import HOW_KEYS, JOINT_GROUPS, MAX_SHIFTS, SHIFT_KEYS, TIME_KEYS, Genome, Shift
from gazeiga.errors import GenomeError, Option
from gazeiga.formats import fields, shown
from gazeiga.fsio import read_input
from gazeiga.ga.space import GenomeSpace


def _json_key_line(text: str, key: str) -> int | None:
    """Line of `key` ("blend.head", "offset[1]", "shifts[1].t_start") in a JSON text: the first part is
    a key of the top-level object, each further part is searched as a quoted key after the previous
    one; after a list of objects (`shifts[1]`) the next part is the one of that object (its second
    occurrence after the list's key, or the last there is: a key only that object has)."""
    parts = key.split(".")
    position = _top_level_key(text, parts[0].partition("[")[0])
    if position is None:
        return None
    for previous, part in zip(parts, parts[1:]):
        index = previous.partition("[")[2]
        pattern = re.compile(rf'"{re.escape(part.partition("[")[0])}"\s*:')
        found = []
        for _ in range(int(index.rstrip("]")) + 1 if index else 1):
            match = pattern.search(text, found[-1].end() if found else position)
            if match is None:
                break
            found.append(match)
        if not found:
            return None
        position = found[-1].start()
    return text.count("\n", 0, position) + 1


def _top_level_key(text: str, name: str) -> int | None:
    """Offset of the key `name` of the outermost JSON object in `text` (strings skipped), or None."""
    depth, k = 0, 0
    while k < len(text):
        c = text[k]
        if c == '"':
            end = k + 1
            while end < len(text) and text[end] != '"':
                end += 2 if text[end] == "\\" else 1
            if depth == 1 and text[k + 1:end] == name and re.match(r"\s*:", text[end + 1:]):
                return k
            k = end + 1
            continue
        depth += c in "{[" and 1 or -(c in "}]")
        k += 1
    return None


def _checked(where: str, key: str, value, check, *args, **kwargs):
    """`value` checked by `check` (a `gazeiga.formats.fields` check); GenomeError names the key."""
    try:
        return check(value, *args, **kwargs)
    except fields.Bad as e:
        raise GenomeError(f"{key} {e}", where=where, key=key) from None


def _number(where: str, key: str, value) -> float:
    return float(_checked(where, key, value, fields.number))


def _joints(where: str, data: dict, key: str) -> tuple:
    table = data.get(key)
    if not isinstance(table, dict) or set(table) != set(JOINT_GROUPS):
        raise GenomeError(f"{key} must be an object with exactly the keys eye, head, chest, like "
                          f"{{\"eye\": 1.0, \"head\": 0.5, \"chest\": 0.2}}; got {shown(table)}", where=where, key=key)
    return tuple(_number(where, f"{key}.{g}", table[g]) for g in JOINT_GROUPS)


def _keys(where: str, data: dict, allowed: tuple, prefix: str = "") -> None:
    """Every key of `allowed` and no other."""
    for key in data:
        if key not in allowed:
            raise GenomeError(f"unknown key {prefix + key!r}; allowed: {', '.join(allowed)}", where=where,
                              key=prefix + key)
    for key in allowed:
        if key not in data:
            raise GenomeError(f"missing key {prefix + key!r}", where=where)


def _shift(where: str, data: dict, prefix: str = "") -> Shift:
    """One shift's where and when from its keys (`prefix`: "shifts[1]." in a sequence)."""
    offset = data["offset"]
    if not isinstance(offset, list) or len(offset) != 3:
        raise GenomeError(f"{prefix}offset must be a list of 3 numbers [p_x, p_y, p_z] in metres, got {shown(offset)}",
                          where=where, key=f"{prefix}offset")
    _checked(where, f"{prefix}target", data["target"], fields.text, called="a target name string")
    return Shift(data["target"], tuple(_number(where, f"{prefix}offset[{i}]", v) for i, v in enumerate(offset)),
                 *(_number(where, f"{prefix}{k}", data[k]) for k in TIME_KEYS))


def _shifts(where: str, data: dict) -> tuple:
    """The shifts of a sequence: `"shifts": [{target, offset, t_start, t_in, t_out, t_end}, ...]`."""
    items = data["shifts"]
    if not isinstance(items, list) or not 1 <= len(items) <= MAX_SHIFTS:
        raise GenomeError(f"shifts must be a list of 1 to {MAX_SHIFTS} objects with the keys {', '.join(SHIFT_KEYS)}, "
                          f"got {shown(items)}", where=where, key="shifts")
    shifts = []
    for k, item in enumerate(items):
        prefix = f"shifts[{k}]."
        if not isinstance(item, dict):
            raise GenomeError(f"shifts[{k}] must be an object with the keys {', '.join(SHIFT_KEYS)}, got {shown(item)}",
                              where=where, key="shifts")
        _keys(where, item, SHIFT_KEYS, prefix)
        shifts.append(_shift(where, item, prefix))
    return tuple(shifts)


def genome_from_dict(data, space: GenomeSpace, where: str = "genome") -> Genome:
    """Build and validate a Genome from its JSON object: the paper's flat form (one shift) or
    `{"shifts": [...], "blend", "threshold", "max"}`."""
    flat = (*SHIFT_KEYS, *HOW_KEYS)
    if not isinstance(data, dict):
        raise GenomeError(f"must be a JSON object with keys {', '.join(flat)} (one gaze shift), or shifts, "
                          f"{', '.join(HOW_KEYS)} (a sequence)", where=where)
    if "shifts" in data:
        both = [k for k in SHIFT_KEYS if k in data]
        if both:
            raise GenomeError(f"{both[0]!r} next to 'shifts': a genome is either the flat form of one gaze shift or a "
                              "'shifts' list; move the key into a shift of the list, or remove 'shifts'", where=where,
                              key=both[0])
        _keys(where, data, ("shifts", *HOW_KEYS))
        shifts = _shifts(where, data)
    else:
        _keys(where, data, flat)
        shifts = (_shift(where, data),)
    genome = Genome(shifts, _joints(where, data, "blend"), _joints(where, data, "threshold"),
                    _joints(where, data, "max"))
    space.validate(genome, where)
    return genome


def load_genome(path: str | Path, space: GenomeSpace, shifts: int | None = None) -> Genome:
    """Read and validate a genome JSON file; errors name the file and the key. With `shifts`, the
    genome must have that many gaze shifts (a run's or a simulation's)."""
    path = Path(path)
    try:
        text = read_input(path, "genome", error=GenomeError).decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise GenomeError(f"{path}: not UTF-8 text (byte {e.start}); save the genome as UTF-8 JSON") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise GenomeError(f"{path}:{e.lineno}: invalid JSON: {e.msg} (column {e.colno})") from None
    except (RecursionError, ValueError) as e:  # ValueError: a number of more than 4300 digits
        why = "arrays or objects nested too deeply" if isinstance(e, RecursionError) else "a number too long"
        raise GenomeError(f"{path}: invalid genome JSON ({why}); see scenes/demo-genome.json") from None
    try:
        genome = genome_from_dict(data, space, where=str(path))
    except GenomeError as e:
        line = _json_key_line(text, e.key) if e.key else None
        if line is None:
            raise
        raise GenomeError(*e.reason_parts, where=f"{path}:{line}", key=e.key) from None
    if shifts is not None and genome.n_shifts != shifts:
        raise GenomeError(f"the genome has {_count(genome.n_shifts)} and ", Option("shifts"), f" asks for {shifts}; "
                          "give ", Option("shifts"), f" {genome.n_shifts}, or a genome of {_count(shifts)}",
                          where=str(path))
    return genome


def _count(n: int) -> str:
    return f"{n} gaze shift{'s' if n != 1 else ''}"
