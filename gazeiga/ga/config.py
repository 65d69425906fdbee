"""The IGA's settings (paper section 5) and the checks that keep them meaningful. Pure Python."""

from __future__ import annotations

from dataclasses import dataclass

from gazeiga.values import is_number, is_whole

SELECTION_PRESSURE = 1.8  # default linear-ranking pressure (see IGAConfig)
MUTATION_RATE = 1.0 / 16.0  # default per-gene mutation probability (see IGAConfig)


def is_power_of_two(n: int) -> bool:
    return n >= 1 and (n & (n - 1)) == 0


def n_rounds(population: int) -> int:
    """Rounds of a knockout bracket over `population` (a power of two): 8 -> 3."""
    if not is_whole(population) or population < 2 or not is_power_of_two(int(population)):
        raise ValueError(f"population must be a power of two >= 2, got {population!r}")
    return int(population).bit_length() - 1


@dataclass(frozen=True)
class IGAConfig:
    """Parameters of one IGA run (paper section 5); call `validate()` before use.

    - `population`: individuals per generation, a power of two so the bracket is a full knockout tree
      (paper: 8, which costs the viewer 7 comparisons per generation).
    - `generations`: at most this many generations (paper: 10).
    - `e_champion`, `e_wide`, `e_narrow`: fitness of the champion and the penalty for losing clearly /
      narrowly (paper eq. 2-3); natural numbers with `e_narrow < e_wide < e_champion`, and
      `e_champion - rounds * e_wide > 0` so even a first-round loser of a chain of clear defeats keeps a
      positive fitness (the target draw divides by the fitness sum).
    - `elites`: best individuals copied unchanged into the next generation (their clip is reused).
    - `selection_pressure`: linear-ranking pressure s in [1, 2]: the best rank is drawn with probability
      s/n and the worst (2-s)/n. 1.8 pulls hard toward what the viewer liked, which matters with only
      10 generations, while the worst individual keeps a small chance (s < 2) so a population of 8
      does not collapse onto one parent.
    - `mutation_rate`: per-gene probability of a uniform redraw, 1/16 (about one of the 16 real genes
      per child, the usual 1/L rule); the target gene uses the same rate, so an extinct target can
      come back.
    - `undx_alpha`, `undx_beta`: UNDX standard deviations (Ono & Kobayashi's recommended 0.5, 0.35).
    """

    population: int = 8
    generations: int = 10
    e_champion: int = 10
    e_wide: int = 3
    e_narrow: int = 1
    elites: int = 2
    selection_pressure: float = SELECTION_PRESSURE
    mutation_rate: float = MUTATION_RATE
    undx_alpha: float = 0.5
    undx_beta: float = 0.35

    @classmethod
    def for_population(cls, population: int, **changes) -> "IGAConfig":
        """The paper's settings for another power-of-two population: as many elites as the paper's 2 of
        8 where there is room (1 of 2), and the champion's fitness raised just enough that a bracket
        of more rounds keeps every fitness positive (16: 13). For 8 it is the paper's exactly."""
        rounds = n_rounds(population)
        e_champion = max(cls.e_champion, rounds * cls.e_wide + 1)
        return cls(population=population, e_champion=e_champion, elites=min(cls.elites, population // 2), **changes)

    def validate(self) -> "IGAConfig":
        """Raise ValueError naming the first bad field and what is allowed; return self when valid."""
        rounds = n_rounds(self.population)
        if not is_whole(self.generations) or self.generations < 1:
            raise ValueError(f"generations must be an integer >= 1, got {self.generations!r}")
        for name in ("e_champion", "e_wide", "e_narrow"):
            value = getattr(self, name)
            if not is_whole(value):
                raise ValueError(f"{name} must be a natural number (paper eq. 3), got {value!r}")
        if not 0 < self.e_narrow < self.e_wide < self.e_champion:
            raise ValueError(
                "fitness values must satisfy 0 < e_narrow < e_wide < e_champion, got "
                f"e_narrow={self.e_narrow}, e_wide={self.e_wide}, e_champion={self.e_champion}")
        lowest = self.e_champion - rounds * self.e_wide
        if lowest <= 0:
            raise ValueError(
                f"e_champion={self.e_champion} - {rounds} rounds * e_wide={self.e_wide} = {lowest}: "
                "the lowest possible fitness must be positive; raise e_champion or lower e_wide")
        if not is_whole(self.elites) or not 0 <= self.elites < self.population:
            raise ValueError(
                f"elites must be an integer in [0, population={self.population}), got {self.elites!r}")
        s = self.selection_pressure
        if not is_number(s) or not 1.0 <= s <= 2.0:
            raise ValueError(f"selection_pressure must be in [1, 2] (linear ranking), got {s!r}")
        r = self.mutation_rate
        if not is_number(r) or not 0.0 <= r <= 1.0:
            raise ValueError(f"mutation_rate must be a probability in [0, 1], got {r!r}")
        for name in ("undx_alpha", "undx_beta"):
            value = getattr(self, name)
            if not is_number(value) or value < 0:
                raise ValueError(f"{name} must be a finite standard deviation >= 0, got {value!r}")
        return self
