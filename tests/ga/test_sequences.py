"""Sequences of gaze shifts in the GA: the gap encoding of the timeline (every vector is an ordered
sequence), the per-shift target draw (the paper's Pr^j per shift), generation 0 over target
combinations, and the repair of target repeats."""

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gazeiga.anim.genome import Genome, Layout, Shift
from gazeiga.ga import operators, sequences
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.space import GenomeSpace, timeline, timeline_gaps
from gazeiga.seeding import rng_for

CHI2_999 = {1: 10.828, 2: 13.816, 3: 16.266, 5: 20.515}  # chi-square 99.9% quantiles by degrees of freedom


def rng(seed):
    return np.random.default_rng(seed)


@pytest.fixture(scope="module")
def spaces(scene):
    return {k: GenomeSpace.from_scene(scene, shifts=k) for k in (1, 2, 3, 4)}


def ordered(times: np.ndarray, duration: float) -> bool:
    """The order `gazeiga.anim.sequence` needs: within a shift, between shifts, inside the clip."""
    within = np.all(np.diff(times, axis=1) >= 0) and times.min() >= 0 and times.max() <= duration
    between = np.all(times[1:, 0] >= times[:-1, 2]) and np.all(times[1:, 1] >= times[:-1, 3])
    return bool(within and between)


# ------------------------------------------------------------------------------------ the encoding

def test_layout_of_one_shift_is_the_papers():
    one = Layout(1)
    assert (one.offset(0), one.times, one.blend, one.threshold, one.max, one.size) == (
        slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13), slice(13, 16), 16)
    assert [Layout(k).size for k in (2, 3, 4)] == [24, 31, 38]


@settings(max_examples=200, deadline=None)
@given(k=st.integers(2, 4), data=st.data())
def test_every_gap_vector_is_an_ordered_timeline(k, data):
    gaps = np.array(data.draw(st.lists(st.floats(-0.5, 1.5), min_size=4 * k + 1, max_size=4 * k + 1)))
    times = timeline(gaps, k, 6.0)
    assert times.shape == (k, 4) and ordered(times, 6.0)


@settings(max_examples=150, deadline=None)
@given(k=st.integers(2, 4), seed=st.integers(0, 10_000), data=st.data())
def test_random_and_bred_vectors_decode_to_valid_sequences(spaces, k, seed, data):
    """Any vector (clipped) decodes to a genome `validate` accepts, and so do UNDX children of such
    vectors and their mutations, after repair (which only clips and fixes TA < MA)."""
    space = spaces[k]
    u = np.array(data.draw(st.lists(st.floats(-0.5, 1.5), min_size=space.n_genes, max_size=space.n_genes)))
    targets = sequences.initial_sequences(space.n_targets, k, 1, rng(seed))[0]
    space.validate(space.decode(targets, space.repair_unit(u)))
    parents = space.random_unit(3, rng(seed))
    child, _ = operators.mutate(operators.undx(*parents, rng(seed + 1)), 0.3, rng(seed + 2))
    space.validate(space.decode(targets, space.repair_unit(child)))


def test_random_sequences_are_direct_and_separated_alike(spaces):
    space = spaces[2]
    U = space.random_unit(4000, rng(1))
    gaps = U[:, space.layout.times]
    direct = np.mean([timeline(g, 2, 6.0)[1, 0] < timeline(g, 2, 6.0)[0, 3] for g in gaps])
    assert 0.45 < direct < 0.55


@pytest.mark.parametrize("k", [2, 3, 4])
def test_encode_then_decode_gives_the_genome_back(spaces, k):
    space = spaces[k]
    for u in space.random_unit(50, rng(k)):
        targets = tuple(sequences.initial_sequences(space.n_targets, k, 1, rng(int(u[0] * 1e6)))[0])
        genome = space.decode(targets, u)
        back_targets, back_u = space.encode(genome)
        assert back_targets == targets and back_u.shape == (space.n_genes,)
        assert np.all((back_u >= 0) & (back_u <= 1)) and back_u[space.layout.times].max() == 1.0
        again = space.decode(back_targets, back_u)
        assert again.targets == genome.targets
        np.testing.assert_allclose(again.reals, genome.reals, atol=1e-9)


def test_a_hand_written_sequence_round_trips_exactly_enough(spaces):
    genome = Genome((Shift("car", (0.0, 0.9, 0.4), 2.0, 2.6, 3.8, 4.5),
                     Shift("pedestrian", (0.0, 1.6, 0.0), 3.8, 4.5, 5.4, 6.0)),
                    (1.0, 0.6, 0.25), (0.0, 5.0, 15.0), (35.0, 60.0, 30.0))
    spaces[2].validate(genome)
    targets, u = spaces[2].encode(genome)
    assert targets == (1, 2)
    np.testing.assert_allclose(spaces[2].decode(targets, u).reals, genome.reals, atol=1e-12)
    np.testing.assert_allclose(timeline(timeline_gaps(np.array([s.times for s in genome.shifts]), 6.0), 2, 6.0),
                               [s.times for s in genome.shifts], atol=1e-12)


def test_one_shift_space_is_unchanged(scene, space, spaces):
    """`from_scene(scene)` is the paper's space, and the K = 1 space decodes like it."""
    assert space.n_shifts == spaces[1].n_shifts == 1 and space.n_genes == 16
    for t, u in zip(range(9), space.random_unit(9, rng(2))):
        assert spaces[1].decode(t % 3, u) == space.decode(t % 3, u)


# ------------------------------------------------------------------------------- the target genes

def test_shift_probabilities_are_the_papers_formula_per_shift():
    f = np.array([10, 7, 7, 4, 4, 4, 1, 7])
    t = np.array([[0, 1], [1, 2], [2, 0], [0, 2], [0, 1], [1, 0], [2, 1], [1, 2]])
    # shift 0: g = [10+4+4, 7+4+7, 7+1] = [18, 18, 8]; shift 1: g = [7+4, 10+4+1, 7+4+7] = [11, 15, 18]
    p = operators.shift_probabilities(t, f, 3)
    np.testing.assert_allclose(p, [np.array([18, 18, 8]) / 44, np.array([11, 15, 18]) / 44])
    np.testing.assert_allclose(p[0], operators.target_probabilities(t[:, 0], f, 3))


def chi_square(observed: np.ndarray, expected: np.ndarray) -> float:
    keep = expected > 0
    assert np.all(observed[~keep] == 0)
    return float(((observed[keep] - expected[keep]) ** 2 / expected[keep]).sum())


def test_the_draw_follows_pr_j_per_shift_when_repeats_are_allowed():
    probs = np.array([[0.5, 0.3, 0.2], [0.1, 0.1, 0.8]])
    n = 30000
    draws = operators.draw_sequences(probs, n, rng(7), repeat=True)
    for k in range(2):
        assert chi_square(np.bincount(draws[:, k], minlength=3), n * probs[k]) < CHI2_999[2]
    pairs = np.bincount(draws[:, 0] * 3 + draws[:, 1], minlength=9)  # the shifts are drawn independently
    assert chi_square(pairs, n * np.outer(probs[0], probs[1]).ravel()) < 26.125  # 8 dof


def test_without_repeats_a_shift_is_drawn_from_its_pr_j_without_the_previous_target():
    """P(a, b) = Pr_0(a) Pr_1(b) / (1 - Pr_1(a)) for b != a, 0 for b == a: the formula, tested; and
    the plain product (what a draw that ignored the rule would give) is refused."""
    probs = np.array([[0.5, 0.3, 0.2], [0.6, 0.3, 0.1]])
    n = 40000
    draws = operators.draw_sequences(probs, n, rng(8), repeat=False)
    assert np.all(draws[:, 0] != draws[:, 1])
    expected = np.array([[probs[0, a] * (probs[1, b] / (1 - probs[1, a]) if a != b else 0.0) for b in range(3)]
                         for a in range(3)]).ravel()
    observed = np.bincount(draws[:, 0] * 3 + draws[:, 1], minlength=9)
    assert chi_square(observed, n * expected) < CHI2_999[5]
    naive = np.outer(probs[0], probs[1]) * (1 - np.eye(3))
    assert chi_square(observed, n * naive.ravel() / naive.sum()) > CHI2_999[5]


def test_a_shift_with_only_the_previous_target_left_is_drawn_uniformly_among_the_others():
    probs = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    draws = operators.draw_sequences(probs, 6000, rng(9), repeat=False)
    assert np.all(draws[:, 0] == 0) and set(draws[:, 1]) == {1, 2}
    assert abs(np.mean(draws[:, 1] == 1) - 0.5) < 0.03


def test_breed_draws_each_childs_targets_by_the_shift_rule(spaces):
    """Through `operators.breed_by_fitness` with the per-shift rule: every child's shift k follows Pr^j_k."""
    space = spaces[2]
    U = space.random_unit(8, rng(0))
    targets = np.array([[0, 1], [1, 2], [2, 0], [0, 2], [0, 1], [1, 0], [2, 1], [1, 2]])
    fitness = np.array([10, 7, 7, 4, 4, 4, 1, 7])
    cfg = IGAConfig(mutation_rate=0.0)
    rule = operators.FitnessShare(repeat=True)
    kids = np.concatenate([operators.breed_by_fitness(targets, U, fitness, cfg, rng_for(s, 1, "breed"),
                                                      space.repair_unit, n_targets=3, target_rule=rule).targets[2:]
                           for s in range(2000)])
    p = operators.shift_probabilities(targets, fitness, 3)
    for k in range(2):
        assert chi_square(np.bincount(kids[:, k], minlength=3), len(kids) * p[k]) < CHI2_999[2]


def test_the_paper_engine_of_one_shift_breeds_with_the_papers_rule(spaces):
    from gazeiga.ga import evolution

    assert evolution.PaperEngine(spaces[1]).target_rule == operators.FitnessShare(spaces[1].repeat_targets)
    assert evolution.PaperEngine(spaces[2]).target_rule == operators.FitnessShare(spaces[2].repeat_targets)


def test_the_fitness_share_of_one_shift_is_the_papers_draw_exactly():
    """One rule for one shift and for sequences: on `(n,)` targets it draws what `draw_targets` of the
    paper's `Pr^j` draws, the same random numbers."""
    targets, fitness = np.array([0, 1, 2, 0, 1, 0, 2, 2]), np.array([10, 7, 7, 4, 4, 4, 1, 7])
    pool, parents = operators.Pool(targets, np.zeros((8, 16)), 3, fitness), np.zeros((40, 3), dtype=np.int64)
    drawn = operators.FitnessShare()(pool, parents, rng(11))
    paper = operators.draw_targets(operators.target_probabilities(targets, fitness, 3), 40, rng(11))
    assert drawn.shape == (40,) and np.array_equal(drawn, paper)


# ---------------------------------------------------------------------------------- generation 0

def test_generation_zero_of_one_shift_is_the_papers_draw():
    for seed in range(20):
        assert np.array_equal(sequences.initial_sequences(3, 1, 8, rng(seed)),
                              operators.initial_targets(3, 8, rng(seed))[:, None])


@pytest.mark.parametrize("n_targets, k, population, repeat, combos", [
    (3, 2, 8, False, 6), (3, 2, 8, True, 9), (3, 2, 16, False, 6), (3, 3, 8, False, 12), (2, 3, 8, False, 2)])
def test_generation_zero_covers_the_combinations_evenly(n_targets, k, population, repeat, combos, ):
    assert len(sequences.combinations(n_targets, k, repeat)) == combos
    for seed in range(10):
        t = sequences.initial_sequences(n_targets, k, population, rng(seed), repeat)
        assert t.shape == (population, k)
        if not repeat:
            assert np.all(t[:, 1:] != t[:, :-1])
        counts = {c: 0 for c in itertools.product(range(n_targets), repeat=k)
                  if repeat or all(a != b for a, b in zip(c, c[1:]))}
        for row in map(tuple, t):
            counts[row] += 1
        assert max(counts.values()) - min(counts.values()) <= 1   # as evenly as the population allows


def test_no_sequence_over_one_target_without_repeats():
    with pytest.raises(ValueError, match="without looking at one target twice"):
        sequences.initial_sequences(1, 2, 8, rng(0))
    assert sequences.initial_sequences(1, 2, 4, rng(0), repeat=True).tolist() == [[0, 0]] * 4


# ------------------------------------------------------------------------------ repeats repaired

def test_repair_redraws_the_mutated_target_of_a_repeat():
    targets = np.array([[0, 0, 1], [2, 1, 1], [0, 1, 2], [1, 1, 1]])
    mutated = np.array([[True, False, False], [False, False, True], [False, True, False], [False, True, False]])
    for seed in range(30):
        out = sequences.repair_repeats(targets, mutated, 3, rng(seed))
        assert np.all(out[:, 1:] != out[:, :-1])
        assert out[0, 1:].tolist() == [0, 1] and out[0, 0] in (1, 2)      # the mutated first shift changed
        assert out[1, :2].tolist() == [2, 1] and out[1, 2] in (0, 2)       # the mutated last shift changed
        assert out[2].tolist() == [0, 1, 2]                                # no repeat: unchanged
    assert np.array_equal(sequences.repair_repeats(targets[2:3], mutated[2:3], 3, rng(0)), targets[2:3])


def test_a_run_never_breeds_a_repeat_unless_the_scene_allows_it(scene, spaces):
    """Through a whole simulated run of both engines (their own path, `evolution`): mutation at rate 1/2
    makes many repeats, none survives; with repeats allowed some are shown."""
    from gazeiga.ga import evolution
    from gazeiga.ga.rater import SimulatedRater, random_ideal
    from gazeiga.ga.simulate import simulate

    cfg = IGAConfig(mutation_rate=0.5, generations=6)
    ideal = random_ideal(scene, (0, 1, 2), rng(4)).genome
    for space in (spaces[3], dataclasses.replace(spaces[3], repeat_targets=True)):
        shown = []
        for engine in (evolution.PaperEngine(space), evolution.AssistedEngine(scene, space)):
            sim = simulate(scene, SimulatedRater(scene, ideal, error_rate=0.0), cfg, 3, engine=engine)
            shown += [t for r in sim.records[1:] for t in r.targets.tolist()]
        repeats = sum(any(a == b for a, b in zip(t, t[1:])) for t in shown)
        assert (repeats > 0) if space.repeat_targets else (repeats == 0), repeats
