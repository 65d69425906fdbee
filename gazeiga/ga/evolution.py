"""How a run drives the engine: which derived random stream each decision uses, the bracket order,
how ids are given, and the two engines. One place, used by a run (`gazeiga.review.run`) and by the
in-memory simulation (`gazeiga.ga.simulate`), so a simulated run and a real one make the same decisions.

- generation 0: `rng_for(seed, 0, "init")` draws the targets (equal shares; of target sequences for
  several gaze shifts, `gazeiga.ga.sequences`), then the genes;
- round r of generation g: left/right placement from `rng_for(seed, g, "placement", r)`;
- generation g (g >= 1) is bred from the rated generations before it with `rng_for(seed, g, "breed")`;
  elites keep their id (and so their clip), children get new ids; the bracket order is then shuffled
  with `rng_for(seed, g, "placement", 0)` so the elites do not always meet each other in round 1;
  a sequence's target repeats made by mutation are repaired with `rng_for(seed, g, "repeats")`.

Engines (`engine_for(name, ...)`; a run stores the name):
- `paper`: the paper's IGA (`operators.breed` on the last generation's tournament fitness); the
  answer is the champion of the last rated generation.
- `assisted`: `gazeiga.ga.assisted`: a preference model fit on every vote of the run ranks parents
  and elites (from every generation shown) and gives the answer with its estimate and uncertainty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim.scene import Scene
from gazeiga.ga import assisted, operators, sequences, tournament
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.space import GenomeSpace
from gazeiga.seeding import rng_for

ENGINES = ("paper", "assisted")


@dataclass(frozen=True)
class Individual:
    """One individual of a generation: its target index and unit genes, and where it came from."""

    id: int
    target: int | tuple          # the target index; for a sequence of K shifts, K indices in order
    u: tuple                     # floats in [0, 1] (gazeiga.anim.genome.Layout: 16 for one shift)
    source: int | None = None    # id of the individual an elite copies
    parents: tuple | None = None  # ids of a child's UNDX parents (p1, p2, p3)

    def to_json(self) -> dict:
        target = list(self.target) if isinstance(self.target, tuple) else self.target
        return {"id": self.id, "target": target, "u": list(self.u), "source": self.source,
                "parents": None if self.parents is None else list(self.parents)}

    @classmethod
    def from_json(cls, data: dict) -> "Individual":
        parents, target = data.get("parents"), data["target"]
        return cls(int(data["id"]), tuple(int(j) for j in target) if isinstance(target, list) else int(target),
                   tuple(float(x) for x in data["u"]), data.get("source"), None if parents is None else tuple(parents))


def generation_zero(space: GenomeSpace, population: int, seed: int, seed_genomes=()) -> list:
    """Individuals 0..P-1: equal shares of each target (of each target sequence, for several gaze
    shifts), uniform genes; hand-made genomes first."""
    rng = rng_for(seed, 0, "init")
    targets = sequences.initial_sequences(space.n_targets, space.n_shifts, population, rng, space.repeat_targets)
    U = space.random_unit(population, rng)
    for k, genome in enumerate(seed_genomes):
        targets[k], U[k] = space.encode(genome)
    return [Individual(k, sequences.target_gene(t), tuple(float(x) for x in u), None, None)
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


def _individuals(offspring: operators.Offspring, ids: list, next_id: int, seed: int, generation: int,
                 space: GenomeSpace) -> list:
    """Individuals of a bred generation: elites keep the id of the row they copy (`ids[source]`),
    children get ids from `next_id` on; then the bracket order is shuffled. A sequence whose target
    mutation made a shift look at the same target as the one before, where the scene does not allow
    it, is repaired first (`sequences.repair_repeats`, with its own stream `"repeats"`)."""
    targets = offspring.targets
    if space.n_shifts > 1 and not space.repeat_targets:
        targets = sequences.repair_repeats(targets, offspring.target_mutated, space.n_targets,
                                           rng_for(seed, generation, "repeats"))
    bred = []
    for k, target in enumerate(targets):
        u = tuple(float(x) for x in offspring.U[k])
        if offspring.source[k] >= 0:
            elite = ids[offspring.source[k]]
            bred.append(Individual(elite, sequences.target_gene(target), u, elite, None))
        else:
            bred.append(Individual(next_id, sequences.target_gene(target), u, None, tuple(ids[p] for p in offspring.parents[k])))
            next_id += 1
    order = rng_for(seed, generation, "placement", 0).permutation(len(bred))
    return [bred[k] for k in order]


def next_generation(space: GenomeSpace, cfg: IGAConfig, seed: int, generation: int, members,
                    fitness: dict, next_id: int, *, breed=operators.breed) -> list:
    """The paper engine: individuals of `generation`, bred from the rated `members` of generation - 1
    (fitness by id). `breed` (signature of `operators.breed`) lets a benchmark try a variant."""
    ids = [m.id for m in members]
    rule = {} if space.n_shifts == 1 else {"target_rule": sequences.shift_fitness_share(space.repeat_targets)}
    offspring = breed(np.array([m.target for m in members]), np.array([m.u for m in members]),
                      tournament.fitness_vector(fitness, ids), cfg, rng_for(seed, generation, "breed"),
                      space.repair_unit, n_targets=space.n_targets, **rule)
    return _individuals(offspring, ids, next_id, seed, generation, space)


class PaperEngine:
    """The paper's IGA: breeds from the last generation's tournament fitness; answers its champion."""

    name = "paper"

    def __init__(self, space: GenomeSpace, breed=operators.breed):
        self.space, self.breed = space, breed

    def next_generation(self, cfg: IGAConfig, seed: int, generation: int, history, next_id: int) -> list:
        last = history[-1]
        return next_generation(self.space, cfg, seed, generation, list(last.members),
                               tournament.tournament_fitness(last.results, cfg), next_id, breed=self.breed)

    def answer(self, cfg: IGAConfig, history) -> Answer:
        return Answer(history[-1].results[-1].winner)


class AssistedEngine:
    """The model-assisted engine (`gazeiga.ga.assisted`) over a run's history of rated generations.
    Every decision is a function of the history alone (the journal), so a resumed run decides alike."""

    name = "assisted"

    def __init__(self, scene: Scene, space: GenomeSpace, acfg: assisted.AssistedConfig | None = None):
        self.space = space
        self.acfg = acfg or assisted.AssistedConfig()
        self.features = assisted.Features(scene, space, self.acfg.feature_fps)
        self._models = {}  # history prefix -> (ids, targets, U, Model): each is fit once per process

    def archive(self, history) -> tuple:
        """(ids, targets (N,), U (N, 16)) of every individual shown, in order of first showing."""
        seen = {}
        for rated in history:
            for m in rated.members:
                seen.setdefault(m.id, m)
        ids = list(seen)
        return ids, np.array([seen[i].target for i in ids], dtype=np.int64), np.array([seen[i].u for i in ids])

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
            t = np.array([m.target for m in members], dtype=np.int64)
            mean = model.predict(self.features(t, np.array([m.u for m in members])), t)
            row = {m.id: k for k, m in enumerate(members)}
            hits += sum(bool(mean[row[r.winner]] > mean[row[r.loser]]) for r in history[g].comparisons)
            n += len(history[g].comparisons)
        return (hits + 3) / (n + 6)

    def next_generation(self, cfg: IGAConfig, seed: int, generation: int, history, next_id: int) -> list:
        ids, targets, U, model = self.model(history)
        threshold = self.acfg.screen_consistency
        screen = threshold is not None and self.consistency(history) >= threshold
        offspring = assisted.breed(targets, U, model, cfg, self.acfg, rng_for(seed, generation, "breed"),
                                   self.space.repair_unit, self.features, n_targets=self.space.n_targets,
                                   screen=screen)
        return _individuals(offspring, ids, next_id, seed, generation, self.space)

    def answer(self, cfg: IGAConfig, history) -> Answer:
        """The shown individual of highest model mean; `estimate` and `sd` are its utility minus the
        average of generation 0 (vote-noise units: +1 is preferred in 73% of votes to that average)."""
        ids, _, _, model = self.model(history)
        best = assisted.pick(model)
        mean, sd = model.relative(range(len(history[0].members)))
        return Answer(ids[best], float(mean[best]), float(sd[best]))


def engine_for(name: str, scene: Scene, space: GenomeSpace | None = None):
    """The engine called `name` ("paper" or "assisted") for runs in `scene`."""
    space = space or GenomeSpace.from_scene(scene)
    if name == "paper":
        return PaperEngine(space)
    if name == "assisted":
        return AssistedEngine(scene, space)
    raise ValueError(f"unknown engine {name!r}; choose one of {', '.join(ENGINES)}")
