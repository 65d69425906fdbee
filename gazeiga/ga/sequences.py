"""The target genes of a gaze sequence of K shifts (K = 1: the paper's one target): one discrete gene per shift.

Arrays: `targets (n, K) int in [0, n_targets)`, row i the targets of individual i's shifts in order;
`fitness (n,)`. One shift is `(n, 1)`: the operators draw the same for it as for the paper's `(n,)`.

- A child's targets: `operators.FitnessShare`, the paper's `Pr^j = g_j / sum g` per shift
  (`operators.shift_probabilities`, `operators.draw_sequences`): `g_j^k` the sum of the fitness of the
  individuals whose shift k looks at target j, drawn shift by shift. Unless the scene allows a shift to
  look at the same target as the one before (`repeat_targets`), shift k is drawn from `Pr^j_k` without
  the target just drawn for shift k - 1, renormalised (uniform among the others if that leaves nothing).
- Generation 0 (`initial_sequences`): the valid target combinations in equal shares, as the paper
  shares the targets: every combination `population // C` times and the rest on distinct ones.
- After mutation (`repair_repeats`): a mutated target that repeats its neighbour is drawn again
  uniformly among the targets its neighbours do not look at.
"""

from __future__ import annotations

import itertools

import numpy as np

from gazeiga.ga import operators


def combinations(n_targets: int, n_shifts: int, repeat: bool) -> np.ndarray:
    """`(C, K) int`: every target sequence of K shifts, in lexicographic order; without `repeat`, only
    those where no shift looks at the same target as the one before."""
    rows = [c for c in itertools.product(range(n_targets), repeat=n_shifts)
            if repeat or all(a != b for a, b in zip(c, c[1:]))]
    return np.array(rows, dtype=np.int64).reshape(len(rows), n_shifts)


def initial_sequences(n_targets: int, n_shifts: int, population: int, rng: np.random.Generator,
                      repeat: bool = False) -> np.ndarray:
    """Generation 0's targets `(population, K)`: each valid combination an equal share (`population // C`),
    the `population % C` remaining places on distinct combinations drawn without replacement, shuffled.
    One shift's combinations are the targets in order, so K = 1 draws the paper's
    `operators.initial_targets` exactly."""
    combos = combinations(n_targets, n_shifts, repeat)
    if len(combos) == 0:
        raise ValueError(f"no sequence of {n_shifts} shifts over {n_targets} target(s) without looking at one "
                         "target twice in a row")
    return combos[operators.initial_targets(len(combos), population, rng)]


def repair_repeats(targets: np.ndarray, mutated: np.ndarray, n_targets: int, rng: np.random.Generator) -> np.ndarray:
    """`(k, K)` targets in which no shift looks at the same target as the one before: left to right,
    where shift s repeats shift s - 1, the mutated one of the two (shift s if both or neither) is drawn
    again uniformly among the targets that neither of its neighbours looks at (or not its left one,
    with two targets). Rows without a repeat are returned unchanged and draw nothing."""
    t = np.array(targets, dtype=np.int64)
    mutated = np.asarray(mutated, bool)
    for row in range(t.shape[0]):
        for s in range(1, t.shape[1]):
            if t[row, s] != t[row, s - 1]:
                continue
            fix = s - 1 if mutated[row, s - 1] and not mutated[row, s] else s
            neighbours = [t[row, c] for c in (fix - 1, fix + 1) if 0 <= c < t.shape[1]]
            allowed = [j for j in range(n_targets) if j not in neighbours]
            if not allowed:  # two targets: one neighbour's is enough
                allowed = [j for j in range(n_targets) if j != t[row, fix - 1 if fix else fix + 1]]
            t[row, fix] = allowed[int(rng.integers(len(allowed)))]
    return t
