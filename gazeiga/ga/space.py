"""The space the GA breeds in: valid gene ranges taken from a scene, the unit [0, 1]^n encoding,
repair of bred vectors and validation of hand-written genomes.

Two ways in, on purpose: `validate` is for genomes people write and REJECTS anything out of range
(naming the key and what is allowed); `repair_unit` is for vectors the GA breeds and quietly restores
the constraints (ordered times, TA < MA, everything inside its range).

Encoding (`gazeiga.anim.genome.Layout`), per gene, u in [0, 1]:
- offset of shift k (metres, in its target's frame): `offset_min + u (offset_max - offset_min)`;
- one shift (the paper's): each of the four times is `u * duration`; repair sorts them;
- K >= 2 shifts: 4K + 1 non-negative time gaps, summed from the clip's start into the timeline
  (`timeline`) and scaled so that the last gap, after the last removal, ends the clip: every vector
  is an ordered sequence, so UNDX and mutation never make an invalid one and repair only clips;
- blend `u` (0..1); threshold and max `u * cap` (degrees, the scene's limit of that joint); repair
  keeps max >= MIN_MAX_DEG and threshold < max.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim.genome import (
    BLEND,
    JOINT_GROUPS,
    MAX,
    MAX_SHIFTS,
    MIN_MAX_DEG,
    OFFSET,
    THRESHOLD,
    TIME_KEYS,
    TIMES,
    Genome,
    Layout,
    Shift,
)
from gazeiga.anim.scene import Scene
from gazeiga.errors import GenomeError

_TA_GAP = 1e-6              # repair keeps TA at least this far (in unit terms) below MA


@dataclass(frozen=True)
class GenomeSpace:
    """Valid ranges, taken from a scene: one offset box per target, times in [0, duration], joint caps;
    the GA's genomes have `n_shifts` gaze shifts, and a shift may look at the same target as the one
    before only if the scene says so (`repeat_targets`)."""

    target_names: tuple
    offset_min: np.ndarray   # (n_targets, 3)
    offset_max: np.ndarray   # (n_targets, 3)
    duration_s: float
    caps_deg: np.ndarray     # (3,) MA upper bound for eye, head, chest
    n_shifts: int = 1
    repeat_targets: bool = False

    @classmethod
    def from_scene(cls, scene: Scene, shifts: int = 1) -> "GenomeSpace":
        if not (isinstance(shifts, int) and 1 <= shifts <= MAX_SHIFTS):
            raise ValueError(f"shifts must be a whole number from 1 to {MAX_SHIFTS}, got {shifts!r}")
        return cls(scene.target_names, np.array([t.offset_min for t in scene.targets]),
                   np.array([t.offset_max for t in scene.targets]), scene.duration_s,
                   np.array([scene.character.limits_deg[g] for g in JOINT_GROUPS]), shifts,
                   scene.repeat_targets)

    @property
    def n_targets(self) -> int:
        return len(self.target_names)

    @property
    def layout(self) -> Layout:
        return Layout(self.n_shifts)

    @property
    def n_genes(self) -> int:
        """Length of a unit vector: 16 for one shift, 7K + 10 for K."""
        return self.layout.size

    def _scales(self, target: int) -> tuple:
        """(lo (16,), span (16,)) of a one-shift genome: physical = lo + u * span."""
        lo = np.concatenate([self.offset_min[target], np.zeros(4), np.zeros(3), np.zeros(3), np.zeros(3)])
        span = np.concatenate([self.offset_max[target] - self.offset_min[target],
                               np.full(4, self.duration_s), np.ones(3), self.caps_deg, self.caps_deg])
        return lo, span

    def decode(self, targets, u: np.ndarray) -> Genome:
        """Unit vector of a repaired individual -> physical Genome. `targets`: its K target indices, in order."""
        targets, u = self._targets(targets), np.asarray(u, float)
        if self.n_shifts == 1:  # the paper's chromosome (Layout(1)): its own time and offset scales
            target = targets[0]
            lo, span = self._scales(target)
            v = np.clip(lo + np.asarray(u, float) * span, lo, lo + span)  # no 1-ulp escapes past a bound
            v[MAX] = np.maximum(v[MAX], MIN_MAX_DEG)
            v = [float(x) for x in v]
            return Genome.single(self.target_names[target], tuple(v[OFFSET]), *v[TIMES],
                                 tuple(v[BLEND]), tuple(v[THRESHOLD]), tuple(v[MAX]))
        layout = self.layout
        times = timeline(u[layout.times], self.n_shifts, self.duration_s)
        shifts = []
        for k, j in enumerate(targets):
            lo, hi = self.offset_min[j], self.offset_max[j]
            offset = np.clip(lo + u[layout.offset(k)] * (hi - lo), lo, hi)
            shifts.append(Shift(self.target_names[j], tuple(float(x) for x in offset), *(float(t) for t in times[k])))
        caps = self.caps_deg
        blend = np.clip(u[layout.blend], 0.0, 1.0)
        threshold = np.clip(u[layout.threshold] * caps, 0.0, caps)
        limit = np.maximum(np.clip(u[layout.max] * caps, 0.0, caps), MIN_MAX_DEG)
        return Genome(tuple(shifts), *(tuple(float(x) for x in v) for v in (blend, threshold, limit)))

    def _targets(self, targets) -> tuple:
        targets = tuple(int(j) for j in np.asarray(targets).reshape(-1))
        if len(targets) != self.n_shifts:
            raise ValueError(f"{len(targets)} targets for a genome of {self.n_shifts} shifts")
        return targets

    def encode(self, genome: Genome) -> tuple:
        """Physical Genome -> (its K target indices as a tuple, unit vector);
        degenerate ranges encode as 0.5. The genome must have `n_shifts` shifts."""
        if genome.n_shifts != self.n_shifts:
            raise ValueError(f"a genome of {genome.n_shifts} shifts in a space of {self.n_shifts}")
        if self.n_shifts == 1:
            target = self.target_names.index(genome.shifts[0].target)
            lo, span = self._scales(target)
            v = np.array(genome.reals)
            with np.errstate(divide="ignore", invalid="ignore"):
                u = np.where(span > 0, (v - lo) / np.where(span > 0, span, 1.0), 0.5)
            return (target,), u
        layout = self.layout
        targets = tuple(self.target_names.index(s.target) for s in genome.shifts)
        u = np.empty(layout.size)
        for k, (shift, j) in enumerate(zip(genome.shifts, targets)):
            u[layout.offset(k)] = _unit(np.array(shift.offset), self.offset_min[j], self.offset_max[j])
        u[layout.times] = timeline_gaps(np.array([s.times for s in genome.shifts]), self.duration_s)
        u[layout.blend] = np.array(genome.blend)
        u[layout.threshold] = _unit(np.array(genome.threshold), 0.0, self.caps_deg)
        u[layout.max] = _unit(np.array(genome.max), 0.0, self.caps_deg)
        return targets, u

    def repair_unit(self, U: np.ndarray) -> np.ndarray:
        """Restore the constraints on bred unit vectors (n, genes) or (genes,); idempotent.

        Clip to [0, 1]; for one shift sort the four times (t_start <= t_in <= t_out <= t_end; a
        sequence's time gaps are ordered by construction); per joint, swap TA and MA if TA > MA, lift
        MA to MIN_MAX_DEG, and keep TA strictly below MA."""
        layout = self.layout
        U = np.clip(np.array(U, dtype=float), 0.0, 1.0)
        flat = U.reshape(-1, layout.size)
        if self.n_shifts == 1:
            flat[:, TIMES] = np.sort(flat[:, TIMES], axis=1)
        ta, ma = flat[:, layout.threshold].copy(), flat[:, layout.max].copy()
        ta, ma = np.minimum(ta, ma), np.maximum(ta, ma)
        ma = np.maximum(ma, MIN_MAX_DEG / self.caps_deg)
        flat[:, layout.threshold] = np.minimum(ta, ma - _TA_GAP)
        flat[:, layout.max] = ma
        return flat.reshape(U.shape)

    def random_unit(self, k: int, rng: np.random.Generator) -> np.ndarray:
        """(k, genes) uniform draws in the valid space, repaired."""
        return self.repair_unit(rng.random((k, self.n_genes)))

    def validate(self, genome: Genome, where: str = "genome") -> None:
        """Raise GenomeError naming the key and the allowed range (no clamping). Any number of shifts
        from 1 to MAX_SHIFTS is valid here (a run checks that it is its own)."""
        if not 1 <= genome.n_shifts <= MAX_SHIFTS:
            why = (f"remove {genome.n_shifts - MAX_SHIFTS} of them" if genome.n_shifts else "give at least one")
            raise GenomeError(f"a genome has 1 to {MAX_SHIFTS} gaze shifts, got {genome.n_shifts}; {why}",
                              where=where, key="shifts")
        for k, shift in enumerate(genome.shifts):
            self._validate_shift(where, "" if genome.n_shifts == 1 else f"shifts[{k}].", shift)
            if k:
                self._validate_order(where, k, genome.shifts[k - 1], shift)
        for i, g in enumerate(JOINT_GROUPS):
            cap = float(self.caps_deg[i])
            _check(where, f"blend.{g}", genome.blend[i], 0.0, 1.0, "")
            _check(where, f"max.{g}", genome.max[i], MIN_MAX_DEG, cap, f"(degrees; the scene's {g} limit is {cap:g})")
            if not 0.0 <= genome.threshold[i] < genome.max[i]:
                raise GenomeError(f"threshold.{g} = {genome.threshold[i]:g} is out of range; allowed: "
                                  f"0 <= threshold.{g} < max.{g} ({genome.max[i]:g})",
                                  where=where, key=f"threshold.{g}")

    def _validate_shift(self, where: str, key: str, shift: Shift) -> None:
        """One shift's where and when (`key`: "" for the paper's flat form, else "shifts[k].")."""
        if shift.target not in self.target_names:
            raise GenomeError(f"{key}target {shift.target!r} is not in the scene; "
                              f"choose one of {', '.join(self.target_names)}", where=where, key=f"{key}target")
        j = self.target_names.index(shift.target)
        for axis, v, lo, hi in zip("xyz", shift.offset, self.offset_min[j], self.offset_max[j]):
            _check(where, f"{key}offset[{'xyz'.index(axis)}]", v, lo, hi, f"({axis} inside {shift.target}'s offset box)")
        previous, previous_key = 0.0, "0"
        for name, v in zip(TIME_KEYS, shift.times):
            _check(where, f"{key}{name}", v, previous, self.duration_s,
                   f"(times in order: 0 <= t_start <= t_in <= t_out <= t_end <= {self.duration_s:g} s;"
                   f" {name} must be >= {previous_key})")
            previous, previous_key = v, name

    def _validate_order(self, where: str, k: int, before: Shift, shift: Shift) -> None:
        """Shift k after shift k - 1: its switch starts once the previous keep is over and is complete
        once the previous removal is (`gazeiga.anim.sequence`); no target twice in a row unless allowed."""
        this, prev = f"shifts[{k}]", f"shifts[{k - 1}]"
        if shift.t_start < before.t_out:
            raise GenomeError(f"{this}.t_start = {shift.t_start:g} is before {prev}.t_out = {before.t_out:g}: shifts "
                              f"must be in time order, each starting once the previous keep is over; make "
                              f"{this}.t_start >= {before.t_out:g} or list the shifts in time order",
                              where=where, key=f"{this}.t_start")
        if shift.t_in < before.t_end:
            raise GenomeError(f"{this}.t_in = {shift.t_in:g} is before {prev}.t_end = {before.t_end:g}: a shift's "
                              f"switch may overlap the previous removal but must not end before it; make "
                              f"{this}.t_in >= {before.t_end:g} or {prev}.t_end <= {shift.t_in:g}",
                              where=where, key=f"{this}.t_in")
        if shift.target == before.target and not self.repeat_targets:
            raise GenomeError(f"{this}.target {shift.target!r} is the target of {prev} too; the scene does not let "
                              "a shift look at the same target as the one before: choose another target, merge the "
                              "two shifts, or set repeat_targets = true in the scene", where=where, key=f"{this}.target")


def timeline(gaps: np.ndarray, n_shifts: int, duration_s: float) -> np.ndarray:
    """`(K, 4)` times (t_start, t_in, t_out, t_end per shift, seconds) of K >= 2 shifts from the
    4K + 1 gaps `gaps` in [0, 1], in this order: the first t_start; per shift the switch
    (t_in - max(t_start, previous t_end)) and the keep (t_out - t_in); then between shift k and k + 1
    the next start and this removal, both from t_out (so either may come first: separated or direct
    shifts); the last removal; and the rest of the clip. The chain is scaled so it ends at
    `duration_s`; every gap vector gives times ordered as `gazeiga.anim.sequence` requires."""
    g = np.clip(np.asarray(gaps, float), 0.0, 1.0)
    out = np.empty((n_shifts, 4))
    start, previous_end, i = g[0], 0.0, 1
    for k in range(n_shifts):
        t_in = max(start, previous_end) + g[i]
        t_out = t_in + g[i + 1]
        if k + 1 < n_shifts:
            next_start, t_end = t_out + g[i + 2], t_out + g[i + 3]
            i += 4
        else:
            next_start, t_end = None, t_out + g[i + 2]
            i += 3
        out[k] = (start, t_in, t_out, t_end)
        start, previous_end = next_start, t_end
    total = out[-1, 3] + g[i]
    if total <= 0.0:
        return np.zeros_like(out)
    return np.clip(duration_s * out / total, 0.0, duration_s)


def timeline_gaps(times: np.ndarray, duration_s: float) -> np.ndarray:
    """The inverse of `timeline`: `(4K + 1,)` gaps in [0, 1] (the largest is 1) of ordered times `(K, 4)`."""
    times = np.asarray(times, float)
    gaps, previous_end = [times[0, 0]], 0.0
    for k, (start, t_in, t_out, t_end) in enumerate(times):
        gaps += [t_in - max(start, previous_end), t_out - t_in]
        gaps += [times[k + 1, 0] - t_out, t_end - t_out] if k + 1 < len(times) else [t_end - t_out]
        previous_end = t_end
    gaps.append(duration_s - times[-1, 3])
    gaps = np.maximum(np.array(gaps), 0.0)
    return gaps / gaps.max() if gaps.max() > 0 else np.full(len(gaps), 0.5)


def _unit(value: np.ndarray, lo, hi) -> np.ndarray:
    """(value - lo) / (hi - lo), 0.5 where the range is empty."""
    span = np.asarray(hi, float) - np.asarray(lo, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(span > 0, (value - lo) / np.where(span > 0, span, 1.0), 0.5)


def _check(where: str, key: str, value: float, lo: float, hi: float, why: str) -> None:
    if not lo <= value <= hi:
        raise GenomeError(f"{key} = {value:g} is out of range; allowed: [{lo:g}, {hi:g}] {why}".rstrip(), where=where,
                          key=key)
