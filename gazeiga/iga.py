"""The interactive genetic algorithm of paper section 5 as a pure ask/tell engine (numpy only).

The engine proposes matches (`first_round`, `next_round`) and the next generation (`breed`); votes come
back as `Result` values. It never touches files, GL or a terminal, and every random function takes a
required `rng: numpy.random.Generator` (the run derives it with `gazeiga.seeding.rng_for`).

An individual, as the engine sees it, is a target index `int in [0, n_targets)` and a vector
`u: (16,) float in [0, 1]` of normalised real genes. The engine never decodes `u`: the caller (genome
module) passes a `repair` callable that maps bred children `(k, 16)` back into the valid set.

Population arrays: `targets (n,) int`, `U (n, 16) float`, `fitness (n,)`, rows in the same order.
Tournament ids are any hashable value (the caller's individual ids); `fitness` dicts are keyed by them.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Callable, Hashable, Iterable, Mapping, Sequence

import numpy as np

N_REAL = 16  # real genes per individual; the layout belongs to gazeiga.genome
SELECTION_PRESSURE = 1.8  # default linear-ranking pressure (see IGAConfig)
MUTATION_RATE = 1.0 / 16.0  # default per-gene mutation probability (see IGAConfig)
_DIRECTION_EPS = 1e-12  # |p2 - p1| below this (normalised units) counts as p1 == p2 in UNDX

Repair = Callable[[np.ndarray], np.ndarray]


def _is_int(x: object) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))


def _is_power_of_two(n: int) -> bool:
    return n >= 1 and (n & (n - 1)) == 0


def n_rounds(population: int) -> int:
    """Rounds of a knockout bracket over `population` (a power of two): 8 -> 3."""
    if not _is_int(population) or population < 2 or not _is_power_of_two(int(population)):
        raise ValueError(f"population must be a power of two >= 2, got {population!r}")
    return int(population).bit_length() - 1


# --------------------------------------------------------------------------------------------------
# Configuration


@dataclass(frozen=True)
class IGAConfig:
    """Parameters of one IGA run (paper section 5); call `validate()` before use.

    - `population`: individuals per generation, a power of two so the bracket is a full knockout tree
      (paper: 8, which costs the viewer 7 comparisons per generation).
    - `generations`: at most this many generations (paper: 10).
    - `e_champion`, `e_wide`, `e_narrow`: fitness of the champion and the penalty for losing clearly /
      narrowly (paper eq. 2-3); natural numbers with `e_narrow < e_wide < e_champion`, and
      `e_champion - rounds * e_wide > 0` so even a first-round loser of a chain of clear defeats keeps a
      positive fitness (the target draw divides by mean fitness).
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

    def validate(self) -> "IGAConfig":
        """Raise ValueError naming the first bad field and what is allowed; return self when valid."""
        rounds = n_rounds(self.population)
        if not _is_int(self.generations) or self.generations < 1:
            raise ValueError(f"generations must be an integer >= 1, got {self.generations!r}")
        for name in ("e_champion", "e_wide", "e_narrow"):
            value = getattr(self, name)
            if not _is_int(value):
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
        if not _is_int(self.elites) or not 0 <= self.elites < self.population:
            raise ValueError(
                f"elites must be an integer in [0, population={self.population}), got {self.elites!r}")
        s = self.selection_pressure
        if not isinstance(s, numbers.Real) or not 1.0 <= float(s) <= 2.0:
            raise ValueError(f"selection_pressure must be in [1, 2] (linear ranking), got {s!r}")
        r = self.mutation_rate
        if not isinstance(r, numbers.Real) or not 0.0 <= float(r) <= 1.0:
            raise ValueError(f"mutation_rate must be a probability in [0, 1], got {r!r}")
        for name in ("undx_alpha", "undx_beta"):
            value = getattr(self, name)
            if not isinstance(value, numbers.Real) or not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite standard deviation >= 0, got {value!r}")
        return self


# --------------------------------------------------------------------------------------------------
# Tournament bracket (paper Fig. 4)


@dataclass(frozen=True)
class Match:
    """One paired comparison: `round` counts from 1 (the first round), `index` from 0 within the
    round; `left`/`right` are individual ids in screen position (A = left, B = right)."""

    round: int
    index: int
    left: Hashable
    right: Hashable

    def __post_init__(self) -> None:
        if not _is_int(self.round) or self.round < 1:
            raise ValueError(f"match round must be an integer >= 1, got {self.round!r}")
        if not _is_int(self.index) or self.index < 0:
            raise ValueError(f"match index must be an integer >= 0, got {self.index!r}")
        if self.left == self.right:
            raise ValueError(f"match r{self.round}m{self.index}: an individual cannot meet itself")


@dataclass(frozen=True)
class Result:
    """The outcome of `match`: which individual won (not which side) and whether clearly (A-1/B-1)."""

    match: Match
    winner: Hashable
    loser: Hashable
    clearly: bool

    def __post_init__(self) -> None:
        m = self.match
        if not ((self.winner == m.left and self.loser == m.right)
                or (self.winner == m.right and self.loser == m.left)):
            raise ValueError(
                f"result of r{m.round}m{m.index}: winner {self.winner!r} and loser {self.loser!r} "
                f"must be the match's two individuals {m.left!r} and {m.right!r}")
        if not isinstance(self.clearly, (bool, np.bool_)):
            raise ValueError(f"result 'clearly' must be a bool, got {self.clearly!r}")


def _paired(pairs: list[tuple[Hashable, Hashable]], round_: int,
            rng: np.random.Generator) -> list[Match]:
    """Matches of one round; each pair's left/right order is swapped with probability 1/2."""
    swap = rng.random(len(pairs)) < 0.5
    return [Match(round_, k, b, a) if s else Match(round_, k, a, b)
            for k, ((a, b), s) in enumerate(zip(pairs, swap))]


def first_round(ids: Sequence[Hashable], rng: np.random.Generator) -> list[Match]:
    """Round-1 matches in bracket order: ids[0] vs ids[1], ids[2] vs ids[3], ...; the side of each
    individual is drawn from `rng` (position bias). `ids`: distinct, a power of two >= 2 of them."""
    ids = list(ids)
    n_rounds(len(ids))
    if len(set(ids)) != len(ids):
        raise ValueError(f"tournament ids must be distinct, got {ids!r}")
    return _paired([(ids[2 * k], ids[2 * k + 1]) for k in range(len(ids) // 2)], 1, rng)


def _complete_round(results: Iterable[Result]) -> list[Result]:
    """The results of one round sorted by match index; ValueError unless indices are 0..m-1."""
    results = sorted(results, key=lambda r: r.match.index)
    if not results:
        raise ValueError("no results given")
    rounds = {r.match.round for r in results}
    if len(rounds) != 1:
        raise ValueError(f"results mix rounds {sorted(rounds)}")
    indices = [r.match.index for r in results]
    if indices != list(range(len(results))):
        raise ValueError(
            f"round {results[0].match.round} is incomplete or has duplicates: "
            f"match indices {indices}, expected 0..{len(results) - 1}")
    return results


def next_round(results: Iterable[Result], rng: np.random.Generator) -> list[Match]:
    """Matches of the next round: the winner of match 2k meets the winner of match 2k+1 (sides drawn
    from `rng`). `results`: every result of the previous round (any order)."""
    prev = _complete_round(results)
    if len(prev) == 1:
        raise ValueError("the final has been played: there is no next round")
    if not _is_power_of_two(len(prev)):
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
    if not _is_power_of_two(n) or n_rounds(n) != len(rounds):
        raise ValueError(
            f"incomplete bracket: {n} individuals need {n_rounds(n) if _is_power_of_two(n) else '?'} "
            f"rounds, got {len(rounds)}")
    ids = [i for r in rounds[0] for i in (r.match.left, r.match.right)]
    if len(set(ids)) != n:
        raise ValueError(f"incomplete bracket: round 1 repeats an individual: {ids!r}")
    for k in range(1, len(rounds)):
        prev, cur = rounds[k - 1], rounds[k]
        if len(cur) * 2 != len(prev):
            raise ValueError(
                f"incomplete bracket: round {k + 1} has {len(cur)} matches, expected {len(prev) // 2}")
        for j, r in enumerate(cur):
            expected = {prev[2 * j].winner, prev[2 * j + 1].winner}
            if {r.match.left, r.match.right} != expected:
                raise ValueError(
                    f"bracket mismatch: match r{k + 1}m{j} is {r.match.left!r} vs {r.match.right!r}, "
                    f"expected the winners {sorted(map(repr, expected))} of r{k}m{2 * j}, r{k}m{2 * j + 1}")
    return rounds


def tournament_fitness(results: Iterable[Result], cfg: IGAConfig) -> dict[Hashable, int]:
    """Fitness of every individual of a complete bracket (paper eq. 2-3).

    The champion gets `e_champion`; every other individual k gets `e_victor - e_result`, where
    `e_victor` is the final fitness of the individual that beat it and `e_result` is `e_wide` for a
    clear win and `e_narrow` otherwise. Keys are in round-1 match order (left, right). ValueError if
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
            penalty = cfg.e_wide if r.clearly else cfg.e_narrow
            fitness[r.loser] = fitness[r.winner] - int(penalty)
    return {i: fitness[i] for r in rounds[0] for i in (r.match.left, r.match.right)}


def fitness_vector(fitness: Mapping[Hashable, float], ids: Sequence[Hashable]) -> np.ndarray:
    """`(n,) float` fitness in the order of `ids` (the population rows); KeyError names a missing id."""
    return np.array([fitness[i] for i in ids], dtype=float)


# --------------------------------------------------------------------------------------------------
# Selection


def _fitness_array(fitness: np.ndarray) -> np.ndarray:
    f = np.asarray(fitness, dtype=float)
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)):
        raise ValueError(f"fitness must be a non-empty finite (n,) array, got shape {f.shape}")
    return f


def rank_probabilities(fitness: np.ndarray, pressure: float = SELECTION_PRESSURE) -> np.ndarray:
    """Linear-ranking selection probabilities `(n,)` for `fitness (n,)`.

    With ranks r = 0 (worst) .. n-1 (best), `p = (2 - s + 2 (s - 1) r / (n - 1)) / n`; tied
    individuals share the average of their ranks, so equal fitness means equal probability.
    """
    f = _fitness_array(fitness)
    if not 1.0 <= pressure <= 2.0:
        raise ValueError(f"selection pressure must be in [1, 2], got {pressure!r}")
    n = f.size
    if n == 1:
        return np.ones(1)
    ranks = np.empty(n)
    ranks[np.argsort(f, kind="stable")] = np.arange(n)
    _, inverse = np.unique(f, return_inverse=True)
    ranks = (np.bincount(inverse, weights=ranks) / np.bincount(inverse))[inverse]
    return (2.0 - pressure + 2.0 * (pressure - 1.0) * ranks / (n - 1)) / n


def select_parents(fitness: np.ndarray, k: int, rng: np.random.Generator,
                   pressure: float = SELECTION_PRESSURE) -> np.ndarray:
    """`(k,) int` row indices drawn with replacement by linear ranking selection."""
    p = rank_probabilities(fitness, pressure)
    return rng.choice(p.size, size=int(k), p=p)


def select_triplets(fitness: np.ndarray, k: int, rng: np.random.Generator,
                    pressure: float = SELECTION_PRESSURE) -> np.ndarray:
    """`(k, 3) int` parents (p1, p2, p3) per child by linear ranking; the three are distinct rows
    whenever enough individuals have non-zero probability (sequential draw without replacement)."""
    p = rank_probabilities(fitness, pressure)
    out = np.empty((int(k), 3), dtype=np.int64)
    for c in range(int(k)):
        q = p.copy()
        for j in range(3):
            if q.sum() <= 0.0:  # fewer than three selectable rows: allow a repeat
                q = p.copy()
            out[c, j] = rng.choice(p.size, p=q / q.sum())
            q[out[c, j]] = 0.0
    return out


def elite_indices(fitness: np.ndarray, k: int) -> np.ndarray:
    """`(k,) int` rows of the k highest fitnesses, best first; ties go to the lower row index."""
    f = _fitness_array(fitness)
    if not 0 <= k <= f.size:
        raise ValueError(f"cannot keep {k} elites of {f.size} individuals")
    return np.argsort(-f, kind="stable")[: int(k)].astype(np.int64)


# --------------------------------------------------------------------------------------------------
# Crossover: UNDX (Ono & Kobayashi 1997)


def undx(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, rng: np.random.Generator,
         alpha: float = 0.5, beta: float = 0.35, size: int | None = None) -> np.ndarray:
    """Unimodal normal distribution crossover.

    `child = m + xi d + D sum_i eta_i e_i`, with `m = (p1 + p2) / 2`, `d = p2 - p1`, D the distance of
    p3 from the line through p1 and p2, `e_i` an orthonormal basis of the (n-1)-dimensional
    complement of d, `xi ~ N(0, alpha^2)` and `eta_i ~ N(0, (beta / sqrt(n))^2)`: alpha and beta are
    standard deviations. The sum over a basis is drawn as an isotropic n-dimensional normal projected
    onto the complement of d, which has the same distribution for every choice of basis.

    Shapes: parents `(n,)` or batches `(m, n)` (broadcast) -> children of the broadcast shape; with
    `size`, parents must be `(n,)` and `size` children `(size, n)` are drawn. Edge cases: n = 1 has no
    complement (`child = m + xi d`); p1 == p2 (`|d| < 1e-12`) has no direction, so the complement is
    the whole space and D is the distance of p3 from p1.
    """
    a, b, c = (np.asarray(p, dtype=float) for p in (p1, p2, p3))
    a, b, c = np.broadcast_arrays(a, b, c)
    if a.ndim == 0 or a.shape[-1] == 0:
        raise ValueError(f"UNDX parents must be (n,) or (m, n) with n >= 1, got shape {a.shape}")
    if size is not None:
        if a.ndim != 1:
            raise ValueError("undx(size=...) needs (n,) parents")
        a, b, c = (np.broadcast_to(x, (int(size), a.size)) for x in (a, b, c))
    shape, n = a.shape, a.shape[-1]
    a, b, c = (x.reshape(-1, n) for x in (a, b, c))
    xi = rng.normal(0.0, alpha, size=(a.shape[0], 1))
    z = rng.normal(0.0, beta / np.sqrt(n), size=a.shape)
    d = b - a
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    has_dir = norm >= _DIRECTION_EPS
    e0 = np.where(has_dir, d / np.where(has_dir, norm, 1.0), 0.0)  # 0 row: no direction
    r = c - a
    D = np.linalg.norm(r - np.sum(r * e0, axis=1, keepdims=True) * e0, axis=1, keepdims=True)
    z_perp = z - np.sum(z * e0, axis=1, keepdims=True) * e0
    child = (a + b) / 2.0 + xi * d + D * z_perp
    return child.reshape(shape)


# --------------------------------------------------------------------------------------------------
# Target gene


def target_probabilities(targets: np.ndarray, fitness: np.ndarray, n_targets: int) -> np.ndarray:
    """`(n_targets,)` probabilities `Pr^j = g_j / sum g` of drawing target j for a child (paper
    eq. 2-3), with `g_j` the mean fitness of the individuals whose target is j.

    A target no individual has has `g_j = 0` and probability 0: it is extinct for the draw. It can
    still come back through mutation, which redraws a child's target uniformly among all
    `n_targets` with the mutation rate (`mutate_targets`, applied in `breed`).
    `targets (n,) int in [0, n_targets)`, `fitness (n,) >= 0` with a positive sum.
    """
    t = np.asarray(targets)
    f = _fitness_array(fitness)
    if not _is_int(n_targets) or n_targets < 1:
        raise ValueError(f"n_targets must be an integer >= 1, got {n_targets!r}")
    if t.shape != f.shape or (t.size and (t.min() < 0 or t.max() >= n_targets)):
        raise ValueError(f"targets must be (n,) ints in [0, {n_targets}) matching fitness {f.shape}")
    if np.any(f < 0) or f.sum() <= 0:
        raise ValueError("fitness must be non-negative with a positive sum to draw targets")
    t = t.astype(np.int64)
    counts = np.bincount(t, minlength=n_targets)
    sums = np.bincount(t, weights=f, minlength=n_targets)
    g = np.divide(sums, counts, out=np.zeros(n_targets), where=counts > 0)
    return g / g.sum()


def draw_targets(probs: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """`(k,) int` targets drawn independently with probabilities `probs (n_targets,)`."""
    p = np.asarray(probs, dtype=float)
    return rng.choice(p.size, size=int(k), p=p).astype(np.int64)


# --------------------------------------------------------------------------------------------------
# Mutation


def mutation_mask(shape: tuple[int, ...], rate: float, rng: np.random.Generator) -> np.ndarray:
    """Boolean array of `shape`: each entry independently True with probability `rate`."""
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"mutation rate must be in [0, 1], got {rate!r}")
    return rng.random(shape) < rate


def _mutated(u: np.ndarray, rate: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(mutated copy of u, mask of redrawn genes); the mask is drawn before the new values."""
    u = np.asarray(u, dtype=float)
    mask = mutation_mask(u.shape, rate, rng)
    return np.where(mask, rng.random(u.shape), u), mask


def _mutated_targets(targets: np.ndarray, n_targets: int, rate: float,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(targets, dtype=np.int64)
    mask = mutation_mask(t.shape, rate, rng)
    return np.where(mask, rng.integers(0, n_targets, size=t.shape), t), mask


def mutate(u: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Copy of `u (..., n) in [0, 1]` in which each gene, independently with probability `rate`, is
    redrawn uniformly in [0, 1] (its whole valid normalised range)."""
    return _mutated(u, rate, rng)[0]


def mutate_targets(targets: np.ndarray, n_targets: int, rate: float,
                   rng: np.random.Generator) -> np.ndarray:
    """Copy of `targets (k,) int` in which each entry, with probability `rate`, is redrawn uniformly
    among all `n_targets` (so an extinct target can come back)."""
    return _mutated_targets(targets, n_targets, rate, rng)[0]


# --------------------------------------------------------------------------------------------------
# Next generation


@dataclass(frozen=True, eq=False)
class Offspring:
    """The next generation, elites first (best first), then bred children; P = cfg.population rows.

    - `targets (P,) int`, `U (P, n) float in [0, 1]`: the individuals.
    - `source (P,) int`: for an elite, its row in the parent population (keep its id and clip);
      -1 for a bred child.
    - `parents (P, 3) int`: UNDX parents (p1, p2, p3) of a child as parent-population rows; -1 for elites.
    - `target_mutated (P,) bool`, `gene_mutated (P, n) bool`: which genes mutation redrew
      (before repair); all False for elites.
    """

    targets: np.ndarray
    U: np.ndarray
    source: np.ndarray
    parents: np.ndarray
    target_mutated: np.ndarray
    gene_mutated: np.ndarray

    @property
    def n_elites(self) -> int:
        return int(np.count_nonzero(self.source >= 0))


def breed(targets: np.ndarray, U: np.ndarray, fitness: np.ndarray, cfg: IGAConfig,
          rng: np.random.Generator, repair: Repair, *, n_targets: int) -> Offspring:
    """The next generation of `cfg.population` individuals from the rated one.

    `targets (n,) int`, `U (n, g) float`, `fitness (n,)` (rows aligned); `repair (k, g) -> (k, g)`
    makes a bred child valid. Elites (`elite_indices`) are copied unchanged; each child gets parents
    by ranking selection (`select_triplets`), real genes by `undx`, a target from
    `target_probabilities`, then `mutate` / `mutate_targets` at `cfg.mutation_rate`, then `repair`.
    Same inputs and the same rng state give bitwise identical output.
    """
    cfg.validate()
    t = np.asarray(targets, dtype=np.int64)
    U = np.asarray(U, dtype=float)
    f = _fitness_array(fitness)
    if U.ndim != 2 or U.shape[0] != f.size or t.shape != f.shape or U.shape[1] < 1:
        raise ValueError(
            f"breed needs targets (n,), U (n, g), fitness (n,); got {t.shape}, {U.shape}, {f.shape}")
    if cfg.elites > f.size:
        raise ValueError(f"cannot keep {cfg.elites} elites of {f.size} individuals")
    g, k = U.shape[1], cfg.population - cfg.elites

    elites = elite_indices(f, cfg.elites)
    parents = select_triplets(f, k, rng, cfg.selection_pressure)
    children = undx(U[parents[:, 0]], U[parents[:, 1]], U[parents[:, 2]], rng,
                    cfg.undx_alpha, cfg.undx_beta)
    child_targets = draw_targets(target_probabilities(t, f, n_targets), k, rng)
    children, gene_mut = _mutated(children, cfg.mutation_rate, rng)
    child_targets, target_mut = _mutated_targets(child_targets, n_targets, cfg.mutation_rate, rng)

    repaired = np.asarray(repair(children.copy()), dtype=float)
    if repaired.shape != children.shape:
        raise ValueError(f"repair returned shape {repaired.shape}, expected {children.shape}")
    if not np.all(np.isfinite(repaired)) or repaired.min(initial=0.0) < 0 or repaired.max(initial=0.0) > 1:
        raise ValueError("repair returned genes outside [0, 1] or not finite")

    e = elites.size
    return Offspring(
        targets=np.concatenate([t[elites], child_targets]).astype(np.int64),
        U=np.concatenate([U[elites], repaired]),
        source=np.concatenate([elites, np.full(k, -1, dtype=np.int64)]),
        parents=np.concatenate([np.full((e, 3), -1, dtype=np.int64), parents]),
        target_mutated=np.concatenate([np.zeros(e, dtype=bool), target_mut]),
        gene_mutated=np.concatenate([np.zeros((e, g), dtype=bool), gene_mut]),
    )


# --------------------------------------------------------------------------------------------------
# Generation 0


def initial_targets(n_targets: int, population: int, rng: np.random.Generator,
                    shuffle: bool = True) -> np.ndarray:
    """`(population,) int` targets with an equal share of each target (paper: "set equally").

    `population // n_targets` of every target; the `population % n_targets` remaining places go to
    distinct targets drawn without replacement. With `shuffle` (default) the order is permuted, so
    that first-round matches (rows 0 vs 1, 2 vs 3, ...) are not all between equal targets.
    """
    if not _is_int(n_targets) or n_targets < 1:
        raise ValueError(f"n_targets must be an integer >= 1, got {n_targets!r}")
    if not _is_int(population) or population < 1:
        raise ValueError(f"population must be an integer >= 1, got {population!r}")
    base, extra = divmod(int(population), int(n_targets))
    counts = np.full(n_targets, base, dtype=np.int64)
    counts[rng.choice(n_targets, size=extra, replace=False)] += 1
    out = np.repeat(np.arange(n_targets, dtype=np.int64), counts)
    return rng.permutation(out) if shuffle else out


def random_unit(k: int, rng: np.random.Generator, n_genes: int = N_REAL) -> np.ndarray:
    """`(k, n_genes) float` uniform in [0, 1) (generation 0 genes; the caller repairs them)."""
    return rng.random((int(k), int(n_genes)))
