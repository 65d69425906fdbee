"""How a run drives the engine: generation 0, the streams each decision uses, ids and bracket order."""

from __future__ import annotations

import numpy as np
import pytest

from gazeiga.ga import evolution
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.evolution import Individual
from gazeiga.ga.tournament import Result


def test_generation_zero_has_equal_target_shares_and_puts_hand_made_genomes_first(space, demo_genome):
    members = evolution.generation_zero(space, 8, seed=3, seed_genomes=(demo_genome,))
    assert [m.id for m in members] == list(range(8))
    targets, u = space.encode(demo_genome)
    assert members[0].targets == targets and np.allclose(members[0].u, u)
    again = evolution.generation_zero(space, 8, seed=3)
    assert [m.targets for m in again[1:]] == [m.targets for m in members[1:]]   # the seed decides the rest
    counts = np.bincount([m.targets[0] for m in again], minlength=space.n_targets)
    assert counts.max() - counts.min() <= 1
    assert evolution.generation_zero(space, 8, seed=4) != again


def play_final(seed, generation, members):
    """Every match won by the lower id, clearly: the results of a whole bracket."""
    results, matches = [], evolution.first_matches(seed, generation, members)
    while True:
        rnd = [Result(m, min(m.a, m.b), max(m.a, m.b), True) for m in matches]
        results += rnd
        if len(rnd) == 1:
            return results
        matches = evolution.next_matches(seed, generation, rnd)


@pytest.mark.parametrize("name", list(evolution.ENGINES))
def test_next_generation_keeps_elite_ids_gives_children_new_ids_and_shuffles_the_bracket(space, scene, name):
    """Both engines: elites keep their id, children are numbered one past every id shown."""
    engine = evolution.engine_for(name, scene, space)
    cfg = IGAConfig()
    members = tuple(evolution.generation_zero(space, 8, seed=5))
    history = [evolution.Rated(members, tuple(play_final(5, 0, members)))]
    bred = engine.next_generation(cfg, 5, 1, history)
    elites = [m for m in bred if m.source is not None]
    assert len(elites) == 2 and all(m.id == m.source and m.parents is None for m in elites)
    if name == "paper":  # the lower id wins every match: 0 is the champion, kept as an elite
        assert 0 in {m.id for m in elites}
    children = [m for m in bred if m.source is None]
    assert sorted(m.id for m in children) == list(range(8, 14)) and evolution.next_id(history) == 8
    assert all(len(m.parents) == 3 and set(m.parents) <= set(range(8)) for m in children)
    assert [m.id for m in bred] != [0, 1, *range(8, 14)]                 # bracket order shuffled
    assert bred == engine.next_generation(cfg, 5, 1, history)  # replays
    assert bred != engine.next_generation(cfg, 6, 1, history)
    later = history + [evolution.Rated(tuple(bred), tuple(play_final(5, 1, bred)))]
    assert min(m.id for m in engine.next_generation(cfg, 5, 2, later) if m.source is None) == 14


def test_the_engine_registry_answers_what_a_run_asks_by_name():
    assert list(evolution.ENGINES) == ["paper", "assisted"]
    paper, assisted = evolution.ENGINES["paper"], evolution.ENGINES["assisted"]
    assert paper.answer_is_champion and not assisted.answer_is_champion
    assert assisted.estimates and not paper.estimates
    with pytest.raises(ValueError, match="unknown engine 'fancy'; choose one of paper, assisted"):
        evolution.engine_for("fancy", None)


def test_matches_come_from_the_placement_stream_of_their_round():
    members = [Individual(i, (0,), (0.5,) * 16) for i in range(8)]
    results = play_final(7, 2, members)
    assert [r.match.round for r in results] == [1] * 4 + [2] * 2 + [3]
    assert results == play_final(7, 2, members) and results[-1].winner == 0
    sides = {tuple(m.a for m in evolution.first_matches(s, 2, members)) for s in range(20)}
    assert len(sides) > 1
