"""The 17-gene chromosome g = {target_j, p_x, p_y, p_z, t_start, t_in, t_out, t_end, BM_e/h/b, TA_e/h/b,
MA_e/h/b} (paper section 4): physical form, JSON form, and the normalised [0, 1]^16 form the GA breeds.

Two ways in, on purpose: `genome_from_json` is for files people write and REJECTS anything out of
range (naming the key and what is allowed); `repair_unit` is for vectors the GA breeds and quietly
restores the constraints (ordered times, TA < MA, everything inside its range).
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

from gazeiga.errors import GenomeError
from gazeiga.scene import JOINT_GROUPS, Scene

N_REALS = 16
# Index layout of the unit vector u (16,): shared with the GA engine and the history CSV.
OFFSET = slice(0, 3)
TIMES = slice(3, 7)
BLEND = slice(7, 10)
THRESHOLD = slice(10, 13)
MAX = slice(13, 16)
GENE_NAMES = ("p_x", "p_y", "p_z", "t_start", "t_in", "t_out", "t_end",
              "BM_e", "BM_h", "BM_b", "TA_e", "TA_h", "TA_b", "MA_e", "MA_h", "MA_b")
TIME_KEYS = ("t_start", "t_in", "t_out", "t_end")
MIN_MAX_DEG = 1.0           # a joint limit below this would make the joint pointless
_TA_GAP = 1e-6              # repair keeps TA at least this far (in unit terms) below MA


@dataclass(frozen=True)
class Genome:
    """Physical gaze parameters. Angles in degrees, times in seconds; blend/threshold/max are
    (eye, head, chest) tuples."""

    target: str
    offset: tuple
    t_start: float
    t_in: float
    t_out: float
    t_end: float
    blend: tuple
    threshold: tuple
    max: tuple

    @property
    def times(self) -> tuple:
        return (self.t_start, self.t_in, self.t_out, self.t_end)

    @property
    def reals(self) -> tuple:
        """The 16 real genes in GENE_NAMES order (physical units)."""
        return (*self.offset, *self.times, *self.blend, *self.threshold, *self.max)

    def to_dict(self) -> dict:
        joints = lambda v: {g: float(x) for g, x in zip(JOINT_GROUPS, v)}  # noqa: E731
        return {"target": self.target, "offset": [float(x) for x in self.offset],
                **{k: float(v) for k, v in zip(TIME_KEYS, self.times)},
                "blend": joints(self.blend), "threshold": joints(self.threshold), "max": joints(self.max)}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    def canonical_json(self) -> str:
        """JSON with sorted keys and no spaces: the form that is hashed and handed to render jobs."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    def content_hash(self, *extra: str) -> str:
        """sha256 of the canonical JSON plus `extra` strings (scene digest, render settings)."""
        return hashlib.sha256("\n".join((self.canonical_json(), *extra)).encode()).hexdigest()


@dataclass(frozen=True)
class GenomeSpace:
    """Valid ranges, taken from a scene: one offset box per target, times in [0, duration], joint caps."""

    target_names: tuple
    offset_min: np.ndarray   # (n_targets, 3)
    offset_max: np.ndarray   # (n_targets, 3)
    duration_s: float
    caps_deg: np.ndarray     # (3,) MA upper bound for eye, head, chest

    @classmethod
    def from_scene(cls, scene: Scene) -> "GenomeSpace":
        return cls(scene.target_names, np.array([t.offset_min for t in scene.targets]),
                   np.array([t.offset_max for t in scene.targets]), scene.duration_s,
                   np.array([scene.character.limits_deg[g] for g in JOINT_GROUPS]))

    @property
    def n_targets(self) -> int:
        return len(self.target_names)

    def _scales(self, target: int) -> tuple:
        """(lo (16,), span (16,)): physical = lo + u * span."""
        lo = np.concatenate([self.offset_min[target], np.zeros(4), np.zeros(3), np.zeros(3), np.zeros(3)])
        span = np.concatenate([self.offset_max[target] - self.offset_min[target],
                               np.full(4, self.duration_s), np.ones(3), self.caps_deg, self.caps_deg])
        return lo, span

    def decode(self, target: int, u: np.ndarray) -> Genome:
        """Unit vector (16,) of a repaired individual -> physical Genome."""
        lo, span = self._scales(target)
        v = np.clip(lo + np.asarray(u, float) * span, lo, lo + span)  # no 1-ulp escapes past a bound
        v[MAX] = np.maximum(v[MAX], MIN_MAX_DEG)
        v = [float(x) for x in v]
        return Genome(self.target_names[target], tuple(v[OFFSET]), *v[TIMES],
                      tuple(v[BLEND]), tuple(v[THRESHOLD]), tuple(v[MAX]))

    def encode(self, genome: Genome) -> tuple:
        """Physical Genome -> (target index, unit vector (16,)); degenerate ranges encode as 0.5."""
        target = self.target_names.index(genome.target)
        lo, span = self._scales(target)
        v = np.array(genome.reals)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(span > 0, (v - lo) / np.where(span > 0, span, 1.0), 0.5)
        return target, u

    def repair_unit(self, U: np.ndarray) -> np.ndarray:
        """Restore the constraints on bred unit vectors (n, 16) or (16,); idempotent.

        Clip to [0, 1]; sort the four times (t_start <= t_in <= t_out <= t_end); per joint, swap TA and MA
        if TA > MA, lift MA to MIN_MAX_DEG, and keep TA strictly below MA."""
        U = np.clip(np.array(U, dtype=float), 0.0, 1.0)
        flat = U.reshape(-1, N_REALS)
        flat[:, TIMES] = np.sort(flat[:, TIMES], axis=1)
        ta, ma = flat[:, THRESHOLD].copy(), flat[:, MAX].copy()
        ta, ma = np.minimum(ta, ma), np.maximum(ta, ma)
        ma = np.maximum(ma, MIN_MAX_DEG / self.caps_deg)
        flat[:, THRESHOLD] = np.minimum(ta, ma - _TA_GAP)
        flat[:, MAX] = ma
        return flat.reshape(U.shape)

    def random_unit(self, k: int, rng: np.random.Generator) -> np.ndarray:
        """(k, 16) uniform draws in the valid space, repaired."""
        return self.repair_unit(rng.random((k, N_REALS)))

    def validate(self, genome: Genome, where: str = "genome") -> None:
        """Raise GenomeError naming the key and the allowed range (no clamping)."""
        if genome.target not in self.target_names:
            raise _fail(where, "target", f"target {genome.target!r} is not in the scene; "
                              f"choose one of {', '.join(self.target_names)}")
        j = self.target_names.index(genome.target)
        for axis, v, lo, hi in zip("xyz", genome.offset, self.offset_min[j], self.offset_max[j]):
            _check(where, f"offset[{'xyz'.index(axis)}]", v, lo, hi, f"({axis} inside {genome.target}'s offset box)")
        previous, previous_key = 0.0, "0"
        for key, v in zip(TIME_KEYS, genome.times):
            _check(where, key, v, previous, self.duration_s,
                   f"(times in order: 0 <= t_start <= t_in <= t_out <= t_end <= {self.duration_s:g} s;"
                   f" {key} must be >= {previous_key})")
            previous, previous_key = v, key
        for i, g in enumerate(JOINT_GROUPS):
            cap = float(self.caps_deg[i])
            _check(where, f"blend.{g}", genome.blend[i], 0.0, 1.0, "")
            _check(where, f"max.{g}", genome.max[i], MIN_MAX_DEG, cap, f"(degrees; the scene's {g} limit is {cap:g})")
            if not 0.0 <= genome.threshold[i] < genome.max[i]:
                raise _fail(where, f"threshold.{g}", f"threshold.{g} = {genome.threshold[i]:g} is out of range; "
                                  f"allowed: 0 <= threshold.{g} < max.{g} ({genome.max[i]:g})")


def _fail(where: str, key: str, message: str) -> GenomeError:
    """A GenomeError that remembers its key, so `load_genome` can add the key's line."""
    error = GenomeError(f"{where}: {message}")
    error.key = key
    return error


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


def _check(where: str, key: str, value: float, lo: float, hi: float, why: str) -> None:
    if not lo <= value <= hi:
        raise _fail(where, key, f"{key} = {value:g} is out of range; allowed: [{lo:g}, {hi:g}] {why}".rstrip())


def _number(where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise _fail(where, key, f"{key} must be a number, got {value!r}")
    return float(value)


def _joints(where: str, data: dict, key: str) -> tuple:
    table = data.get(key)
    if not isinstance(table, dict) or set(table) != set(JOINT_GROUPS):
        raise _fail(where, key, f"{key} must be an object with exactly the keys eye, head, chest, "
                          f"like {{\"eye\": 1.0, \"head\": 0.5, \"chest\": 0.2}}; got {table!r}")
    return tuple(_number(where, f"{key}.{g}", table[g]) for g in JOINT_GROUPS)


def genome_from_dict(data, space: GenomeSpace, where: str = "genome") -> Genome:
    """Build and validate a Genome from its JSON object (DESIGN section 4)."""
    allowed = ("target", "offset", *TIME_KEYS, "blend", "threshold", "max")
    if not isinstance(data, dict):
        raise GenomeError(f"{where}: must be a JSON object with keys {', '.join(allowed)}")
    for key in data:
        if key not in allowed:
            raise _fail(where, key, f"unknown key {key!r}; allowed: {', '.join(allowed)}")
    for key in allowed:
        if key not in data:
            raise GenomeError(f"{where}: missing key {key!r}")
    offset = data["offset"]
    if not isinstance(offset, list) or len(offset) != 3:
        raise _fail(where, "offset", f"offset must be a list of 3 numbers [p_x, p_y, p_z] in metres, got {offset!r}")
    if not isinstance(data["target"], str):
        raise _fail(where, "target", f"target must be a target name string, got {data['target']!r}")
    genome = Genome(data["target"], tuple(_number(where, f"offset[{i}]", v) for i, v in enumerate(offset)),
                    *(_number(where, k, data[k]) for k in TIME_KEYS),
                    _joints(where, data, "blend"), _joints(where, data, "threshold"), _joints(where, data, "max"))
    space.validate(genome, where)
    return genome


def load_genome(path: str | FilePath, space: GenomeSpace) -> Genome:
    """Read and validate a genome JSON file; errors name the file and the key."""
    path = FilePath(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as e:
        raise GenomeError(f"{path}: cannot read the genome file ({e.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise GenomeError(f"{path}:{e.lineno}: invalid JSON: {e.msg} (column {e.colno})") from None
    try:
        return genome_from_dict(data, space, where=str(path))
    except GenomeError as e:
        line = _json_key_line(text, getattr(e, "key", ""))
        if line is None:
            raise
        raise GenomeError(f"{path}:{line}:{str(e)[len(str(path)) + 1:]}") from None
