"""The GA operators of paper section 5 as pure numpy functions (ranking selection, elites, UNDX, the
target draw, uniform mutation), each kind also a named part with its parameters, like pymoo's
operators: a selection (`RankingSelection`), a crossover (`UNDX`), a mutation (`UniformMutation`) and
a child's target rule (`FitnessShare`, `FirstParentsTarget`). `Mating` holds one of each and `breed`
composes them into the next generation (the paper's: `Mating.paper`, `breed_by_fitness`; the assisted
engine's: `gazeiga.ga.assisted.breed`). A new operator is a class with the same call.

An individual, as the operators see it, is a target index `int in [0, n_targets)` and a vector
`u: (g,) float in [0, 1]` of normalised real genes. They never decode `u`: the caller passes a
`repair` callable that maps bred children `(k, g)` back into the valid set
(`gazeiga.ga.space.GenomeSpace.repair_unit`). Every random function takes a required
`rng: numpy.random.Generator` (the run derives it with `gazeiga.seeding.rng_for`).

Population arrays: `targets (n,) int` (one shift) or `(n, K) int` (a sequence: shift k's target in
column k), `U (n, g) float`, `fitness (n,)`, rows in the same order (a `Pool`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable

import numpy as np

from gazeiga.ga.config import SELECTION_PRESSURE, IGAConfig
from gazeiga.values import is_whole

_DIRECTION_EPS = 1e-12  # |p2 - p1| below this (normalised units) counts as p1 == p2 in UNDX

Repair = Callable[[np.ndarray], np.ndarray]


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
    eq. 2-3), with `g_j` the SUM of the fitness of the individuals whose target is j (the paper's
    words; eq. 3's `/ n` divides by the population size n, the same for every target, so it cancels).
    A target twice as common with the same fitness is drawn twice as often: the draw follows both
    how many individuals look at a target and how the viewer rated them. (The mean per target would
    make Pr^j nearly uniform, as the fitness of rated individuals is 1..10.)

    A target no individual has has `g_j = 0` and probability 0: it is extinct for the draw. It can
    still come back through mutation, which redraws a child's target uniformly among all
    `n_targets` with the mutation rate (`mutate_targets`, applied in `breed`).
    `targets (n,) int in [0, n_targets)`, `fitness (n,) >= 0` with a positive sum.
    """
    t = np.asarray(targets)
    f = _fitness_array(fitness)
    if not is_whole(n_targets) or n_targets < 1:
        raise ValueError(f"n_targets must be an integer >= 1, got {n_targets!r}")
    if t.shape != f.shape or (t.size and (t.min() < 0 or t.max() >= n_targets)):
        raise ValueError(f"targets must be (n,) ints in [0, {n_targets}) matching fitness {f.shape}")
    if np.any(f < 0) or f.sum() <= 0:
        raise ValueError("fitness must be non-negative with a positive sum to draw targets")
    g = np.bincount(t.astype(np.int64), weights=f, minlength=n_targets)
    return g / g.sum()


def draw_targets(probs: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """`(k,) int` targets drawn independently with probabilities `probs (n_targets,)`."""
    p = np.asarray(probs, dtype=float)
    return rng.choice(p.size, size=int(k), p=p).astype(np.int64)


def shift_probabilities(targets: np.ndarray, fitness: np.ndarray, n_targets: int) -> np.ndarray:
    """`(K, n_targets)`: row k is `target_probabilities` of column k of `targets (n, K)`:
    `Pr^j_k = g_j^k / sum_j g_j^k`, `g_j^k` the sum of the fitness of the individuals whose shift k
    looks at target j."""
    t = np.asarray(targets, dtype=np.int64)
    return np.stack([target_probabilities(t[:, k], fitness, n_targets) for k in range(t.shape[1])])


def draw_sequences(probs: np.ndarray, k: int, rng: np.random.Generator, repeat: bool = False) -> np.ndarray:
    """`(k, K) int`: k children's targets, shift by shift from `probs (K, n_targets)`. Without
    `repeat`, shift s of a child is drawn from `probs[s]` with the target of its shift s - 1 left
    out and the rest renormalised (uniform over the other targets when they all had probability 0).
    The children of one previous target are drawn together, previous targets in ascending order.
    One shift (K = 1) is `draw_targets` exactly."""
    probs = np.asarray(probs, float)
    n_shifts, n_targets = probs.shape
    out = np.empty((int(k), n_shifts), dtype=np.int64)
    out[:, 0] = draw_targets(probs[0], k, rng)
    for s in range(1, n_shifts):
        if repeat:
            out[:, s] = draw_targets(probs[s], k, rng)
            continue
        for previous in np.unique(out[:, s - 1]):
            rows = np.flatnonzero(out[:, s - 1] == previous)
            out[rows, s] = draw_targets(without(probs[s], [previous]), rows.size, rng)
    return out


def without(probs: np.ndarray, excluded) -> np.ndarray:
    """`probs (n_targets,)` with the `excluded` targets at 0, renormalised; uniform over the others
    when nothing is left."""
    p = np.array(probs, float)
    p[list(excluded)] = 0.0
    if p.sum() <= 0.0:
        p = np.ones_like(p)
        p[list(excluded)] = 0.0
    return p / p.sum()


# --------------------------------------------------------------------------------------------------
# Mutation


def mutation_mask(shape: tuple[int, ...], rate: float, rng: np.random.Generator) -> np.ndarray:
    """Boolean array of `shape`: each entry independently True with probability `rate`."""
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"mutation rate must be in [0, 1], got {rate!r}")
    return rng.random(shape) < rate


def mutate(u: np.ndarray, rate: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(copy of `u (..., n) in [0, 1]` in which each gene, independently with probability `rate`, is
    redrawn uniformly in [0, 1] (its whole valid normalised range), mask of the redrawn genes); the
    mask is drawn before the new values."""
    u = np.asarray(u, dtype=float)
    mask = mutation_mask(u.shape, rate, rng)
    return np.where(mask, rng.random(u.shape), u), mask


def mutate_targets(targets: np.ndarray, n_targets: int, rate: float,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(copy of `targets (k,) int` in which each entry, with probability `rate`, is redrawn uniformly
    among all `n_targets` (so an extinct target can come back), mask of the redrawn entries)."""
    t = np.asarray(targets, dtype=np.int64)
    mask = mutation_mask(t.shape, rate, rng)
    return np.where(mask, rng.integers(0, n_targets, size=t.shape), t), mask


# --------------------------------------------------------------------------------------------------
# Next generation


@dataclass(frozen=True, eq=False)
class Offspring:
    """The next generation, elites first (best first), then bred children.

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

    def keep_children(self, rows) -> "Offspring":
        """The elites and only the children at `rows` (indices among the children, in that order)."""
        keep = np.concatenate([np.arange(self.n_elites), self.n_elites + np.asarray(rows, dtype=np.int64)])
        return Offspring(*(getattr(self, f.name)[keep] for f in fields(self)))


@dataclass(frozen=True, eq=False)
class Pool:
    """What the parts breed from: the rated individuals' `targets (n,)` or `(n, K)` int, `U (n, g)`,
    `n_targets` of the scene, and `fitness (n,)` (None when a model ranks them instead)."""

    targets: np.ndarray
    U: np.ndarray
    n_targets: int
    fitness: np.ndarray | None = None


@dataclass(frozen=True)
class RankingSelection:
    """The paper's parent selection: (p1, p2, p3) triplets by linear ranking of the pool's fitness."""

    pressure: float = SELECTION_PRESSURE

    def __call__(self, pool: Pool, k: int, rng: np.random.Generator) -> np.ndarray:
        """`(k, 3) int` parent rows of k children (`select_triplets`)."""
        return select_triplets(pool.fitness, k, rng, self.pressure)


@dataclass(frozen=True)
class UNDX:
    """Unimodal normal distribution crossover (`undx`) with its two standard deviations."""

    alpha: float
    beta: float

    def __call__(self, p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """`(k, g)` children of the parents' rows `(k, g)` each."""
        return undx(p1, p2, p3, rng, self.alpha, self.beta)


@dataclass(frozen=True)
class UniformMutation:
    """Each gene, and each shift's target, redrawn uniformly with probability `rate`."""

    rate: float

    def genes(self, U: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        return mutate(U, self.rate, rng)

    def targets(self, targets: np.ndarray, n_targets: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        return mutate_targets(targets, n_targets, self.rate, rng)


@dataclass(frozen=True)
class FitnessShare:
    """The paper's target rule: each child's target drawn with `Pr^j = g_j / sum g` (`target_probabilities`),
    shift by shift for a sequence (`shift_probabilities`, `draw_sequences`; unless `repeat`, a shift does
    not look at the target of the one before). The children's targets do not depend on their parents."""

    repeat: bool = False

    def __call__(self, pool: Pool, parents: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        t = np.asarray(pool.targets, dtype=np.int64)
        probs = shift_probabilities(t.reshape(len(t), -1), pool.fitness, pool.n_targets)
        drawn = draw_sequences(probs, len(parents), rng, self.repeat)
        return drawn.reshape(len(parents)) if t.ndim == 1 else drawn


@dataclass(frozen=True)
class FirstParentsTarget:
    """A child looks at its first parent's target (the offset genes live in that target's frame)."""

    def __call__(self, pool: Pool, parents: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.asarray(pool.targets, dtype=np.int64)[np.asarray(parents)[:, 0]]


@dataclass(frozen=True)
class Mating:
    """The parts `breed` composes, one of each kind: `selection(pool, k, rng) -> (k, 3)` parent rows,
    `crossover(p1, p2, p3, rng) -> (k, g)`, `mutation.genes(U, rng)` / `mutation.targets(t, n_targets, rng)`
    -> (mutated, mask), `target_rule(pool, parents, rng) -> (k,)` or `(k, K)` targets before mutation."""

    selection: object
    crossover: object
    mutation: object
    target_rule: object

    @classmethod
    def paper(cls, cfg: IGAConfig, target_rule=None) -> "Mating":
        """The paper's: linear ranking, UNDX and uniform mutation at `cfg`'s settings, the fitness-share
        target rule (or `target_rule`)."""
        return cls(RankingSelection(cfg.selection_pressure), UNDX(cfg.undx_alpha, cfg.undx_beta),
                   UniformMutation(cfg.mutation_rate), target_rule or FitnessShare())


def breed(pool: Pool, elites: np.ndarray, mating: Mating, cfg: IGAConfig, rng: np.random.Generator,
          repair: Repair, *, children: int | None = None) -> Offspring:
    """The next generation from the rated `pool`: the rows `elites` copied unchanged, then `children`
    (default `cfg.population - len(elites)`) bred ones.

    Each child gets parents from `mating.selection`, real genes from `mating.crossover`, a target from
    `mating.target_rule`, then `mating.mutation` of its genes and targets, then `repair (k, g) -> (k, g)`,
    which must give genes in [0, 1] (checked); the draws in that order. Same inputs and the same rng state
    give bitwise identical output.
    """
    cfg.validate()
    t = np.asarray(pool.targets, dtype=np.int64)
    U = np.asarray(pool.U, dtype=float)
    elites = np.asarray(elites, dtype=np.int64)
    if U.ndim != 2 or U.shape[0] != t.shape[0] or U.shape[1] < 1:
        raise ValueError(f"breed needs targets (n,) and U (n, g); got {t.shape}, {U.shape}")
    if elites.ndim != 1 or (elites.size and (elites.min() < 0 or elites.max() >= t.shape[0])):
        raise ValueError(f"elites must be rows of the {t.shape[0]} individuals, got {elites.tolist()}")
    g = U.shape[1]
    k = cfg.population - elites.size if children is None else int(children)

    parents = np.asarray(mating.selection(pool, k, rng), dtype=np.int64)
    kids = mating.crossover(U[parents[:, 0]], U[parents[:, 1]], U[parents[:, 2]], rng)
    kid_targets = np.asarray(mating.target_rule(pool, parents, rng), dtype=np.int64)
    kids, gene_mut = mating.mutation.genes(kids, rng)
    kid_targets, target_mut = mating.mutation.targets(kid_targets, pool.n_targets, rng)
    repaired = _repaired(repair, kids)

    e = elites.size
    return Offspring(
        targets=np.concatenate([t[elites], kid_targets]).astype(np.int64),
        U=np.concatenate([U[elites], repaired]),
        source=np.concatenate([elites, np.full(k, -1, dtype=np.int64)]),
        parents=np.concatenate([np.full((e, 3), -1, dtype=np.int64), parents]),
        target_mutated=np.concatenate([np.zeros((e, *target_mut.shape[1:]), dtype=bool), target_mut]),
        gene_mutated=np.concatenate([np.zeros((e, g), dtype=bool), gene_mut]),
    )


def _repaired(repair: Repair, children: np.ndarray) -> np.ndarray:
    """`repair(children)`, checked: same shape, finite, every gene in [0, 1]."""
    repaired = np.asarray(repair(children.copy()), dtype=float)
    if repaired.shape != children.shape:
        raise ValueError(f"repair returned shape {repaired.shape}, expected {children.shape}")
    if not np.all(np.isfinite(repaired)) or repaired.min(initial=0.0) < 0 or repaired.max(initial=0.0) > 1:
        raise ValueError("repair returned genes outside [0, 1] or not finite")
    return repaired


def breed_by_fitness(targets: np.ndarray, U: np.ndarray, fitness: np.ndarray, cfg: IGAConfig,
                     rng: np.random.Generator, repair: Repair, *, n_targets: int, target_rule=None) -> Offspring:
    """The paper's breeding (section 5) from tournament `fitness (n,)`: `cfg.elites` elites
    (`elite_indices`) and `Mating.paper(cfg, target_rule)` (default the paper's `FitnessShare()`)."""
    cfg.validate()
    f = _fitness_array(fitness)
    if np.shape(targets)[:1] != f.shape:
        raise ValueError(f"breed needs targets (n,) and fitness (n,); got {np.shape(targets)}, {f.shape}")
    if cfg.elites > f.size:
        raise ValueError(f"cannot keep {cfg.elites} elites of {f.size} individuals")
    return breed(Pool(targets, U, n_targets, f), elite_indices(f, cfg.elites), Mating.paper(cfg, target_rule), cfg,
                 rng, repair)


# --------------------------------------------------------------------------------------------------
# Generation 0


def initial_targets(n_targets: int, population: int, rng: np.random.Generator,
                    shuffle: bool = True) -> np.ndarray:
    """`(population,) int` targets with an equal share of each target (paper: "set equally").

    `population // n_targets` of every target; the `population % n_targets` remaining places go to
    distinct targets drawn without replacement. With `shuffle` (default) the order is permuted, so
    that first-round matches (rows 0 vs 1, 2 vs 3, ...) are not all between equal targets.
    """
    if not is_whole(n_targets) or n_targets < 1:
        raise ValueError(f"n_targets must be an integer >= 1, got {n_targets!r}")
    if not is_whole(population) or population < 1:
        raise ValueError(f"population must be an integer >= 1, got {population!r}")
    base, extra = divmod(int(population), int(n_targets))
    counts = np.full(n_targets, base, dtype=np.int64)
    counts[rng.choice(n_targets, size=extra, replace=False)] += 1
    out = np.repeat(np.arange(n_targets, dtype=np.int64), counts)
    return rng.permutation(out) if shuffle else out
