"""The space the GA breeds in: valid gene ranges taken from a scene, the unit [0, 1]^16 encoding,
repair of bred vectors and validation of hand-written genomes.

Two ways in, on purpose: `validate` is for genomes people write and REJECTS anything out of range
(naming the key and what is allowed); `repair_unit` is for vectors the GA breeds and quietly restores
the constraints (ordered times, TA < MA, everything inside its range).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim.genome import (
    BLEND,
    JOINT_GROUPS,
    MAX,
    MIN_MAX_DEG,
    N_REALS,
    OFFSET,
    THRESHOLD,
    TIME_KEYS,
    TIMES,
    Genome,
)
from gazeiga.anim.scene import Scene
from gazeiga.errors import GenomeError

_TA_GAP = 1e-6              # repair keeps TA at least this far (in unit terms) below MA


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
            raise GenomeError(f"target {genome.target!r} is not in the scene; "
                              f"choose one of {', '.join(self.target_names)}", where=where, key="target")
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
                raise GenomeError(f"threshold.{g} = {genome.threshold[i]:g} is out of range; allowed: "
                                  f"0 <= threshold.{g} < max.{g} ({genome.max[i]:g})",
                                  where=where, key=f"threshold.{g}")


def _check(where: str, key: str, value: float, lo: float, hi: float, why: str) -> None:
    if not lo <= value <= hi:
        raise GenomeError(f"{key} = {value:g} is out of range; allowed: [{lo:g}, {hi:g}] {why}".rstrip(), where=where,
                          key=key)
