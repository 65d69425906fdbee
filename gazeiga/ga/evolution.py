"""How a run drives the engine: which derived random stream each decision uses, the bracket order,
how ids are given, and the two engines. One place, used by a run (`gazeiga.review.run`) and by the
in-memory simulation (`gazeiga.ga.simulate`), so a simulated run and a real one make the same decisions.

- generation 0: `rng_for(seed, 0, "init")` draws the targets (equal shares; of target sequences for
  several gaze shifts, `gazeiga.ga.sequences`), then the genes;
- round r of generation g: left/right placement from `rng_for(seed, g, "placement", r)`;
- generation g (g >= 1) is bred from the rated generations before it with `rng_for(seed, g, "breed")`;
  elites keep their id (and so their clip), children get new ids; the bracket order is then shuffled
  with `rng_for(seed, g, "placement", 0)` so the elites do not always meet each other in round 1;
  children's ids start one past every id shown (`next_id`); a sequence's target repeats made by
  mutation are drawn again with `rng_for(seed, g, "repeats")`;
- a tied vote of match m of round r is broken by `tiebreak_rng(seed, g, r, m)`.

Engines (`Engine`; `ENGINES` by name, `engine_for(name, ...)`; a run stores the name):
- `paper`: the paper's IGA (`operators.breed_by_fitness` on the last generation's tournament
  fitness); the answer is the champion of the last rated generation.
- `assisted`: `gazeiga.ga.assisted`: a preference model fit on every vote of the run ranks parents
  and elites (from every generation shown) and gives the answer with its estimate and uncertainty.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from gazeiga.anim.scene import Scene
from gazeiga.ga import assisted, operators, sequences, tournament
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.quorum import Belief
from gazeiga.ga.space import GenomeSpace
from gazeiga.seeding import rng_for

STAKES_DRAWS = 512   # joint posterior draws behind a `Belief`'s stakes (which individual is the best)


@dataclass(frozen=True)
class Individual:
    """One individual of a generation: its target gene and unit genes, and where it came from."""

    id: int
    targets: tuple               # K target indices, shift by shift (one for the paper's one-shift genome)
    u: tuple                     # floats in [0, 1] (gazeiga.anim.genome.Layout: 16 for one shift)
    source: int | None = None    # id of the individual an elite copies
    parents: tuple | None = None  # ids of a child's UNDX parents (p1, p2, p3)


def generation_zero(space: GenomeSpace, population: int, seed: int, seed_genomes=()) -> list:
    """Individuals 0..P-1: equal shares of each target (of each target sequence, for several gaze
    shifts), uniform genes; hand-made genomes first."""
    rng = rng_for(seed, 0, "init")
    targets = sequences.initial_sequences(space.n_targets, space.n_shifts, population, rng, space.repeat_targets)
    U = space.random_unit(population, rng)
    for k, genome in enumerate(seed_genomes):
        targets[k], U[k] = space.encode(genome)
    return [Individual(k, tuple(int(j) for j in t), tuple(float(x) for x in u), None, None)
            for k, (t, u) in enumerate(zip(targets, U))]


def first_matches(seed: int, generation: int, members) -> list:
    """Round 1 of `generation`, in bracket order."""
    return tournament.first_round([m.id for m in members], rng_for(seed, generation, "placement", 1))


def next_matches(seed: int, generation: int, results) -> list:
    """The next round after `results` (one complete round)."""
    return tournament.next_round(results, rng_for(seed, generation, "placement", results[0].match.round + 1))


@dataclass(frozen=True)
class Rated:
    """One rated generation: its `members` (Individuals, bracket order), every match `results`, and
    `votes`: each rater's vote read as a result of its own (`votes.vote_result`), when a match may have
    had several; empty means one vote a match, the results themselves."""

    members: tuple
    results: tuple
    votes: tuple = ()

    @property
    def comparisons(self) -> tuple:
        """What the votes say, one comparison a vote: `votes`, or `results` when there are none."""
        return self.votes or self.results


@dataclass(frozen=True)
class Answer:
    """What an engine returns as the run's result: an individual's `id`; for a model-based engine the
    model's `estimate` of its utility over the average individual of generation 0 and the `sd` of
    that estimate, in vote-noise units (+1: preferred in 73% of votes to that average)."""

    id: int
    estimate: float | None = None
    sd: float | None = None


def next_id(history) -> int:
    """The id of the first child bred after the rated generations `history`: one past every id shown
    (ids are never reused, so a clip, a vote and a journal line always name one individual)."""
    return 1 + max(m.id for rated in history for m in rated.members)


def tiebreak_rng(seed: int, generation: int, rnd: int, match: int) -> np.random.Generator:
    """The stream that breaks a tied vote of match `match` of round `rnd` (`votes.aggregate`)."""
    return rng_for(seed, generation, "tiebreak", rnd, match)


def _individuals(offspring: operators.Offspring, ids: list, first_id: int, seed: int, generation: int,
                 space: GenomeSpace) -> list:
    """Individuals of a bred generation: elites keep the id of the row they copy (`ids[source]`),
    children get ids from `first_id` on; then the bracket order is shuffled. A sequence whose target
    mutation made a shift look at the same target as the one before, where the scene does not allow
    it, is repaired first (`sequences.repair_repeats`, with its own stream `"repeats"`)."""
    targets = offspring.targets
    if not space.repeat_targets:  # one shift has no neighbour to repeat: nothing drawn
        targets = sequences.repair_repeats(targets, offspring.target_mutated, space.n_targets,
                                           rng_for(seed, generation, "repeats"))
    bred, new_id = [], first_id
    for k, target in enumerate(targets):
        u = tuple(float(x) for x in offspring.U[k])
        gene = tuple(int(j) for j in target)
        if offspring.source[k] >= 0:
            elite = ids[offspring.source[k]]
            bred.append(Individual(elite, gene, u, elite, None))
        else:
            bred.append(Individual(new_id, gene, u, None, tuple(ids[p] for p in offspring.parents[k])))
            new_id += 1
    order = rng_for(seed, generation, "placement", 0).permutation(len(bred))
    return [bred[k] for k in order]


class Engine(Protocol):
    """What a run asks of an engine; `ENGINES` lists them by the name a run stores.

    - `name`; `answer_is_champion`: the answer is always the last generation's champion (a finished
      run's journalled best is checked against it); `estimates`: its `Answer` carries an estimate
      and sd (plotted in fitness.png).
    - `for_scene(scene, space)`: the engine with its defaults for runs in `scene`.
    - `next_generation(cfg, seed, generation, history)`: the Individuals of `generation`, bred from the
      rated generations `history` (ids from `next_id(history)` on).
    - `match_prior(history, members)`: None, or `prior(a, b)`: the engine's belief that a vote prefers
      `a` to `b` (log-odds), which an auto quorum may count (`quorum.Quorum.model_weight`).
    - `match_belief(history, members, rng)`: None, or `belief(a, b)`: a `quorum.Belief` (mean and sd of
      the utility difference, the stakes of the pair), for the value-of-information rule
      (`quorum.Quorum.doubt`); `rng`: the generation's "stakes" stream.
    - `answer(cfg, history)`; `answer_text(generation)`, `final_text(generation)`: what the answer
      after `generation` is, and what a finished run's is, in words for people.
    """

    name: ClassVar[str]
    answer_is_champion: ClassVar[bool]
    estimates: ClassVar[bool]

    @classmethod
    def for_scene(cls, scene: Scene, space: GenomeSpace) -> "Engine": ...

    def next_generation(self, cfg: IGAConfig, seed: int, generation: int, history) -> list: ...

    def match_prior(self, history, members): ...

    def match_belief(self, history, members, rng): ...

    def answer(self, cfg: IGAConfig, history) -> Answer: ...

    def answer_text(self, generation: int) -> str: ...

    def final_text(self, generation: int) -> str: ...


class PaperEngine:
    """The paper's IGA: breeds from the last generation's tournament fitness; answers its champion.
    `target_rule` (`operators.Mating`'s target rule: `(pool, parents, rng) -> targets (k, K)`, `pool.targets (n, K)`) lets a benchmark
    try another reading of the child's target draw (default the paper's `operators.FitnessShare`, shift by
    shift for a sequence of gaze shifts)."""

    name = "paper"
    answer_is_champion = True
    estimates = False

    def __init__(self, space: GenomeSpace, target_rule=None):
        self.space = space
        self.target_rule = target_rule or operators.FitnessShare(space.repeat_targets)

    @classmethod
    def for_scene(cls, scene: Scene, space: GenomeSpace) -> "PaperEngine":
        return cls(space)

    def next_generation(self, cfg: IGAConfig, seed: int, generation: int, history) -> list:
        members = list(history[-1].members)
        ids = [m.id for m in members]
        fitness = tournament.fitness_vector(tournament.tournament_fitness(history[-1].results, cfg), ids)
        offspring = operators.breed_by_fitness(
            np.array([m.targets for m in members]), np.array([m.u for m in members]), fitness, cfg,
            rng_for(seed, generation, "breed"), self.space.repair_unit, n_targets=self.space.n_targets,
            target_rule=self.target_rule)
        return _individuals(offspring, ids, next_id(history), seed, generation, self.space)

    def answer(self, cfg: IGAConfig, history) -> Answer:
        return Answer(history[-1].results[-1].winner)

    def match_prior(self, history, members):
        """The paper engine holds no belief about a match before its votes: None."""
        return None

    def match_belief(self, history, members, rng):
        """None, as `match_prior`."""
        return None

    def answer_text(self, generation: int) -> str:
        return f"the champion of generation {generation + 1}"

    def final_text(self, generation: int) -> str:
        return self.answer_text(generation)


class AssistedEngine:
    """The model-assisted engine (`gazeiga.ga.assisted`) over a run's history of rated generations.
    Every decision is a function of the history alone (the journal), so a resumed run decides alike."""

    name = "assisted"
    answer_is_champion = False
    estimates = True

    def __init__(self, scene: Scene, space: GenomeSpace, acfg: assisted.AssistedConfig | None = None):
        self.space = space
        self.acfg = acfg or assisted.AssistedConfig()
        self.features = assisted.Features.for_config(scene, space, self.acfg)
        self._models = {}  # history prefix -> (ids, targets, U, Model): each is fit once per process

    @classmethod
    def for_scene(cls, scene: Scene, space: GenomeSpace) -> "AssistedEngine":
        return cls(scene, space)

    def archive(self, history) -> tuple:
        """(ids, targets (N, K), U (N, genes)) of every individual shown, in order of first showing."""
        seen = {}
        for rated in history:
            for m in rated.members:
                seen.setdefault(m.id, m)
        ids = list(seen)
        return ids, np.array([seen[i].targets for i in ids], dtype=np.int64), np.array([seen[i].u for i in ids])

    def model(self, history) -> tuple:
        """(ids, targets, U, Model) fit on every vote of `history` (each rater's, where a match had several)."""
        key = tuple(history)
        if key not in self._models:
            ids, targets, U = self.archive(history)
            row = {i: k for k, i in enumerate(ids)}
            results = [r for rated in history for r in rated.comparisons]
            model = assisted.fit_model(self.features(targets, U), targets, [row[r.winner] for r in results],
                                       [row[r.loser] for r in results], [r.clearly for r in results], self.acfg,
                                       self.space.n_targets)
            self._models[key] = (ids, targets, U, model)
        return self._models[key]

    def consistency(self, history) -> float:
        """How predictable the rater is: the share of the votes of each generation g >= 1 that the
        model fit on the generations before g predicted, as (hits + 3) / (votes + 6): three hits and
        three misses of prior, so that one lucky generation does not count as a consistent rater."""
        hits = n = 0
        for g in range(1, len(history)):
            model = self.model(history[:g])[3]
            members = history[g].members
            t = np.array([m.targets for m in members], dtype=np.int64)
            mean = model.predict(self.features(t, np.array([m.u for m in members])), t)
            row = {m.id: k for k, m in enumerate(members)}
            hits += sum(bool(mean[row[r.winner]] > mean[row[r.loser]]) for r in history[g].comparisons)
            n += len(history[g].comparisons)
        return (hits + 3) / (n + 6)

    def next_generation(self, cfg: IGAConfig, seed: int, generation: int, history) -> list:
        ids, targets, U, model = self.model(history)
        threshold = self.acfg.screen_consistency
        screen = threshold is not None and self.consistency(history) >= threshold
        offspring = assisted.breed(targets, U, model, cfg, self.acfg, rng_for(seed, generation, "breed"),
                                   self.space.repair_unit, self.features, n_targets=self.space.n_targets,
                                   screen=screen)
        members = _individuals(offspring, ids, next_id(history), seed, generation, self.space)
        if self.acfg.spread_pairs:  # the model's features decide who meets whom in round 1
            t = np.array([m.targets for m in members], dtype=np.int64)
            members = [members[k] for k in assisted.spread_order(model.z(self.features(t, np.array([m.u for m in members])), t))]
        return members

    def match_prior(self, history, members):
        """`prior(a, b)`: the model's (fit on `history`) predicted log-odds that a vote prefers individual
        `a` to `b` of `members`, in vote-noise units; None before any generation was rated."""
        if not history:
            return None
        model = self.model(history)[3]
        t = np.array([m.targets for m in members], dtype=np.int64)
        utility = dict(zip((m.id for m in members), model.predict(self.features(t, np.array([m.u for m in members])), t)))
        return lambda a, b: float(utility[a] - utility[b])

    def match_belief(self, history, members, rng, draws: int = STAKES_DRAWS):
        """`belief(a, b)`: the model's (fit on `history`) `quorum.Belief` about a match of two `members`:
        the posterior mean and sd of `f(a) - f(b)` (vote-noise units) and the stakes, the chance that a or
        b is the best of the members and the model's best so far, from `draws` joint posterior draws of
        `rng` (the generation's "stakes" stream). None before any generation was rated."""
        if not history:
            return None
        model = self.model(history)[3]
        t = np.array([m.targets for m in members], dtype=np.int64)
        best = int(np.argmax(model.mean))   # the answer so far (`assisted.pick`)
        Z = np.vstack([model.z(self.features(t, np.array([m.u for m in members])), t), model.Z[best:best + 1]])
        k = model.kernel(Z, model.Z)
        mean = k @ model.posterior.alpha
        cov = model.posterior.joint_covariance(k, model.kernel(Z, Z))
        cov = (cov + cov.T) / 2.0
        w, V = np.linalg.eigh(cov)
        sample = mean + (rng.standard_normal((draws, len(mean))) * np.sqrt(np.maximum(w, 0.0))) @ V.T
        share = np.bincount(np.argmax(sample, axis=1), minlength=len(mean)) / draws
        row = {m.id: j for j, m in enumerate(members)}
        clear = float(self.acfg.clearly_weight)

        def belief(a, b):
            i, j = row[a], row[b]
            var = cov[i, i] + cov[j, j] - 2.0 * cov[i, j]
            return Belief(float(mean[i] - mean[j]), float(np.sqrt(max(var, 0.0))), float(share[i] + share[j]), clear)
        return belief

    def answer(self, cfg: IGAConfig, history) -> Answer:
        """The shown individual of highest model mean; `estimate` and `sd` are its utility minus the
        average of generation 0 (vote-noise units: +1 is preferred in 73% of votes to that average)."""
        ids, _, _, model = self.model(history)
        best = assisted.pick(model, self.acfg.pick_sd)
        mean, sd = model.relative(range(len(history[0].members)))
        return Answer(ids[best], float(mean[best]), float(sd[best]))

    def answer_text(self, generation: int) -> str:
        return f"the model's best after generation {generation + 1}"

    def final_text(self, generation: int) -> str:
        return "the model's best of all generations"


ENGINES = {engine.name: engine for engine in (PaperEngine, AssistedEngine)}


def engine_for(name: str, scene: Scene, space: GenomeSpace | None = None) -> Engine:
    """The engine called `name` (a key of `ENGINES`) for runs in `scene`."""
    if name not in ENGINES:
        raise ValueError(f"unknown engine {name!r}; choose one of {', '.join(ENGINES)}")
    return ENGINES[name].for_scene(scene, space or GenomeSpace.from_scene(scene))
