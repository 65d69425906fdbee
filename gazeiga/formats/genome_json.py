"""Genome JSON: read and validate a hand-written genome; errors name the file, the line and the key.

Format (angles in degrees, times in seconds, targets by their scene name): see README.md, "Genome JSON".
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from gazeiga.anim.genome import JOINT_GROUPS, TIME_KEYS, Genome
from gazeiga.errors import GenomeError
from gazeiga.formats import shown
from gazeiga.fsio import read_input
from gazeiga.ga.space import GenomeSpace
from gazeiga.values import is_number


def _json_key_line(text: str, key: str) -> int | None:
    """Line of `key` ("blend.head", "offset[1]") in a JSON text: each dotted part is searched as a
    quoted key after the previous one."""
    position = 0
    for part in re.sub(r"\[\d+\]$", "", key).split("."):
        match = re.compile(rf'"{re.escape(part)}"\s*:').search(text, position)
        if match is None:
            return None
        position = match.start()
    return text.count("\n", 0, position) + 1


def _number(where: str, key: str, value) -> float:
    if not is_number(value):
        raise GenomeError(f"{key} must be a number, got {shown(value)}", where=where, key=key)
    return float(value)


def _joints(where: str, data: dict, key: str) -> tuple:
    table = data.get(key)
    if not isinstance(table, dict) or set(table) != set(JOINT_GROUPS):
        raise GenomeError(f"{key} must be an object with exactly the keys eye, head, chest, like "
                          f"{{\"eye\": 1.0, \"head\": 0.5, \"chest\": 0.2}}; got {shown(table)}", where=where, key=key)
    return tuple(_number(where, f"{key}.{g}", table[g]) for g in JOINT_GROUPS)


def genome_from_dict(data, space: GenomeSpace, where: str = "genome") -> Genome:
    """Build and validate a Genome from its JSON object."""
    allowed = ("target", "offset", *TIME_KEYS, "blend", "threshold", "max")
    if not isinstance(data, dict):
        raise GenomeError(f"must be a JSON object with keys {', '.join(allowed)}", where=where)
    for key in data:
        if key not in allowed:
            raise GenomeError(f"unknown key {key!r}; allowed: {', '.join(allowed)}", where=where, key=key)
    for key in allowed:
        if key not in data:
            raise GenomeError(f"missing key {key!r}", where=where)
    offset = data["offset"]
    if not isinstance(offset, list) or len(offset) != 3:
        raise GenomeError(f"offset must be a list of 3 numbers [p_x, p_y, p_z] in metres, got {shown(offset)}",
                          where=where, key="offset")
    if not isinstance(data["target"], str):
        raise GenomeError(f"target must be a target name string, got {shown(data['target'])}", where=where,
                          key="target")
    genome = Genome(data["target"], tuple(_number(where, f"offset[{i}]", v) for i, v in enumerate(offset)),
                    *(_number(where, k, data[k]) for k in TIME_KEYS),
                    _joints(where, data, "blend"), _joints(where, data, "threshold"), _joints(where, data, "max"))
    space.validate(genome, where)
    return genome


def load_genome(path: str | Path, space: GenomeSpace) -> Genome:
    """Read and validate a genome JSON file; errors name the file and the key."""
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
        return genome_from_dict(data, space, where=str(path))
    except GenomeError as e:
        line = _json_key_line(text, e.key) if e.key else None
        if line is None:
            raise
        raise GenomeError(e.reason, where=f"{path}:{line}", key=e.key) from None
