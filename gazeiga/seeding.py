"""Every random draw in gazeiga comes from a Generator derived here from (run seed, generation, purpose).

Deriving instead of sharing one stream means the draws of generation g do not depend on how many
draws happened before in the process: a resumed run equals an uninterrupted one.
"""

from __future__ import annotations

import numpy as np

# Stable codes: changing one changes every run's replay.
PURPOSES = {
    "init": 0,        # generation 0 population
    "placement": 1,   # left/right side of each match
    "breed": 2,       # selection, UNDX, target draw, mutation
    "tiebreak": 3,    # a tied vote aggregate
    "rater": 4,       # simulated rater noise
    "repeats": 5,     # a gaze sequence's target repeated by mutation, drawn again
    "stakes": 6,      # an engine's draws of which individual is its best (a quorum's `Belief.stakes`)
}


def rng_for(seed: int, generation: int, purpose: str, *extra: int) -> np.random.Generator:
    """A fresh Generator for one purpose of one generation; `extra` ints separate sub-streams
    (for example round and match)."""
    if purpose not in PURPOSES:
        raise ValueError(f"unknown rng purpose {purpose!r}; known: {sorted(PURPOSES)}")
    key = (int(generation), PURPOSES[purpose], *(int(e) for e in extra))
    return np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=key))
