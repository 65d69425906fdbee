"""The chromosome in physical units: the gaze controller's parameters.

The paper's chromosome (section 4) is one gaze behaviour, 17 genes g = {target_j, p_x, p_y, p_z,
t_start, t_in, t_out, t_end, BM_e/h/b, TA_e/h/b, MA_e/h/b}. A shot is a short sequence of K such
behaviours (`--shifts K`, 1..MAX_SHIFTS): each `Shift` says where and when (target, offset, the four
times), and the blend, threshold and limit per joint say how, once for the character across all of
them. K = 1 is the paper's chromosome exactly.

Its file form is `gazeiga.formats.genome_json`; its normalised [0, 1]^n form, the one the GA breeds,
is `gazeiga.ga.space.GenomeSpace`, with the index layout `Layout` below.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

JOINT_GROUPS = ("eye", "head", "chest")  # the order of every (eye, head, chest) tuple
MAX_SHIFTS = 4              # gaze shifts a clip may hold (`--shifts`)
N_REALS = 16                # real genes of the paper's one-shift chromosome
# Index layout of the paper's unit vector u (16,): shared with the GA engine and the history CSV.
OFFSET = slice(0, 3)
TIMES = slice(3, 7)
BLEND = slice(7, 10)
THRESHOLD = slice(10, 13)
MAX = slice(13, 16)
GENE_NAMES = ("p_x", "p_y", "p_z", "t_start", "t_in", "t_out", "t_end",
              "BM_e", "BM_h", "BM_b", "TA_e", "TA_h", "TA_b", "MA_e", "MA_h", "MA_b")
TIME_KEYS = ("t_start", "t_in", "t_out", "t_end")
SHIFT_KEYS = ("target", "offset", *TIME_KEYS)
HOW_KEYS = ("blend", "threshold", "max")
MIN_MAX_DEG = 1.0           # a joint limit below this would make the joint pointless


@dataclass(frozen=True)
class Layout:
    """Where each gene of a K-shift genome sits in its unit vector u.

    K = 1 (the paper's): offset 0:3, the four times 3:7 (each a fraction of the clip), blend 7:10,
    threshold 10:13, max 13:16. K >= 2: the K offsets 0:3K (shift k at 3k:3k+3), then 4K + 1 time
    gaps (`gazeiga.ga.space` sums them into an ordered timeline), then blend, threshold and max."""

    n_shifts: int

    def offset(self, k: int) -> slice:
        return slice(3 * k, 3 * k + 3)

    @property
    def times(self) -> slice:
        start = 3 * self.n_shifts
        return slice(start, start + (4 if self.n_shifts == 1 else 4 * self.n_shifts + 1))

    @property
    def blend(self) -> slice:
        return slice(self.times.stop, self.times.stop + 3)

    @property
    def threshold(self) -> slice:
        return slice(self.blend.stop, self.blend.stop + 3)

    @property
    def max(self) -> slice:
        return slice(self.threshold.stop, self.threshold.stop + 3)

    @property
    def size(self) -> int:
        """Length of u: 16 for K = 1, 7K + 10 for K >= 2."""
        return self.max.stop


def gene_names(n_shifts: int) -> tuple:
    """Names of `Genome.reals` (physical values): GENE_NAMES for one shift; for K >= 2 each shift's
    offset and times with the shift's number (`p_x_1`, ..., `t_end_2`), then the joint genes."""
    if n_shifts == 1:
        return GENE_NAMES
    per_shift = GENE_NAMES[:7]
    return (*(f"{name}_{k + 1}" for k in range(n_shifts) for name in per_shift), *GENE_NAMES[7:])


@dataclass(frozen=True)
class Shift:
    """One gaze behaviour: look at `target` (a scene target's name) at `offset` (3,) m in its own
    frame; switch over [t_start, t_in], keep until t_out, remove until t_end (seconds)."""

    target: str
    offset: tuple
    t_start: float
    t_in: float
    t_out: float
    t_end: float

    @property
    def times(self) -> tuple:
        return (self.t_start, self.t_in, self.t_out, self.t_end)

    def to_dict(self) -> dict:
        return {"target": self.target, "offset": [float(x) for x in self.offset],
                **{k: float(v) for k, v in zip(TIME_KEYS, self.times)}}


@dataclass(frozen=True)
class Genome:
    """Physical gaze parameters: `shifts`, a tuple of 1..MAX_SHIFTS `Shift`s ordered in time, and how
    the character looks in all of them: blend/threshold/max, each an (eye, head, chest) tuple
    (threshold and max in degrees)."""

    shifts: tuple
    blend: tuple
    threshold: tuple
    max: tuple

    @classmethod
    def single(cls, target: str, offset: tuple, t_start: float, t_in: float, t_out: float, t_end: float,
               blend: tuple, threshold: tuple, max: tuple) -> "Genome":
        """The paper's one-shift genome, its genes in the paper's order."""
        return cls((Shift(target, tuple(offset), t_start, t_in, t_out, t_end),), tuple(blend), tuple(threshold),
                   tuple(max))

    @property
    def n_shifts(self) -> int:
        return len(self.shifts)

    @property
    def targets(self) -> tuple:
        """The target name of each shift, in order."""
        return tuple(s.target for s in self.shifts)

    @property
    def reals(self) -> tuple:
        """The real genes in `gene_names(n_shifts)` order (physical units): the 16 of GENE_NAMES for
        one shift."""
        where_when = (x for s in self.shifts for x in (*s.offset, *s.times))
        return (*where_when, *self.blend, *self.threshold, *self.max)

    def to_dict(self) -> dict:
        """The genome JSON object: the paper's flat form for one shift, else `{"shifts": [...], ...}`."""
        joints = lambda v: {g: float(x) for g, x in zip(JOINT_GROUPS, v)}  # noqa: E731
        how = {"blend": joints(self.blend), "threshold": joints(self.threshold), "max": joints(self.max)}
        if self.n_shifts == 1:
            return {**self.shifts[0].to_dict(), **how}
        return {"shifts": [s.to_dict() for s in self.shifts], **how}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    def canonical_json(self) -> str:
        """JSON with sorted keys and no spaces: the form that is hashed and handed to render jobs."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    def content_hash(self, *extra: str) -> str:
        """sha256 of the canonical JSON plus `extra` strings (scene digest, render settings)."""
        return hashlib.sha256("\n".join((self.canonical_json(), *extra)).encode()).hexdigest()

    def describe(self) -> str:
        """The shifts in order, for people: `car 2.2-5.0 s, then pedestrian 4.6-6.0 s`."""
        return ", then ".join(f"{s.target} {s.t_start:.1f}-{s.t_end:.1f} s" for s in self.shifts)
