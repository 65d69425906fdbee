"""The paired-comparison tournament (paper Fig. 4, eq. 2-3): knockout bracket and fitness. Pure.

The engine proposes matches (`first_round`, `next_round`); votes come back as `Result` values (one
rater's vote, or several raters' votes merged by `votes.aggregate`: the one winner/loser/clearly type). A match
is numbered from 1 within its round, as people and files see it; `a` is shown on the left (A) and
`b` on the right (B). Ids are any hashable value (the caller's individual ids).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Hashable, Iterable, Mapping, Sequence

import numpy as np

from gazeiga.ga.config import IGAConfig, is_power_of_two, n_rounds
from gazeiga.values import is_whole


@dataclass(frozen=True)
class Match:
    """One paired comparison: `round` and `number` count from 1 (round 1, match 1 of that round);
    `a` and `b` are individual ids in screen position (A = left, B = right)."""

    round: int
    number: int
    a: Hashable
    b: Hashable

    def __post_init__(self) -> None:
        if not is_whole(self.round) or self.round < 1:
            raise ValueError(f"match round must be an integer >= 1, got {self.round!r}")
        if not is_whole(self.number) or self.number < 1:
            raise ValueError(f"match number must be an integer >= 1, got {self.number!r}")
        if self.a == self.b:
            raise ValueError(f"match {self.label}: an individual cannot meet itself")

    @property
    def label(self) -> str:
        """`r<round>m<number>`, for messages."""
        return f"r{self.round}m{self.number}"


@dataclass(frozen=True)
class Result:
    """The outcome of `match`: which individual won (not which side) and whether clearly (A-1/B-1).

    How the votes decided it: `mean` score from a's side (+2 +1 -1 -2 a vote; 0.0 when not from votes),
    `n_votes` votes, `tie_broken` when a mean of 0 was decided by a draw.
    `draw`: the votes were evenly split and an auto quorum reads that as a draw: the winner goes on by
    the run's seeded draw and the loser loses no fitness to it (`tournament_fitness`)."""

    match: Match
    winner: Hashable
    loser: Hashable
    clearly: bool
    mean: float = 0.0
    n_votes: int = 1
    tie_broken: bool = False
    draw: bool = False

    def __post_init__(self) -> None:
        m = self.match
        if {self.winner, self.loser} != {m.a, m.b} or self.winner == self.loser:
            raise ValueError(
                f"result of {m.label}: winner {self.winner!r} and loser {self.loser!r} "
                f"must be the match's two individuals {m.a!r} and {m.b!r}")
        if not isinstance(self.clearly, (bool, np.bool_)):
            raise ValueError(f"result 'clearly' must be a bool, got {self.clearly!r}")
        if not isinstance(self.draw, (bool, np.bool_)) or self.draw and self.clearly:
            raise ValueError(f"result 'draw' must be a bool and a draw is never clear, got {self.draw!r}")


def _paired(pairs: list[tuple[Hashable, Hashable]], round_: int,
            rng: np.random.Generator) -> list[Match]:
    """Matches of one round, numbered from 1; each pair's sides are swapped with probability 1/2."""
    swap = rng.random(len(pairs)) < 0.5
    return [Match(round_, k, b, a) if s else Match(round_, k, a, b)
            for k, ((a, b), s) in enumerate(zip(pairs, swap), start=1)]


def first_round(ids: Sequence[Hashable], rng: np.random.Generator) -> list[Match]:
    """Round-1 matches in bracket order: ids[0] vs ids[1], ids[2] vs ids[3], ...; the side of each
    individual is drawn from `rng` (position bias). `ids`: distinct, a power of two >= 2 of them."""
    ids = list(ids)
    n_rounds(len(ids))
    if len(set(ids)) != len(ids):
        raise ValueError(f"tournament ids must be distinct, got {ids!r}")
    return _paired([(ids[2 * k], ids[2 * k + 1]) for k in range(len(ids) // 2)], 1, rng)


def _complete_round(results: Iterable[Result]) -> list[Result]:
    """The results of one round sorted by match number; ValueError unless numbers are 1..m."""
    results = sorted(results, key=lambda r: r.match.number)
    if not results:
        raise ValueError("no results given")
    rounds = {r.match.round for r in results}
    if len(rounds) != 1:
        raise ValueError(f"results mix rounds {sorted(rounds)}")
    numbers = [r.match.number for r in results]
    if numbers != list(range(1, len(results) + 1)):
        raise ValueError(
            f"round {results[0].match.round} is incomplete or has duplicates: "
            f"match numbers {numbers}, expected 1..{len(results)}")
    return results


def next_round(results: Iterable[Result], rng: np.random.Generator) -> list[Match]:
    """Matches of the next round: the winner of match 2k-1 meets the winner of match 2k (sides drawn
    from `rng`). `results`: every result of the previous round (any order)."""
    prev = _complete_round(results)
    if len(prev) == 1:
        raise ValueError("the final has been played: there is no next round")
    if not is_power_of_two(len(prev)):
        raise ValueError(
            f"round {prev[0].match.round} has {len(prev)} matches; a round has a power of two of them")
    pairs = [(prev[2 * k].winner, prev[2 * k + 1].winner) for k in range(len(prev) // 2)]
    return _paired(pairs, prev[0].match.round + 1, rng)


# --------------------------------------------------------------------------------------------------
# Fitness (paper eq. 2-3)


def _check_bracket(results: Sequence[Result]) -> list[list[Result]]:
    """Results grouped by round (round 1 first); ValueError unless they form one complete bracket."""
    by_round: dict[int, list[Result]] = {}
    for r in results:
        by_round.setdefault(r.match.round, []).append(r)
    if not by_round:
        raise ValueError("incomplete bracket: no results")
    if sorted(by_round) != list(range(1, len(by_round) + 1)):
        raise ValueError(f"incomplete bracket: rounds {sorted(by_round)}, expected 1..{len(by_round)}")
    rounds = [_complete_round(by_round[k]) for k in range(1, len(by_round) + 1)]
    n = 2 * len(rounds[0])
    if not is_power_of_two(n) or n_rounds(n) != len(rounds):
        raise ValueError(
            f"incomplete bracket: {n} individuals need {n_rounds(n) if is_power_of_two(n) else '?'} "
            f"rounds, got {len(rounds)}")
    ids = [i for r in rounds[0] for i in (r.match.a, r.match.b)]
    if len(set(ids)) != n:
        raise ValueError(f"incomplete bracket: round 1 repeats an individual: {ids!r}")
    for k in range(1, len(rounds)):
        prev, cur = rounds[k - 1], rounds[k]
        if len(cur) * 2 != len(prev):
            raise ValueError(
                f"incomplete bracket: round {k + 1} has {len(cur)} matches, expected {len(prev) // 2}")
        for j, r in enumerate(cur):
            expected = {prev[2 * j].winner, prev[2 * j + 1].winner}
            if {r.match.a, r.match.b} != expected:
                raise ValueError(
                    f"bracket mismatch: match {r.match.label} is {r.match.a!r} vs {r.match.b!r}, expected the "
                    f"winners {sorted(map(repr, expected))} of {prev[2 * j].match.label}, {prev[2 * j + 1].match.label}")
    return rounds


def tournament_fitness(results: Iterable[Result], cfg: IGAConfig) -> dict[Hashable, int]:
    """Fitness of every individual of a complete bracket (paper eq. 2-3).

    The champion gets `e_champion`; every other individual k gets `e_victor - e_result`, where
    `e_victor` is the final fitness of the individual that beat it and `e_result` is `e_wide` for a
    clear win, `e_narrow` for a narrow one and 0 for a draw (a panel split evenly: the votes say the two
    are equally suitable, so the seeded draw that sent one on takes no fitness from the other). Keys are in round-1 match order (a, b). ValueError if
    the results are not one complete bracket of `cfg.population` individuals.
    """
    cfg.validate()
    rounds = _check_bracket(list(results))
    if 2 * len(rounds[0]) != cfg.population:
        raise ValueError(
            f"bracket has {2 * len(rounds[0])} individuals, the config's population is {cfg.population}")
    fitness: dict[Hashable, int] = {rounds[-1][0].winner: int(cfg.e_champion)}
    for round_results in reversed(rounds):
        for r in round_results:
            penalty = 0 if r.draw else cfg.e_wide if r.clearly else cfg.e_narrow
            fitness[r.loser] = fitness[r.winner] - int(penalty)
    return {i: fitness[i] for r in rounds[0] for i in (r.match.a, r.match.b)}


def fitness_vector(fitness: Mapping[Hashable, float], ids: Sequence[Hashable]) -> np.ndarray:
    """`(n,) float` fitness in the order of `ids` (the population rows); KeyError names a missing id."""
    return np.array([fitness[i] for i in ids], dtype=float)
