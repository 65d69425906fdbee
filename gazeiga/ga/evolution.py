"""How a run drives the IGA engine: which derived random stream each decision uses, the bracket
order, and how ids are given. One place, used by a run (`gazeiga.review.run`) and by the in-memory
simulation (`gazeiga.ga.simulate`), so a simulated run and a real one make the same decisions.

- generation 0: `rng_for(seed, 0, "init")` draws the targets (equal shares), then the genes;
- round r of generation g: left/right placement from `rng_for(seed, g, "placement", r)`;
- generation g (g >= 1) is bred from g - 1 with `rng_for(seed, g, "breed")`; elites keep their id
  (and so their clip), children get new ids; the bracket order is then shuffled with
  `rng_for(seed, g, "placement", 0)` so the elites do not always meet each other in round 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.ga import operators, tournament
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.space import GenomeSpace
from gazeiga.seeding import rng_for


@dataclass(frozen=True)
class Individual:
    """One individual of a generation: its target index and unit genes, and where it came from."""

    id: int
    target: int
    u: tuple                     # 16 floats in [0, 1] (gazeiga.anim.genome layout)
    source: int | None = None    # id of the individual an elite copies
    parents: tuple | None = None  # ids of a child's UNDX parents (p1, p2, p3)

    def to_json(self) -> dict:
        return {"id": self.id, "target": self.target, "u": list(self.u), "source": self.source,
                "parents": None if self.parents is None else list(self.parents)}

    @classmethod
    def from_json(cls, data: dict) -> "Individual":
        parents = data.get("parents")
        return cls(int(data["id"]), int(data["target"]), tuple(float(x) for x in data["u"]),
                   data.get("source"), None if parents is None else tuple(parents))


def generation_zero(space: GenomeSpace, population: int, seed: int, seed_genomes=()) -> list:
    """Individuals 0..P-1: equal shares of each target, uniform genes; hand-made genomes first."""
    rng = rng_for(seed, 0, "init")
    targets = operators.initial_targets(space.n_targets, population, rng)
    U = space.random_unit(population, rng)
    for k, genome in enumerate(seed_genomes):
        targets[k], U[k] = space.encode(genome)
    return [Individual(k, int(t), tuple(float(x) for x in u), None, None) for k, (t, u) in enumerate(zip(targets, U))]


def first_matches(seed: int, generation: int, members) -> list:
    """Round 1 of `generation`, in bracket order."""
    return tournament.first_round([m.id for m in members], rng_for(seed, generation, "placement", 1))


def next_matches(seed: int, generation: int, results) -> list:
    """The next round after `results` (one complete round)."""
    return tournament.next_round(results, rng_for(seed, generation, "placement", results[0].match.round + 1))


def next_generation(space: GenomeSpace, cfg: IGAConfig, seed: int, generation: int, members,
                    fitness: dict, next_id: int, *, breed=operators.breed) -> list:
    """Individuals of `generation`, bred from the rated `members` of generation - 1 (fitness by id).
    `breed` (signature of `operators.breed`) lets a benchmark try an engine variant."""
    ids = [m.id for m in members]
    offspring = breed(np.array([m.target for m in members]), np.array([m.u for m in members]),
                      tournament.fitness_vector(fitness, ids), cfg, rng_for(seed, generation, "breed"),
                      space.repair_unit, n_targets=space.n_targets)
    bred = []
    for k, target in enumerate(offspring.targets):
        u = tuple(float(x) for x in offspring.U[k])
        if offspring.source[k] >= 0:
            elite = ids[offspring.source[k]]
            bred.append(Individual(elite, int(target), u, elite, None))
        else:
            bred.append(Individual(next_id, int(target), u, None, tuple(ids[p] for p in offspring.parents[k])))
            next_id += 1
    order = rng_for(seed, generation, "placement", 0).permutation(len(bred))
    return [bred[k] for k in order]
