"""Whole IGA runs played by a simulated rater, in memory: no files, no renders.

`simulate` makes every decision through `gazeiga.evolution`, exactly as the run pipeline does (the
same derived random streams, ids and bracket order), so a simulated run and a real run fed the same
votes breed the same generations (tested). The rater's votes of generation g come from one stream
`rng_for(seed, g, "rater")`, in match order; a single rater's vote becomes a `Result` exactly as
`gazeiga.ga.votes.aggregate` decides it (score > 0: A wins; |score| >= CLEARLY_MEAN: clearly). With
`raters` > 1 each match gets that many answers (a panel of raters of one taste, each with noise of its
own), merged as a run merges its raters' votes.

`generations` tournaments of P - 1 comparisons each are played (10 x 7 = 70 with the defaults); the
last generation is rated but not bred from. The engine (`gazeiga.ga.evolution.PaperEngine` by default,
or `AssistedEngine`) breeds, and gives its answer after every generation (`SimulationResult.answers`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gazeiga.anim.genome import Genome
from gazeiga.anim.scene import Scene
from gazeiga.ga import evolution
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.quorum import Quorum
from gazeiga.ga.space import GenomeSpace
from gazeiga.ga.tournament import fitness_vector, tournament_fitness
from gazeiga.ga.votes import VOTE_SCORE, Vote, aggregate, vote_result
from gazeiga.seeding import rng_for
from gazeiga.values import is_whole


@dataclass(frozen=True, eq=False)
class GenerationRecord:
    """One rated generation of P individuals, rows in bracket order.

    `ids (P,) int`, `targets (P, K) int`, `U (P, 16)`, `genomes` (decoded), `source (P,) int` (for an
    elite the id it copies, else -1), `results` (the P - 1 match results in play order, by id),
    `votes` (the raw answers, same order), `fitness (P,)` from the tournament, `loss_deg (P,)` the
    rater's TRUE loss (a person would not know it), `champion` the ROW that won the final, `answer`
    the engine's answer after this generation (any individual shown so far) and its true loss.
    """

    generation: int
    ids: np.ndarray
    targets: np.ndarray
    U: np.ndarray
    genomes: tuple
    source: np.ndarray
    results: tuple
    votes: tuple
    fitness: np.ndarray
    loss_deg: np.ndarray
    champion: int
    answer: evolution.Answer
    answer_loss_deg: float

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
        """Matches played (each took one vote or more: `votes`)."""
        return sum(len(r.results) for r in self.records)

    @property
    def votes(self) -> int:
        """Votes the run used (every rater's answer of every match)."""
        return sum(len(r.votes) for r in self.records)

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
        """The final champion (the paper engine's answer)."""
        last = self.records[-1]
        return last.genomes[last.champion]

    @property
    def answer_loss_deg(self) -> np.ndarray:
        """(G,) true loss of the engine's answer after each generation."""
        return np.array([r.answer_loss_deg for r in self.records])

    def genome(self, ident: int) -> Genome:
        """The genome of individual `ident` (any generation)."""
        for r in self.records:
            if ident in r.ids:
                return r.genomes[int(np.flatnonzero(r.ids == ident)[0])]
        raise KeyError(ident)

    @property
    def best_true(self) -> tuple:
        """(generation, row, genome) of the lowest true loss seen in the run (earliest on ties)."""
        g = int(np.argmin([r.loss_deg.min() for r in self.records]))
        row = self.records[g].best_true
        return g, row, self.records[g].genomes[row]


def play_tournament(seed: int, generation: int, members, genomes: dict, rater, raters=1, priors=None) -> tuple:
    """(results, votes, vote results) of a full knockout over `members` (genomes by id): each match gets
    answers of `rater` (independent noise) until `raters` (a number of votes, or a `quorum.Quorum`) calls
    it decided, merged as a run merges several raters' votes (`votes.aggregate`, a tie broken by the
    run's own tiebreak stream). `priors(a, b)`: an engine's belief about a match for a quorum that uses
    one (`Quorum.model_weight`: its predicted log-odds; `Quorum.doubt`: a `quorum.Belief`). With an auto
    quorum a panel split evenly is a draw (`Result.draw`); a fixed quorum keeps the paper's reading (the
    seeded draw's winner won, narrowly), so its runs replay as they always have."""
    quorum = as_quorum(raters)
    votes_rng = rng_for(seed, generation, "rater")
    results, codes, singles = [], [], []
    matches = evolution.first_matches(seed, generation, members)
    while True:
        round_results = []
        for m in matches:
            prior = priors(m.a, m.b) if priors is not None and quorum.uses_belief else 0.0
            answers = []
            while not quorum.decided([VOTE_SCORE[c] for c in answers], prior):
                answers.append(rater.compare(genomes[m.a], genomes[m.b], votes_rng))
            codes.extend(answers)
            singles.extend(vote_result(m, code) for code in answers)
            ballot = [Vote("simulated", generation, m.round, m.number, m.a, m.b, f"rater-{k + 1}", code)
                      for k, code in enumerate(answers)]
            o = aggregate(ballot, evolution.tiebreak_rng(seed, generation, m.round, m.number))  # one vote: no draw
            round_results.append(replace(o, draw=True) if quorum.auto and o.tie_broken else o)
        results.extend(round_results)
        if len(round_results) == 1:
            return tuple(results), tuple(codes), tuple(singles)
        matches = evolution.next_matches(seed, generation, round_results)


def as_quorum(raters) -> Quorum:
    """`raters` votes a match (a whole number >= 1) as a fixed `Quorum`; a `Quorum` as it is."""
    if isinstance(raters, Quorum):
        return raters
    if not is_whole(raters, minimum=1):
        raise ValueError(f"raters must be a whole number >= 1 or a Quorum, got {raters!r}")
    return Quorum(int(raters))


def simulate(scene: Scene, rater, cfg: IGAConfig, seed: int, *, generations: int | None = None,
             engine=None, raters: int = 1, shifts: int = 1) -> SimulationResult:
    """Play `generations` (default `cfg.generations`) rated generations of a run with `rater`
    (anything with `compare(genome_a, genome_b, rng) -> vote` and `loss(genome) -> float`) and
    `engine` (default: the paper's, `evolution.PaperEngine`, for genomes of `shifts` gaze shifts; an
    engine brings its own space), `raters` answers a match (a panel of raters of the same taste), or a
    `quorum.Quorum` (auto: votes until the match is decided; `SimulationResult.votes` counts them).
    Same arguments -> identical result."""
    cfg = cfg.validate()
    n_gen = cfg.generations if generations is None else int(generations)
    if n_gen < 1:
        raise ValueError(f"generations must be >= 1, got {generations!r}")
    raters = as_quorum(raters)
    space = engine.space if engine is not None else GenomeSpace.from_scene(scene, shifts=shifts)
    engine = engine or evolution.PaperEngine(space)
    members = evolution.generation_zero(space, cfg.population, seed)
    records, history, shown = [], [], {}
    for g in range(n_gen):
        genomes = {m.id: space.decode(m.targets, np.array(m.u)) for m in members}
        shown.update(genomes)
        if hasattr(rater, "losses"):
            rater.losses(list(genomes.values()))  # animate the generation's clips in one batch
        priors = (engine.match_belief(history, members, rng_for(seed, g, "stakes")) if raters.doubt and raters.auto
                  else engine.match_prior(history, members) if raters.uses_belief else None)
        results, votes, singles = play_tournament(seed, g, members, genomes, rater, raters, priors)
        history.append(evolution.Rated(tuple(members), results, singles))
        answer = engine.answer(cfg, history)
        fitness = tournament_fitness(results, cfg)
        ids = [m.id for m in members]
        records.append(GenerationRecord(
            generation=g, ids=np.array(ids), targets=np.array([m.targets for m in members]),
            U=np.array([m.u for m in members]), genomes=tuple(genomes[i] for i in ids),
            source=np.array([-1 if m.source is None else m.source for m in members]), results=results,
            votes=votes, fitness=fitness_vector(fitness, ids),
            loss_deg=np.array([rater.loss(genomes[i]) for i in ids]), champion=ids.index(results[-1].winner),
            answer=answer, answer_loss_deg=float(rater.loss(shown[answer.id]))))
        if g + 1 < n_gen:
            members = engine.next_generation(cfg, seed, g + 1, history)
    return SimulationResult(int(seed), tuple(records))
