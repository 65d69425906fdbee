"""gazeiga.ga.rater and gazeiga.ga.simulate: exact checks of the pure parts, fixed-seed statistical checks of the
noisy rater, and whole simulated runs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import with_genes
from gazeiga.errors import GenomeError
from gazeiga.ga import evolution, operators
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.rater import (
    CLEAR_GAP_DEG,
    REFERENCE_GAP_DEG,
    TERM_WEIGHTS,
    SimulatedRater,
    answer,
    curve_distance,
    error_probability,
    logistic_scale,
    look_terms,
    random_ideal,
)
from gazeiga.ga.simulate import simulate
from gazeiga.ga.space import GenomeSpace
from gazeiga.ga.tournament import Match
from gazeiga.ga.votes import vote_result
from gazeiga.seeding import rng_for

FPS = 10


def binomial_ok(hits: int, n: int, p: float, sigmas: float = 4.0) -> bool:
    return abs(hits / n - p) <= sigmas * math.sqrt(p * (1 - p) / n)


@pytest.fixture(scope="module")
def randoms(space):
    """12 random valid genomes, 4 per target (fixed seed)."""
    rng = np.random.default_rng(7)
    return [space.decode(k % space.n_targets, u) for k, u in enumerate(space.random_unit(12, rng))]


@pytest.fixture(scope="module")
def ideal(scene):
    return random_ideal(scene, scene.target_index("car"), np.random.default_rng(3)).genome


# ------------------------------------------------------------------------------------- curve distance

def test_curve_distance_is_zero_for_identical_genomes_and_symmetric(scene, demo_genome, randoms):
    rater = SimulatedRater(scene, demo_genome, fps=FPS)
    curves = [rater.curves(g) for g in [demo_genome, *randoms[:5]]]
    assert curve_distance(curves[0], rater.curves(demo_genome)) == 0.0
    for a in curves:
        assert curve_distance(a, a) == 0.0
        for b in curves:
            assert curve_distance(a, b) == pytest.approx(curve_distance(b, a), rel=1e-12, abs=1e-12)
    assert all(curve_distance(curves[0], c) > 0 for c in curves[1:])


def test_curve_distance_is_the_weighted_rms_of_the_angles(scene, demo_genome):
    rater = SimulatedRater(scene, demo_genome, fps=FPS)
    a = rater.curves(demo_genome)
    shifted = dataclasses.replace(a, angles_deg=a.angles_deg + np.array([1.0, 2.0, 0.0, 0.0])[None, :, None])
    # weights chest 1, head 2, eyes 1 + 1 (normalised by 5): sqrt((1 * 1 + 2 * 4) / 5)
    assert curve_distance(a, shifted) == pytest.approx(math.sqrt(9 / 5))
    assert curve_distance(a, shifted, {"chest": 1, "head": 0, "eye_l": 0, "eye_r": 0}) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        curve_distance(a, dataclasses.replace(a, angles_deg=a.angles_deg[:-1]))


def test_loss_adds_the_wrong_target_penalty_and_is_cached(scene, demo_genome):
    rater = SimulatedRater(scene, demo_genome, fps=FPS, wrong_target_penalty_deg=10.0)
    assert rater.loss(demo_genome) == 0.0 and rater.utility(demo_genome) == 0.0
    other = with_genes(demo_genome, target="pedestrian", offset=(0.0, 1.5, 0.0))
    distance = curve_distance(rater.curves(other), rater.curves(demo_genome))
    assert rater.loss(other) == pytest.approx(distance + 10.0)
    before = rater.animations
    for _ in range(5):
        rater.loss(other)
        rater.compare(other, demo_genome, np.random.default_rng(0))
    assert rater.animations == before  # served from the content-hash cache


# ------------------------------------------------------------------------------------- the "terms" model

def test_look_terms_read_timing_turn_share_and_chest_off_the_curves():
    times = np.arange(60) / 10.0
    angles = np.zeros((2, 60, 4, 2))
    ramp = np.clip(np.minimum(times - 1.0, 3.0 - times), 0.0, 1.0)  # up on [1, 2], down on [2, 3]
    angles[0, :, 1, 0] = 30.0 * ramp                 # head yaw, peak 30
    angles[0, :, 2, 1] = angles[0, :, 3, 1] = 10.0 * ramp  # both eyes' pitch, peak 10
    angles[0, :, 0, 0] = -4.0 * ramp                 # chest
    angles[1, :, 1, 0] = 0.5 * ramp                  # clip 1: a turn nobody sees
    terms = look_terms(angles, times)
    # the head + eye turn (30 + 10) ramp crosses half its peak at t = 1.5 and t = 2.5
    assert terms["onset_s"][0] == pytest.approx(1.5) and terms["offset_s"][0] == pytest.approx(2.5)
    assert terms["turn_deg"][0] == pytest.approx(40.0) and terms["head_share"][0] == pytest.approx(0.75)
    assert terms["chest_deg"][0] == pytest.approx(4.0)
    assert terms["onset_s"][1] == terms["offset_s"][1] == times[-1]  # invisible: no gaze at all


def test_terms_loss_adds_weighted_term_differences_and_the_target_penalty(scene, demo_genome, randoms):
    rater = SimulatedRater(scene, demo_genome, fps=FPS, model="terms")
    assert rater.loss(demo_genome) == 0.0
    times = rater.curves(demo_genome).times
    ideal = look_terms(rater.curves(demo_genome).angles_deg[None], times)
    for g in randoms[:6]:
        terms = look_terms(rater.curves(g).angles_deg[None], times)
        expected = sum(w * abs(terms[k][0] - ideal[k][0]) for k, w in TERM_WEIGHTS.items())
        expected += 10.0 if g.targets != demo_genome.targets else 0.0
        assert rater.loss(g) == pytest.approx(expected)
    curves = SimulatedRater(scene, demo_genome, fps=FPS)
    assert [rater.loss(g) for g in randoms] != pytest.approx([curves.loss(g) for g in randoms])
    with pytest.raises(ValueError):
        SimulatedRater(scene, demo_genome, model="taste")


def test_losses_of_a_batch_equal_one_at_a_time(scene, ideal, randoms):
    for model in ("curves", "terms"):
        batch = SimulatedRater(scene, ideal, fps=FPS, model=model)
        single = SimulatedRater(scene, ideal, fps=FPS, model=model)
        np.testing.assert_allclose(batch.losses(randoms), [single.loss(g) for g in randoms], rtol=1e-12)
        assert batch.animations == len(randoms)


# ------------------------------------------------------------------------------------- noise model

def test_logistic_scale_matches_the_stated_error_rate():
    s = logistic_scale(0.2, 5.0)
    assert s == pytest.approx(5.0 / math.log(4.0))
    assert error_probability(5.0, s) == pytest.approx(0.2)
    assert error_probability(-5.0, s) == pytest.approx(0.2)
    assert error_probability(0.0, s) == 0.5
    assert error_probability(10.0, s) < 0.2 < error_probability(2.0, s) < 0.5
    assert logistic_scale(0.0, 5.0) == 0.0 and error_probability(0.1, 0.0) == 0.0
    for bad in (-0.1, 0.5, 0.7):
        with pytest.raises(ValueError):
            logistic_scale(bad, 5.0)
    with pytest.raises(ValueError):
        logistic_scale(0.2, 0.0)


@pytest.mark.parametrize("error_rate", [0.05, 0.2, 0.35])
def test_error_rate_calibration_holds_empirically_at_the_reference_gap(error_rate):
    s = logistic_scale(error_rate, REFERENCE_GAP_DEG)
    rng = np.random.default_rng(11)
    n = 20000
    worse, better = 3.0 + REFERENCE_GAP_DEG, 3.0  # losses exactly the reference gap apart, either side
    wrong = sum(answer(worse, better, s, CLEAR_GAP_DEG, rng).startswith("A") for _ in range(n // 2))
    wrong += sum(answer(better, worse, s, CLEAR_GAP_DEG, rng).startswith("B") for _ in range(n // 2))
    assert binomial_ok(wrong, n, error_rate)


def test_error_probability_holds_at_other_gaps():
    s = logistic_scale(0.2, REFERENCE_GAP_DEG)
    rng = np.random.default_rng(12)
    for gap in (0.0, 1.0, 12.0):
        n = 10000
        wrong = sum(answer(gap, 0.0, s, CLEAR_GAP_DEG, rng).startswith("A") for _ in range(n))
        assert binomial_ok(wrong, n, error_probability(gap, s))


def test_calibration_holds_for_real_clips(scene, ideal, randoms):
    probe = SimulatedRater(scene, ideal, fps=FPS)
    a, b = randoms[1], randoms[4]  # two car genomes
    gap = abs(probe.loss(a) - probe.loss(b))
    assert gap > 0.5
    rater = SimulatedRater(scene, ideal, fps=FPS, error_rate=0.25, reference_gap_deg=gap)
    worse = a if rater.loss(a) > rater.loss(b) else b
    rng = rng_for(5, 0, "rater")
    n = 8000
    picked_worse = 0
    for k in range(n):
        left, right = (a, b) if k % 2 else (b, a)
        vote = rater.compare(left, right, rng)
        picked_worse += (left if vote.startswith("A") else right) == worse
    assert binomial_ok(picked_worse, n, 0.25)


def test_clearly_answers_appear_for_large_gaps_only():
    rng = np.random.default_rng(13)
    # Noiseless: "clearly" exactly from clear_gap_deg on, always for the better clip.
    for gap in (0.0, 0.5, 5.0, CLEAR_GAP_DEG - 1e-9):
        assert answer(gap, 0.0, 0.0, CLEAR_GAP_DEG, rng) in ("B-2", "A-2")
    for gap in (CLEAR_GAP_DEG, 15.0, 40.0):
        assert answer(gap, 0.0, 0.0, CLEAR_GAP_DEG, rng) == "B-1"
        assert answer(0.0, gap, 0.0, CLEAR_GAP_DEG, rng) == "A-1"
    # Realistic noise: rare for small gaps, the rule for large ones, and (almost) never for the worse clip.
    s = logistic_scale(0.2, REFERENCE_GAP_DEG)
    n = 4000
    rate = {}
    for gap in (0.0, 2.0, 5.0, 10.0, 20.0, 30.0):
        votes = [answer(gap, 0.0, s, CLEAR_GAP_DEG, rng) for _ in range(n)]
        rate[gap] = sum(v.endswith("-1") for v in votes) / n
        if gap >= 20.0:
            assert votes.count("A-1") / n < 0.001
    assert rate[0.0] < 0.15 and rate[2.0] < 0.25 and rate[20.0] > 0.9 and rate[30.0] > 0.99
    assert list(rate.values()) == sorted(rate.values())


def test_the_ideal_beats_a_random_genome_with_high_probability(scene, ideal, space):
    genomes = [space.decode(k % space.n_targets, u)
               for k, u in enumerate(space.random_unit(60, np.random.default_rng(21)))]
    noiseless = SimulatedRater(scene, ideal, fps=FPS, error_rate=0.0)
    assert all(noiseless.compare(ideal, g, np.random.default_rng(0)) in ("A-1", "A-2") for g in genomes)
    rater = SimulatedRater(scene, ideal, fps=FPS)  # realistic noise
    rng = np.random.default_rng(22)
    wins = sum(rater.compare(ideal, g, rng).startswith("A") + rater.compare(g, ideal, rng).startswith("B")
               for g in genomes)
    expected = np.mean([1 - rater.error_probability(rater.loss(g)) for g in genomes])
    assert wins / 120 > 0.85 and expected > 0.85
    assert binomial_ok(wins, 120, expected)


def test_rater_rejects_bad_settings(scene, demo_genome):
    with pytest.raises(ValueError):
        SimulatedRater(scene, demo_genome, error_rate=0.5)
    with pytest.raises(ValueError):
        SimulatedRater(scene, demo_genome, wrong_target_penalty_deg=-1.0)
    with pytest.raises(GenomeError):
        SimulatedRater(scene, with_genes(demo_genome, t_in=0.5))  # times out of order


def test_random_ideal_is_valid_and_visible(scene, space):
    for target in range(space.n_targets):
        draw = random_ideal(scene, target, np.random.default_rng(target))
        space.validate(draw.genome)
        assert draw.genome.targets == (space.target_names[target],)
        rater = SimulatedRater(scene, draw.genome, fps=FPS)
        assert np.abs(rater.curves(draw.genome).angles_deg[:, 1:]).max() >= 5.0


# ------------------------------------------------------------------------------------- simulate

def test_vote_result_follows_the_ballot_rule():
    m = Match(1, 1, 4, 7)
    assert (vote_result(m, "A-1").winner, vote_result(m, "A-1").clearly) == (4, True)
    assert (vote_result(m, "A-2").winner, vote_result(m, "A-2").clearly) == (4, False)
    assert (vote_result(m, "B-2").winner, vote_result(m, "B-2").clearly) == (7, False)
    assert (vote_result(m, "B-1").loser, vote_result(m, "B-1").clearly) == (4, True)


def test_simulate_is_deterministic_per_seed(scene, ideal):
    rater = SimulatedRater(scene, ideal, fps=FPS)
    cfg = IGAConfig()
    a, b = simulate(scene, rater, cfg, 42, generations=3), simulate(scene, rater, cfg, 42, generations=3)
    fresh = simulate(scene, SimulatedRater(scene, ideal, fps=FPS), cfg, 42, generations=3)
    for x, y in [(a, b), (a, fresh)]:
        for ra, rb in zip(x.records, y.records):
            assert np.array_equal(ra.targets, rb.targets) and np.array_equal(ra.U, rb.U)
            assert ra.votes == rb.votes and ra.results == rb.results
            assert np.array_equal(ra.fitness, rb.fitness) and np.array_equal(ra.loss_deg, rb.loss_deg)
    other = simulate(scene, rater, cfg, 43, generations=3)
    assert not np.array_equal(a.records[0].U, other.records[0].U)


@pytest.mark.parametrize("engine,raters", [("paper", 1), ("assisted", 1), ("paper", 2), ("assisted", 2),
                                           ("paper", "auto"), ("assisted", "auto")])
def test_simulate_makes_the_same_decisions_as_the_run_pipeline(tmp_path, scene, ideal, space, engine, raters):
    """A real run directory fed the simulated rater's votes as ballots breeds the same generations; with
    two raters a match, their split votes are tie-broken alike and the assisted model sees every vote
    (the raters' votes go in in the other order than the simulation cast them); with an auto quorum the
    run asks for another vote of exactly the matches the simulation gave one more (and the run is
    reopened from its journal after every vote: resuming decides as an uninterrupted run)."""
    from conftest import CROSSING
    from gazeiga.ga.quorum import Quorum
    from gazeiga.review.advance import advance
    from gazeiga.review.create import RunOptions, create_run
    from gazeiga.review.run import Run

    rater = SimulatedRater(scene, ideal, fps=FPS)
    cfg = IGAConfig(generations=3)
    quorum = Quorum.parse(raters)
    sim = simulate(scene, rater, cfg, 9, engine=evolution.engine_for(engine, scene, space), raters=quorum)
    if raters != "auto":
        assert all(len(r.votes) == raters * len(r.results) for r in sim.records)
    else:
        assert len(sim.records) * 7 < sim.votes < len(sim.records) * 7 * 3  # some matches took more than one
    run = create_run(tmp_path / "run", CROSSING, RunOptions(seed=9, engine=engine, quorum=raters,
                                                            ga=IGAConfig(generations=3)))
    for rec in sim.records:
        votes = iter(rec.votes)
        while True:
            run = Run(run.dir)
            if run.state.finished or run.state.current.number != rec.generation:
                break
            for m in sorted(run.state.open_round.matches):
                if raters == "auto":
                    k = 0
                    while m in Run(run.dir).missing_quorum():
                        k += 1
                        Run(run.dir).desk.record_vote(f"sim-{k}", m, next(votes))
                    continue
                for k, vote in reversed(list(enumerate([next(votes) for _ in range(raters)]))):
                    run.desk.record_vote(f"sim-{k + 1}", m, vote)
            advance(run, render_missing=False)
        assert next(votes, None) is None  # the run asked for every vote the simulation cast, and no more
        gen = Run(run.dir).state.generations[rec.generation]
        assert list(gen.individuals) == rec.ids.tolist()
        assert np.array_equal([i.u for i in gen.individuals.values()], rec.U)
        assert Run(run.dir).fitness(rec.generation) == dict(zip(rec.ids.tolist(), rec.fitness.tolist()))
    assert Run(run.dir).state.finished and sim.comparisons == 21
    if raters == 2:  # a split vote happened, and was decided by the same tiebreak draw in both
        assert any(o.tie_broken for g in Run(run.dir).state.generations for r in g.rounds for o in r.outcomes.values())
    assert Run(run.dir).best() == (2, sim.records[-1].answer.id)  # the same answer
    if engine == "paper":
        elites = sim.records[1].source[sim.records[1].source >= 0]
        assert sim.records[0].ids[sim.records[0].champion] in elites  # the champion survives as an elite


def test_zero_noise_runs_improve_on_generation_zero_in_most_seeds(scene, space):
    cfg = IGAConfig()
    improved_champion = improved_best = 0
    seeds = range(12)
    for seed in seeds:
        ideal = random_ideal(scene, seed % space.n_targets, np.random.default_rng(100 + seed)).genome
        rater = SimulatedRater(scene, ideal, fps=FPS, error_rate=0.0)
        sim = simulate(scene, rater, cfg, seed, generations=5)
        for rec in sim.records:  # a noiseless tournament crowns the truly best individual
            assert rec.loss_deg[rec.champion] == rec.loss_deg.min()
        assert np.all(np.diff(sim.champion_loss_deg) <= 0)  # the champion is an elite: never worse
        improved_champion += sim.champion_loss_deg[-1] < sim.champion_loss_deg[0]
        improved_best += sim.best_true_loss_deg[-1] < sim.records[0].loss_deg.min()
    assert improved_champion >= 10 and improved_best >= 10


def test_simulate_takes_an_engine_variant_for_the_target_rule(scene, ideal):
    rater = SimulatedRater(scene, ideal, fps=FPS)
    calls = []

    def recording_rule(pool, parents, rng):
        calls.append(len(pool.targets))
        return operators.FitnessShare()(pool, parents, rng)

    def first_target(pool, parents, rng):
        return np.zeros((len(parents), 1), dtype=np.int64)   # (k, K): one shift

    space = GenomeSpace.from_scene(scene)
    plain = simulate(scene, rater, IGAConfig(), 4, generations=3)
    wrapped = simulate(scene, rater, IGAConfig(), 4, generations=3, engine=evolution.PaperEngine(space, recording_rule))
    assert calls == [8, 8]
    assert all(np.array_equal(a.U, b.U) for a, b in zip(plain.records, wrapped.records))
    cfg = IGAConfig(mutation_rate=0.0)
    other = simulate(scene, rater, cfg, 4, generations=3, engine=evolution.PaperEngine(space, first_target))
    assert all(np.all(r.targets[r.source < 0] == 0) for r in other.records[1:])
