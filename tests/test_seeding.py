"""gazeiga.seeding: each (run seed, generation, purpose, extra) is its own stream, the same every time."""

from __future__ import annotations

import numpy as np
import pytest

from gazeiga.seeding import PURPOSES, rng_for


def draws(*key) -> np.ndarray:
    return rng_for(*key).random(8)


def test_the_same_key_gives_the_same_stream():
    assert np.array_equal(draws(7, 3, "breed"), draws(7, 3, "breed"))
    assert np.array_equal(draws(7, 3, "tiebreak", 2, 1), draws(7, 3, "tiebreak", 2, 1))


@pytest.mark.parametrize("other", [
    (8, 3, "breed"),                 # another run seed
    (7, 4, "breed"),                 # another generation: a resumed run must not replay generation 3's draws
    (7, 0, "breed"),
    (7, 3, "placement"),             # another purpose
    (7, 3, "breed", 1),              # a sub-stream
])
def test_every_part_of_the_key_gives_its_own_stream(other):
    assert not np.array_equal(draws(7, 3, "breed"), draws(*other))


def test_every_generation_and_purpose_is_a_distinct_stream():
    seen = {draws(1, g, p).tobytes() for g in range(12) for p in PURPOSES}
    assert len(seen) == 12 * len(PURPOSES)


def test_an_unknown_purpose_is_refused():
    with pytest.raises(ValueError, match="unknown rng purpose 'mutation'"):
        rng_for(1, 0, "mutation")
