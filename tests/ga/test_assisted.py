"""gazeiga.ga.assisted and the assisted engine of gazeiga.ga.evolution: features, the model fit,
breeding (elites, parents, targets, screening), the answer, and whole simulated runs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gazeiga.anim.gaze import animate
from gazeiga.ga import assisted, evolution, preference
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.rater import SimulatedRater, random_ideal
from gazeiga.ga.simulate import simulate

ACFG = assisted.AssistedConfig()


@pytest.fixture(scope="module")
def features(scene, space):
    return assisted.Features(scene, space, 10)


@pytest.fixture(scope="module")
def ideal(scene):
    return random_ideal(scene, scene.target_index("car"), np.random.default_rng(3)).genome


@pytest.fixture(scope="module")
def run(scene, space, ideal):
    """Four generations of a noiseless rater with the assisted engine, and the engine."""
    engine = evolution.AssistedEngine(scene, space)
    sim = simulate(scene, SimulatedRater(scene, ideal, error_rate=0.0), IGAConfig(), 5, generations=4, engine=engine)
    return sim, engine


def history_of(sim):
    return [evolution.Rated(tuple(evolution.Individual(int(i), tuple(int(j) for j in t), tuple(u)) for i, t, u in zip(r.ids, r.targets, r.U)),
                            r.results) for r in sim.records]


def test_the_model_counts_every_raters_vote_not_only_the_match_outcome(scene, space):
    """Two raters a match: a split match (one vote each way, decided by the tiebreak) tells the model
    less than a unanimous one with the same outcome; without per-vote data it sees only outcomes."""
    from gazeiga.ga.votes import vote_result

    members = evolution.generation_zero(space, 8, 4)
    matches = evolution.first_matches(4, 0, members)
    results = tuple(vote_result(m, "A-2") for m in matches)  # the round's outcomes: A wins every match
    unanimous = tuple(vote_result(m, v) for m in matches for v in ("A-2", "A-2"))
    split = tuple(vote_result(m, v) for m in matches for v in (("A-2", "B-2") if m.number == 1 else ("A-2", "A-2")))
    engine = evolution.AssistedEngine(scene, space)

    def gap(votes):
        ids, _, _, model = engine.model([evolution.Rated(tuple(members), results, votes)])
        first = matches[0]
        return model.mean[ids.index(first.a)] - model.mean[ids.index(first.b)]

    assert gap(unanimous) > gap(split) + 0.1
    assert abs(gap(split)) < 0.5 * gap(unanimous)
    assert gap(()) == gap(results)  # no per-vote data: the outcomes are the votes


def test_feature_distance_is_the_rms_difference_of_the_gaze_angles(scene, space, features):
    rng = np.random.default_rng(1)
    targets, U = np.array([1, 1, 2]), space.random_unit(3, rng)
    X = features(targets, U)
    angles = [animate(scene, space.decode(t, u), 10).angles_deg for t, u in zip(targets, U)]
    for a, b in ((0, 1), (0, 2)):
        rms = math.sqrt(np.mean((angles[a] - angles[b]) ** 2))
        assert np.linalg.norm(X[a] - X[b]) == pytest.approx(rms, rel=1e-9)
    np.testing.assert_array_equal(features(targets[::-1], U[::-1]), X[::-1])  # cached rows, same values
    Z = assisted.full_features(X, targets, 3, 10.0)
    d2 = lambda i, j: float(np.sum((Z[i] - Z[j]) ** 2))  # noqa: E731
    assert d2(0, 2) == pytest.approx(float(np.sum((X[0] - X[2]) ** 2)) + 100.0)
    assert d2(0, 1) == pytest.approx(float(np.sum((X[0] - X[1]) ** 2)))


def test_the_fit_keeps_the_grid_point_of_highest_evidence(run):
    sim, engine = run
    ids, targets, U, model = engine.model(history_of(sim))
    row = {i: k for k, i in enumerate(ids)}
    results = [r for rec in sim.records for r in rec.results]
    winners, losers = [row[r.winner] for r in results], [row[r.loser] for r in results]
    weights = [ACFG.clearly_weight if r.clearly else 1.0 for r in results]
    Z = assisted.full_features(engine.features(targets, U), targets, 3, ACFG.target_gap_deg)
    d2 = ((Z[:, None] - Z[None]) ** 2).sum(-1)
    evidences = {(a, ell): preference.fit(preference.se_kernel(d2, a, ell), winners, losers, weights).log_evidence
                 for a in ACFG.amplitudes for ell in ACFG.lengthscales_deg}
    assert (model.amplitude, model.lengthscale) == max(evidences, key=evidences.get)
    assert model.posterior.log_evidence == pytest.approx(max(evidences.values()), abs=1e-9)
    np.testing.assert_allclose(model.predict(engine.features(targets, U), targets), model.mean, atol=1e-9)


def test_the_model_learns_what_a_noiseless_rater_prefers(run, scene, ideal):
    sim, engine = run
    ids, targets, U, model = engine.model(history_of(sim))
    rater = SimulatedRater(scene, ideal, error_rate=0.0)
    loss = rater.losses([engine.space.decode(t, u) for t, u in zip(targets, U)])
    rank = lambda x: np.argsort(np.argsort(x))  # noqa: E731
    assert np.corrcoef(rank(model.mean), rank(-loss))[0, 1] > 0.7
    assert loss[assisted.pick(model)] <= np.percentile(loss, 10)
    mean, sd = model.relative(range(8))
    assert mean[:8].sum() == pytest.approx(0.0, abs=1e-9) and np.all(sd > 0)
    np.testing.assert_allclose(mean, model.mean - model.mean[:8].mean())
    cov = model.posterior.covariance(model.kernel(model.Z, model.Z))
    k = assisted.pick(model)  # var(f_k - mean of the first 8) from the full covariance
    w = -np.full(len(mean), 0.0)
    w[:8] -= 1 / 8
    w[k] += 1
    assert sd[k] == pytest.approx(math.sqrt(w @ cov @ w))


def test_breeding_keeps_the_model_best_as_elites_and_each_child_in_its_parents_frame(run, space):
    sim, engine = run
    ids, targets, U, model = engine.model(history_of(sim))
    cfg = IGAConfig(mutation_rate=0.2)  # more mutation, so both kinds of child appear

    def bred(seed, screen=False):
        return assisted.breed(targets, U, model, cfg, ACFG, np.random.default_rng(seed), space.repair_unit,
                              engine.features, n_targets=3, screen=screen)

    off = bred(0)
    assert off.targets.shape == (8, 1) and off.U.shape == (8, 16) and off.n_elites == 2
    np.testing.assert_array_equal(off.source[:2], np.argsort(-model.mean, kind="stable")[:2])
    np.testing.assert_array_equal(off.U[:2], U[off.source[:2]])
    children = 0
    for seed in range(20):
        off = bred(seed)
        for k in range(2, 8):
            p1, p2, p3 = off.parents[k]
            assert p1 in np.argsort(-model.mean, kind="stable")[:ACFG.pool]
            if np.count_nonzero(targets == targets[p1]) >= 3:
                assert targets[p2] == targets[p3] == targets[p1] and p1 not in (p2, p3)
            if not off.target_mutated[k]:
                assert off.targets[k] == targets[p1]
                children += 1
        assert np.all((off.U >= 0) & (off.U <= 1))
    assert children > 80
    a, b = bred(7, screen=True), bred(7, screen=True)
    assert a.U.tobytes() == b.U.tobytes() and a.targets.tobytes() == b.targets.tobytes()
    assert not np.array_equal(a.U, bred(7).U)  # screening chose other children than the first six


@pytest.mark.parametrize("screen", [False, True])
def test_an_assisted_child_is_always_repaired_into_the_genomes_bounds_and_order(run, space, screen):
    """Wide UNDX and heavy mutation send raw children far outside [0, 1] and out of order: every child
    bred (screened or not) is repaired, decodes into a genome the space accepts, and a repair that
    leaves genes outside [0, 1] is refused rather than bred."""
    from gazeiga.anim.genome import MAX, THRESHOLD, TIMES

    sim, engine = run
    ids, targets, U, model = engine.model(history_of(sim))
    cfg = IGAConfig(undx_alpha=3.0, undx_beta=3.0, mutation_rate=0.3)
    raw_outside = 0
    for seed in range(15):
        off = assisted.breed(targets, U, model, cfg, ACFG, np.random.default_rng(seed), space.repair_unit,
                             engine.features, n_targets=3, screen=screen)
        raw = assisted.breed(targets, U, model, cfg, ACFG, np.random.default_rng(seed), lambda x: np.clip(x, 0, 1),
                             engine.features, n_targets=3, screen=False)
        raw_outside += int(np.any(np.diff(raw.U[2:, TIMES], axis=1) < 0))
        kids = off.U[off.source < 0]
        assert np.all((kids >= 0) & (kids <= 1))
        assert np.all(np.diff(kids[:, TIMES], axis=1) >= 0) and np.all(kids[:, THRESHOLD] < kids[:, MAX])
        for t, u in zip(off.targets, off.U):
            space.validate(space.decode(t, u))
    assert raw_outside >= 10  # without the repair the times would be out of order
    with pytest.raises(ValueError, match="outside"):
        assisted.breed(targets, U, model, cfg, ACFG, np.random.default_rng(0), lambda x: x + 2.0,
                       engine.features, n_targets=3, screen=screen)


def test_screening_keeps_the_highest_expected_improvement(run, space):
    sim, engine = run
    _, _, _, model = engine.model(history_of(sim))
    rng = np.random.default_rng(2)
    targets, U = rng.integers(0, 3, 40), space.random_unit(40, rng)
    X = engine.features(targets, U)
    ei = assisted.expected_improvement(model, X, targets)
    keep = assisted.screen_candidates(model, X, targets, 6)
    assert len(keep) == 6 and np.all(np.diff(keep) > 0)
    assert ei[keep].min() >= np.delete(ei, keep).max()


def test_expected_improvement_is_the_normal_expectation(run, space):
    sim, engine = run
    _, _, _, model = engine.model(history_of(sim))
    rng = np.random.default_rng(3)
    targets, U = rng.integers(0, 3, 5), space.random_unit(5, rng)
    X = engine.features(targets, U)
    mean, sd = model.gain(X, targets, assisted.pick(model))
    draws = mean[:, None] + sd[:, None] * rng.standard_normal((5, 400000))
    monte_carlo = np.maximum(draws, 0.0).mean(axis=1)
    np.testing.assert_allclose(assisted.expected_improvement(model, X, targets), monte_carlo,
                               atol=4 * sd.max() / math.sqrt(400000) + 1e-12)


class CoinRater:
    """Votes at random: nothing in its votes is predictable."""

    def __init__(self, rater):
        self.rater = rater

    def compare(self, a, b, rng):
        return ("A-2", "B-2")[int(rng.random() < 0.5)]

    def loss(self, genome):
        return self.rater.loss(genome)


def test_consistency_tells_a_consistent_rater_from_a_coin(run, scene, space, ideal):
    sim, engine = run
    consistent = engine.consistency(history_of(sim))
    coin_engine = evolution.AssistedEngine(scene, space)
    coin = simulate(scene, CoinRater(SimulatedRater(scene, ideal)), IGAConfig(), 5, generations=4, engine=coin_engine)
    assert consistent >= ACFG.screen_consistency > coin_engine.consistency(history_of(coin))


def test_assisted_runs_are_deterministic_and_answer_a_shown_individual(run, scene, space, ideal):
    sim, engine = run
    again = simulate(scene, SimulatedRater(scene, ideal, error_rate=0.0), IGAConfig(), 5, generations=4,
                     engine=evolution.AssistedEngine(scene, space))
    for a, b in zip(sim.records, again.records):
        assert a.U.tobytes() == b.U.tobytes() and a.results == b.results and a.answer == b.answer
    shown = {int(i) for rec in sim.records for i in rec.ids}
    for rec in sim.records:
        assert rec.answer.id in shown and rec.answer.sd > 0
    # children keep their first parent's target; elites are earlier individuals (any generation)
    for rec in sim.records[1:]:
        for i, s in zip(rec.ids, rec.source):
            assert s < 0 or s == i
    paper = simulate(scene, SimulatedRater(scene, ideal, error_rate=0.0), IGAConfig(), 5, generations=4)
    assert not np.array_equal(paper.records[1].U, sim.records[1].U)


def test_a_config_without_screening_never_screens(run, scene, space, ideal):
    sim, _ = run
    engine = evolution.AssistedEngine(scene, space, dataclasses.replace(ACFG, screen_consistency=None))
    history = history_of(sim)
    a = engine.next_generation(IGAConfig(), 5, 4, history)
    ids, targets, U, model = engine.model(history)
    off = assisted.breed(targets, U, model, IGAConfig(), engine.acfg, evolution.rng_for(5, 4, "breed"),
                         space.repair_unit, engine.features, n_targets=3, screen=False)
    assert sorted(tuple(m.u) for m in a) == sorted(tuple(map(float, u)) for u in off.U)


def test_spread_order_pairs_no_two_near_identical_clips_in_round_one():
    """Four clips at two places (two copies each): round 1 pairs every copy with a clip of the other
    place, never with its twin; the order is a permutation and replays."""
    Z = np.array([[0.0, 0.0], [0.0, 0.1], [5.0, 0.0], [5.0, 0.1], [0.1, 0.0], [5.1, 0.0], [0.0, 0.2], [5.0, 0.2]])
    order = assisted.spread_order(Z)
    assert sorted(order.tolist()) == list(range(8))
    pairs = order.reshape(4, 2)
    assert all(abs(Z[a, 0] - Z[b, 0]) >= 4.9 for a, b in pairs)
    np.testing.assert_array_equal(assisted.spread_order(Z), order)
    np.testing.assert_array_equal(assisted.spread_order(np.zeros((16, 2))), np.arange(16))  # too many to search


def test_ordinal_votes_fit_the_threshold_by_evidence_too(run):
    """With `thresholds`, every (amplitude, lengthscale, threshold) is fit on ordinal votes and the
    point of highest evidence is kept."""
    sim, engine = run
    ids, targets, U, _ = engine.model(history_of(sim))
    row = {i: k for k, i in enumerate(ids)}
    results = [r for rec in sim.records for r in rec.results]
    winners, losers = [row[r.winner] for r in results], [row[r.loser] for r in results]
    clearly = [r.clearly for r in results]
    acfg = dataclasses.replace(ACFG, thresholds=(1.0, 3.0), amplitudes=(1.0, 4.0))
    X = engine.features(targets, U)
    model = assisted.fit_model(X, targets, winners, losers, clearly, acfg, 3)
    d2 = ((model.Z[:, None] - model.Z[None]) ** 2).sum(-1)
    evidences = [preference.fit(preference.se_kernel(d2, a, ell), winners, losers, clearly=clearly,
                                threshold=tau).log_evidence
                 for a in acfg.amplitudes for ell in acfg.lengthscales_deg for tau in acfg.thresholds]
    assert model.posterior.log_evidence == pytest.approx(max(evidences), abs=1e-9)
    plain = assisted.fit_model(X, targets, winners, losers, clearly, dataclasses.replace(acfg, thresholds=()), 3)
    assert not np.allclose(plain.mean, model.mean)


def test_summary_features_follow_the_curves_and_the_pick_can_be_wary_of_uncertainty(run, scene, space):
    from gazeiga.ga.rater import look_terms

    sim, engine = run
    rng = np.random.default_rng(4)
    targets, U = np.array([0, 1, 2]), space.random_unit(3, rng)
    plain = assisted.Features(scene, space, 10)(targets, U)
    both = assisted.Features(scene, space, 10, summary_weight=2.0)(targets, U)
    np.testing.assert_array_equal(both[:, :plain.shape[1]], plain)
    angles = np.array([animate(scene, space.decode(t, u), 10).angles_deg for t, u in zip(targets, U)])
    terms = look_terms(angles, engine.features.base.times)
    np.testing.assert_allclose(both[:, plain.shape[1]:], np.stack(
        [2.0 * assisted.SUMMARY_SCALES[k] * terms[k] for k in assisted.SUMMARY_SCALES], axis=1), atol=1e-9)
    _, _, _, model = engine.model(history_of(sim))
    assert assisted.pick(model, 0.0) == int(np.argmax(model.mean))
    mean, sd = model.relative(np.arange(len(model.mean)))
    assert assisted.pick(model, 1.5) == int(np.argmax(mean - 1.5 * sd))


def test_thompson_screening_shows_each_candidate_as_often_as_it_may_be_best(run, space):
    """One joint posterior draw a call: k ascending rows, the same for the same stream; over many
    draws a candidate of higher posterior mean is kept more often, and a sure loser almost never."""
    sim, engine = run
    _, _, _, model = engine.model(history_of(sim))
    rng = np.random.default_rng(5)
    targets, U = rng.integers(0, 3, 20), space.random_unit(20, rng)
    X = engine.features(targets, U)
    keep = assisted.thompson_candidates(model, X, targets, 6, np.random.default_rng(1))
    assert len(keep) == 6 and np.all(np.diff(keep) > 0)
    np.testing.assert_array_equal(assisted.thompson_candidates(model, X, targets, 6, np.random.default_rng(1)), keep)
    counts = np.zeros(20)
    for seed in range(300):
        counts[assisted.thompson_candidates(model, X, targets, 6, np.random.default_rng(seed))] += 1
    mean = model.predict(X, targets)
    rank = lambda x: np.argsort(np.argsort(x))  # noqa: E731
    assert np.corrcoef(rank(counts), rank(mean))[0, 1] > 0.6
    assert counts[np.argmax(mean)] > counts[np.argmin(mean)]


def test_the_model_s_belief_about_a_match_and_a_run_deciding_by_it_replays(run, scene, space, ideal):
    """`match_belief`: the model's mean and sd of f(a) - f(b) and the stakes (the chance that a or b is
    the best), a function of the history and the generation's "stakes" stream alone (a new process, as a
    resumed run is, believes the same); a simulated run whose quorum decides by it replays bit for bit."""
    from gazeiga.ga.quorum import Quorum
    from gazeiga.seeding import rng_for

    sim, engine = run
    history = history_of(sim)[:2]
    members = history_of(sim)[2].members
    assert engine.match_belief([], members, rng_for(5, 0, "stakes")) is None
    assert evolution.PaperEngine(space).match_belief(history, members, rng_for(5, 2, "stakes")) is None
    belief = engine.match_belief(history, members, rng_for(5, 2, "stakes"))
    fresh = evolution.AssistedEngine(scene, space).match_belief(history, members, rng_for(5, 2, "stakes"))
    ids = [m.id for m in members]
    pairs = [(a, b) for a in ids for b in ids if a != b]
    assert [belief(a, b) for a, b in pairs] == [fresh(a, b) for a, b in pairs]
    prior = engine.match_prior(history, members)
    for a, b in pairs:
        got = belief(a, b)
        assert got.mean == pytest.approx(prior(a, b)) and got.sd > 0 and 0 <= got.stakes <= 1
        assert got == dataclasses.replace(belief(b, a), mean=-belief(b, a).mean)   # the same pair, seen from B
    assert sum(belief(ids[k], ids[k + 1]).stakes for k in range(0, len(ids), 2)) <= 1 + 1e-12   # disjoint pairs

    rule = Quorum(None, doubt=0.1, stakes=0.5)
    noisy = SimulatedRater(scene, ideal, error_rate=0.2)
    sims = [simulate(scene, noisy, IGAConfig(), 5, generations=4, engine=evolution.AssistedEngine(scene, space),
                     raters=rule) for _ in range(2)]
    for a, b in zip(*(s.records for s in sims)):
        assert a.U.tobytes() == b.U.tobytes() and a.votes == b.votes and a.results == b.results and a.answer == b.answer
    default = simulate(scene, noisy, IGAConfig(), 5, generations=4, engine=evolution.AssistedEngine(scene, space),
                       raters=Quorum(None))
    assert [r.votes for r in default.records[:1]] == [r.votes for r in sims[0].records[:1]]  # generation 1: no belief
    assert [r.votes for r in default.records] != [r.votes for r in sims[0].records]
