"""The 17-gene chromosome g = {target_j, p_x, p_y, p_z, t_start, t_in, t_out, t_end, BM_e/h/b, TA_e/h/b,
MA_e/h/b} (paper section 4) in physical units: the gaze controller's parameters.

Its file form is `gazeiga.formats.genome_json`; its normalised [0, 1]^16 form, the one the GA breeds,
is `gazeiga.ga.space.GenomeSpace`.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

JOINT_GROUPS = ("eye", "head", "chest")  # the order of every (eye, head, chest) tuple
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
