"""Whole IGA runs played by a simulated rater, in memory: no files, no renders.

`simulate` drives `gazeiga.iga` the way the run pipeline does, with the same derived streams:

- generation 0: `rng = rng_for(seed, 0, "init")`, then `initial_targets(n_targets, P, rng)` and
  `GenomeSpace.random_unit(P, rng)` from that one stream, in that order;
- individual ids are the population rows 0..P-1 of their generation; the bracket is
  `first_round(range(P), placement)` then `next_round(...)` until the final, all with one stream
  `placement = rng_for(seed, g, "placement")`;
- every vote of generation g comes from one stream `rng_for(seed, g, "rater")`, consumed in match order
  (round 1 match 0, 1, ..., round 2, ..., final); a single rater's vote becomes a `Result` exactly as
  `ballot.aggregate` would turn it (score > 0: A wins; |score| >= CLEARLY_MEAN: clearly);
- fitness by `tournament_fitness`; generation g+1 by `breed(..., rng_for(seed, g, "breed"),
  space.repair_unit, n_targets=...)` (its rows: elites first, then children).

`generations` tournaments of P - 1 comparisons each are played (10 x 7 = 70 with the defaults); the
last generation is rated but not bred from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from gazeiga import iga
from gazeiga.ballot import CLEARLY_MEAN, VOTE_SCORE
from gazeiga.genome import Genome, GenomeSpace
from gazeiga.iga import IGAConfig, Match, Result
from gazeiga.scene import Scene
from gazeiga.seeding import rng_for


@dataclass(frozen=True, eq=False)
class GenerationRecord:
    """One rated generation of P individuals (rows = ids).

    `targets (P,) int`, `U (P, 16)`, `genomes` (decoded), `source (P,) int` (parent row of an elite, -1
    for a bred child or generation 0), `results` (the 7 match results in play order), `votes` (the raw
    answers, same order), `fitness (P,)` from the tournament, `loss_deg (P,)` the rater's TRUE loss (a
    person would not know it), `champion` the row that won the final.
    """

    generation: int
    targets: np.ndarray
    U: np.ndarray
    genomes: tuple
    source: np.ndarray
    results: tuple
    votes: tuple
    fitness: np.ndarray
    loss_deg: np.ndarray
    champion: int

    @property
    def best_true(self) -> int:
        """Row with the lowest true loss (first on ties)."""
        return int(np.argmin(self.loss_deg))


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Every generation of one simulated run, plus what "best so far" means two ways.

    - by tournament: the champion of the latest generation. The previous champion has the top fitness
      and is kept as an elite, so the latest champion beat it or beat whoever beat it: this is the
      individual a person would export.
    - by TRUE utility: the lowest-loss individual seen so far in any generation (an oracle).
    """

    seed: int
    records: tuple

    @property
    def comparisons(self) -> int:
        return sum(len(r.results) for r in self.records)

    @property
    def champion_loss_deg(self) -> np.ndarray:
        """(G,) true loss of each generation's champion (the best so far by tournament)."""
        return np.array([r.loss_deg[r.champion] for r in self.records])

    @property
    def best_true_loss_deg(self) -> np.ndarray:
        """(G,) running minimum of the true loss over all individuals rated so far."""
        return np.minimum.accumulate([r.loss_deg.min() for r in self.records])

    @property
    def champion(self) -> Genome:
        """The final champion (the run's result as a person would take it)."""
        last = self.records[-1]
        return last.genomes[last.champion]

    @property
    def best_true(self) -> tuple:
        """(generation, row, genome) of the lowest true loss seen in the run (earliest on ties)."""
        g = int(np.argmin([r.loss_deg.min() for r in self.records]))
        row = self.records[g].best_true
        return g, row, self.records[g].genomes[row]


def vote_result(match: Match, vote: str) -> Result:
    """The `Result` of one match from one rater's vote (as `ballot.aggregate` decides it)."""
    score = VOTE_SCORE[vote]
    winner, loser = (match.left, match.right) if score > 0 else (match.right, match.left)
    return Result(match, winner, loser, clearly=abs(score) >= CLEARLY_MEAN)


def play_tournament(genomes, rater, placement: np.random.Generator,
                    votes_rng: np.random.Generator) -> tuple:
    """(results, votes) of a full knockout over `genomes` (ids = indices) voted on by `rater`."""
    results, votes = [], []
    matches = iga.first_round(range(len(genomes)), placement)
    while True:
        round_results = []
        for m in matches:
            vote = rater.compare(genomes[m.left], genomes[m.right], votes_rng)
            votes.append(vote)
            round_results.append(vote_result(m, vote))
        results.extend(round_results)
        if len(round_results) == 1:
            return tuple(results), tuple(votes)
        matches = iga.next_round(round_results, placement)


def simulate(scene: Scene, rater, cfg: IGAConfig, seed: int, *, generations: int | None = None,
             breed: Callable[..., iga.Offspring] = iga.breed) -> SimulationResult:
    """Play `generations` (default `cfg.generations`) rated generations of an IGA run with `rater`
    (anything with `compare(genome_a, genome_b, rng) -> vote` and `loss(genome) -> float`).
    `breed` (same signature as `iga.breed`) lets a benchmark try an engine variant without editing
    the engine. Same arguments -> identical result."""
    cfg = cfg.validate()
    n_gen = cfg.generations if generations is None else int(generations)
    if n_gen < 1:
        raise ValueError(f"generations must be >= 1, got {generations!r}")
    space = GenomeSpace.from_scene(scene)
    init = rng_for(seed, 0, "init")
    targets = iga.initial_targets(space.n_targets, cfg.population, init)
    U = space.random_unit(cfg.population, init)
    source = np.full(cfg.population, -1, dtype=np.int64)
    records = []
    for g in range(n_gen):
        genomes = tuple(space.decode(int(t), u) for t, u in zip(targets, U))
        results, votes = play_tournament(genomes, rater, rng_for(seed, g, "placement"), rng_for(seed, g, "rater"))
        fitness = iga.fitness_vector(iga.tournament_fitness(results, cfg), range(cfg.population))
        records.append(GenerationRecord(
            generation=g, targets=targets, U=U, genomes=genomes, source=source, results=results,
            votes=votes, fitness=fitness, loss_deg=np.array([rater.loss(x) for x in genomes]),
            champion=int(results[-1].winner)))
        if g + 1 < n_gen:
            off = breed(targets, U, fitness, cfg, rng_for(seed, g, "breed"), space.repair_unit,
                            n_targets=space.n_targets)
            targets, U, source = off.targets, off.U, off.source
    return SimulationResult(int(seed), tuple(records))
