"""gazeiga.ga.operators: exact checks for the pure functions, fixed-seed statistical checks for the random ones."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gazeiga.ga import operators as iga
from gazeiga.ga.config import IGAConfig
from gazeiga.seeding import rng_for

# Layout of u used by the test repair (the genome module owns the real one).
TIMES = slice(3, 7)   # t_start, t_in, t_out, t_end
TA = slice(10, 13)    # thresholds eye, head, chest
MA = slice(13, 16)    # maxima eye, head, chest


def repair(U: np.ndarray) -> np.ndarray:
    """Simple valid-set projection: clip to [0, 1], order the four times, make TA < MA."""
    U = np.clip(np.asarray(U, dtype=float), 0.0, 1.0).copy()
    U[:, TIMES] = np.sort(U[:, TIMES], axis=1)
    lo, hi = np.minimum(U[:, TA], U[:, MA]), np.maximum(U[:, TA], U[:, MA])
    tie = hi - lo < 1e-3
    hi = np.where(tie & (lo <= 0.5), lo + 1e-3, hi)
    lo = np.where(tie & (lo > 0.5), hi - 1e-3, lo)
    U[:, TA], U[:, MA] = lo, hi
    return U


def assert_valid(U: np.ndarray) -> None:
    assert U.shape[1] == 16
    assert np.all((U >= 0) & (U <= 1))
    assert np.all(np.diff(U[:, TIMES], axis=1) >= 0)
    assert np.all(U[:, TA] < U[:, MA])


def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


# ------------------------------------------------------------------------------------- selection

def test_rank_probabilities_exact_with_ties():
    f = np.array([10, 7, 7, 4, 4, 4, 1, 7])
    ranks = np.array([7, 5, 5, 2, 2, 2, 0, 5])          # ties share the average rank
    p = iga.rank_probabilities(f, 1.8)
    np.testing.assert_allclose(p, (0.2 + 1.6 * ranks / 7) / 8)
    assert p.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(iga.rank_probabilities(f, 1.0), np.full(8, 1 / 8))
    assert iga.rank_probabilities(f, 2.0)[6] == 0.0
    np.testing.assert_allclose(iga.rank_probabilities(np.full(5, 3.0)), np.full(5, 0.2))
    assert iga.rank_probabilities(np.array([4.0])).tolist() == [1.0]


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(1, 20), min_size=1, max_size=16), st.floats(1.0, 2.0))
def test_rank_probabilities_properties(values, s):
    f = np.array(values, dtype=float)
    p = iga.rank_probabilities(f, s)
    assert p.sum() == pytest.approx(1.0) and np.all(p >= 0)
    order = np.argsort(f)
    assert np.all(np.diff(p[order]) >= -1e-15)            # monotone in fitness
    for v in set(values):
        assert np.ptp(p[f == v]) < 1e-15                    # ties equal


def test_the_first_parent_follows_rank_probabilities():
    f = np.array([10, 7, 7, 4, 4, 4, 1, 7])
    idx = iga.select_triplets(f, 20000, rng(11))[:, 0]
    obs = np.bincount(idx, minlength=8)
    exp = 20000 * iga.rank_probabilities(f)
    assert ((obs - exp) ** 2 / exp).sum() < 24.322          # chi-square 99.9%, 7 dof


def test_elite_indices_ties_by_row():
    assert iga.elite_indices(np.array([10, 7, 7, 4, 4, 4, 1, 7]), 3).tolist() == [0, 1, 2]
    assert iga.elite_indices(np.array([5, 9, 9, 1]), 2).tolist() == [1, 2]
    assert iga.elite_indices(np.array([5, 9, 9, 1]), 0).tolist() == []
    with pytest.raises(ValueError):
        iga.elite_indices(np.array([1, 2]), 3)


# ------------------------------------------------------------------------------------------ UNDX

N_CHILD = 20000


def complement_basis(d: np.ndarray) -> np.ndarray:
    """(n-1, n) orthonormal rows spanning the complement of d (built independently of iga)."""
    n = d.size
    q, _ = np.linalg.qr(np.column_stack([d, rng(99).normal(size=(n, n - 1))]))
    return q[:, 1:].T


@pytest.fixture(scope="module")
def undx_case():
    r = rng(2024)
    p1, p2, p3 = r.random(16), r.random(16), r.random(16)
    children = iga.undx(p1, p2, p3, rng(7), size=N_CHILD)
    d = p2 - p1
    e0 = d / np.linalg.norm(d)
    v = p3 - p1
    D = np.linalg.norm(v - (v @ e0) * e0)
    return p1, p2, p3, children, d, e0, D


def test_undx_mean_is_midpoint(undx_case):
    p1, p2, _, children, d, e0, D = undx_case
    m = (p1 + p2) / 2
    s_perp = 0.35 * D / 4
    comp_std = np.sqrt((0.5 * np.linalg.norm(d) * e0) ** 2 + s_perp ** 2 * (1 - e0 ** 2))
    assert children.shape == (N_CHILD, 16)
    assert np.all(np.abs(children.mean(axis=0) - m) < 4.5 * comp_std / np.sqrt(N_CHILD))


def test_undx_spread_along_d_is_alpha_times_length(undx_case):
    p1, p2, _, children, d, e0, _ = undx_case
    along = (children - (p1 + p2) / 2) @ e0
    std = along.std()
    assert std == pytest.approx(0.5 * np.linalg.norm(d), rel=0.03)
    # the variance-as-std mistake (xi ~ N(0, 0.25)) would give 0.25 |d|: far outside the tolerance
    assert abs(std - 0.25 * np.linalg.norm(d)) > 0.2 * np.linalg.norm(d)


def test_undx_spread_in_complement_is_beta_D_over_sqrt_n(undx_case):
    p1, p2, _, children, d, _, D = undx_case
    proj = (children - (p1 + p2) / 2) @ complement_basis(d).T          # (N, 15)
    stds = proj.std(axis=0)
    expected = 0.35 * D / np.sqrt(16)
    np.testing.assert_allclose(stds, expected, rtol=0.03)
    np.testing.assert_allclose(proj.mean(axis=0), 0.0, atol=4.5 * expected / np.sqrt(N_CHILD))
    assert np.all(np.abs(stds - 0.35 ** 2 / 16 * D) > 0.5 * expected)  # mistake: 0.1225/n as std
    # no correlation between the d direction and its complement
    along = (children - (p1 + p2) / 2) @ (d / np.linalg.norm(d))
    corr = np.corrcoef(np.column_stack([along, proj]).T)[0, 1:]
    assert np.all(np.abs(corr) < 0.04)


def test_undx_n_equals_1():
    p1, p2, p3 = np.array([0.2]), np.array([0.6]), np.array([0.9])
    c = iga.undx(p1, p2, p3, rng(1), size=N_CHILD)
    assert c.shape == (N_CHILD, 1) and np.all(np.isfinite(c))
    xi = (c[:, 0] - 0.4) / 0.4
    assert xi.std() == pytest.approx(0.5, rel=0.03)
    assert abs(xi.mean()) < 4 * 0.5 / np.sqrt(N_CHILD)
    assert iga.undx(p1, p2, p3, rng(1)).shape == (1,)


def test_undx_equal_parents_is_finite_and_isotropic():
    p = np.full(16, 0.5)
    p3 = p.copy()
    p3[0] += 0.4                                         # D = 0.4 from p1 along all directions
    c = iga.undx(p, p.copy(), p3, rng(5), size=N_CHILD)
    assert np.all(np.isfinite(c))
    np.testing.assert_allclose(c.std(axis=0), 0.35 * 0.4 / 4, rtol=0.04)
    c1 = iga.undx(np.array([0.3]), np.array([0.3]), np.array([0.5]), rng(5), size=N_CHILD)
    assert np.all(np.isfinite(c1)) and c1.std() == pytest.approx(0.35 * 0.2, rel=0.03)
    assert np.array_equal(iga.undx(p, p, p, rng(0)), p)     # all three equal: the child is p


def test_undx_batch_and_determinism():
    r = rng(3)
    P1, P2, P3 = r.random((5, 16)), r.random((5, 16)), r.random((5, 16))
    a = iga.undx(P1, P2, P3, rng(8))
    b = iga.undx(P1, P2, P3, rng(8))
    assert a.shape == (5, 16) and a.tobytes() == b.tobytes()
    assert not np.array_equal(a, iga.undx(P1, P2, P3, rng(9)))


# --------------------------------------------------------------------------------------- targets

def test_target_probabilities_exact():
    f = np.array([10, 7, 7, 4, 4, 4, 1, 7])
    t = np.array([0, 1, 2, 3, 0, 1, 2, 3])
    # g_j = sum of the fitness with target j: [10+4, 7+4, 7+1, 4+7] = [14, 11, 8, 11], sum 44
    np.testing.assert_allclose(iga.target_probabilities(t, f, 4), np.array([14, 11, 8, 11]) / 44)


def test_target_probabilities_follow_the_sum_not_the_mean():
    """Two individuals of fitness 5 on target 0 weigh as much as one of fitness 10 on target 1; with
    the mean reading target 1 would be drawn twice as often."""
    p = iga.target_probabilities(np.array([0, 0, 1]), np.array([5, 5, 10]), 2)
    np.testing.assert_allclose(p, [0.5, 0.5])
    p = iga.target_probabilities(np.array([0, 0, 0, 1]), np.array([4, 4, 4, 4]), 2)
    np.testing.assert_allclose(p, [0.75, 0.25])  # equal fitness: drawn as often as it is held


def test_target_draw_chi_square():
    f = np.array([10, 7, 7, 4, 4, 4, 1, 7])
    t = np.array([0, 1, 2, 3, 0, 1, 2, 3])
    p = iga.target_probabilities(t, f, 4)
    n = 20000
    obs = np.bincount(iga.draw_targets(p, n, rng(42)), minlength=4)
    crit = 16.266                                         # chi-square 99.9% quantile, 3 dof
    assert ((obs - n * p) ** 2 / (n * p)).sum() < crit
    uniform = np.full(4, n / 4)
    assert ((obs - uniform) ** 2 / uniform).sum() > crit  # the test can tell p from uniform


def test_extinct_target_has_probability_zero():
    p = iga.target_probabilities(np.array([0, 1, 1, 0]), np.array([10, 7, 4, 7]), 3)
    assert p[2] == 0.0 and p.sum() == pytest.approx(1.0)
    assert np.all(iga.draw_targets(p, 5000, rng(0)) != 2)
    with pytest.raises(ValueError):
        iga.target_probabilities(np.array([0, 3]), np.array([1, 1]), 3)
    with pytest.raises(ValueError):
        iga.target_probabilities(np.array([0, 1]), np.array([0, 0]), 3)


def test_mutation_brings_extinct_target_back():
    rate, n = 1 / 16, 30000
    t, redrawn = iga.mutate_targets(np.zeros(n, dtype=int), 3, rate, rng(4))
    assert np.all(redrawn[t != 0])
    frac = np.mean(t == 2)
    assert frac == pytest.approx(rate / 3, abs=4 * np.sqrt(rate / 3 / n))
    assert np.mean(t != 0) == pytest.approx(2 * rate / 3, abs=4 * np.sqrt(2 * rate / 3 / n))
    # through breed: target 2 has no individual, yet comes back at about rate / 3 per child
    cfg = IGAConfig()
    U = repair(rng(0).random((8, 16)))
    targets = np.array([0, 1, 0, 1, 0, 1, 0, 1])
    fitness = np.array([10, 7, 7, 4, 9, 8, 8, 7])
    back = children = 0
    for seed in range(600):
        off = iga.breed_by_fitness(targets, U, fitness, cfg, rng_for(seed, 1, "breed"), repair, n_targets=3)
        kids = off.targets[off.source < 0]
        back += np.sum(kids == 2)
        children += kids.size
        assert np.all(off.target_mutated[off.targets == 2])
    expected = children * rate / 3
    assert abs(back - expected) < 4 * np.sqrt(expected)


# -------------------------------------------------------------------------------------- mutation

def test_mutate():
    u = rng(0).random((2000, 16))
    assert np.array_equal(iga.mutate(u, 0.0, rng(1))[0], u)
    m1, redrawn = iga.mutate(u, 1.0, rng(1))
    assert redrawn.all()
    assert np.all(m1 != u) and np.all((m1 >= 0) & (m1 < 1))
    before = u.copy()
    m, redrawn = iga.mutate(u, 0.25, rng(2))
    assert np.array_equal(u, before)                      # input untouched
    changed = m != u
    assert np.array_equal(changed, redrawn)
    assert changed.mean() == pytest.approx(0.25, abs=4 * np.sqrt(0.25 * 0.75 / u.size))
    assert m[changed].mean() == pytest.approx(0.5, abs=4 * np.sqrt(1 / 12 / changed.sum()))
    with pytest.raises(ValueError):
        iga.mutate(u, 1.5, rng(0))


# ----------------------------------------------------------------------------------------- breed

@pytest.mark.parametrize("rate", [1 / 16, 0.5])
def test_breed_redraws_each_gene_of_a_child_at_the_mutation_rate(rate):
    """Through breed: parents all alike make UNDX children equal to them, so whatever differs was
    redrawn by mutation, at `cfg.mutation_rate` per gene (and the mask says so)."""
    cfg = IGAConfig(mutation_rate=rate)
    U = np.repeat(repair(rng(0).random((1, 16))), 8, axis=0)
    targets, fitness = np.array([0, 1] * 4), np.array([10, 7, 7, 4, 9, 8, 8, 7])
    changed = mutated = genes = 0
    for seed in range(150):
        off = iga.breed_by_fitness(targets, U, fitness, cfg, rng_for(seed, 1, "breed"), repair, n_targets=2)
        kids = off.source < 0
        changed += np.count_nonzero(off.U[kids] != U[0])
        mutated += np.count_nonzero(off.gene_mutated[kids])
        genes += off.U[kids].size
    sd = np.sqrt(rate * (1 - rate) / genes)
    assert mutated / genes == pytest.approx(rate, abs=4 * sd)
    assert rate * 0.8 < changed / genes < rate * 1.6  # repair may move a redrawn time past its neighbour


def population(seed: int, n: int = 8, n_targets: int = 3):
    r = rng(seed)
    return (iga.initial_targets(n_targets, n, r), repair(r.random((n, 16))),
            r.integers(1, 11, size=n))


@pytest.mark.parametrize("pop, elites", [(8, 2), (8, 0), (8, 7), (2, 1), (4, 1), (16, 3)])
def test_breed_size_validity_and_elites(pop, elites):
    cfg = IGAConfig(population=pop, elites=elites, e_champion=20)
    targets, U, fitness = population(1, pop)
    off = iga.breed_by_fitness(targets, U, fitness, cfg, rng_for(1, 1, "breed"), repair, n_targets=3)
    assert off.U.shape == (pop, 16) and off.targets.shape == (pop,)
    assert off.n_elites == elites
    assert_valid(off.U)
    assert np.all((off.targets >= 0) & (off.targets < 3))
    src = off.source[:elites]
    assert src.tolist() == iga.elite_indices(fitness, elites).tolist()
    assert np.array_equal(off.U[:elites], U[src]) and np.array_equal(off.targets[:elites], targets[src])
    assert np.all(off.source[elites:] == -1)
    assert np.all(off.parents[:elites] == -1)
    kids = off.parents[elites:]
    assert np.all((kids >= 0) & (kids < pop))
    if pop >= 3:
        assert all(len(set(row)) == 3 for row in kids.tolist())  # distinct parents
    assert off.gene_mutated.shape == (pop, 16) and not off.gene_mutated[:elites].any()


def test_breed_deterministic():
    cfg = IGAConfig()
    targets, U, fitness = population(2)

    def run(seed):
        return iga.breed_by_fitness(targets, U, fitness, cfg, rng_for(seed, 3, "breed"), repair, n_targets=3)

    a, b, c = run(7), run(7), run(8)
    for field in ("targets", "U", "source", "parents", "target_mutated", "gene_mutated"):
        assert getattr(a, field).tobytes() == getattr(b, field).tobytes()
    assert not np.array_equal(a.U, c.U)


def test_breed_selection_pressure():
    cfg = IGAConfig()
    targets, U, _ = population(3)
    fitness = np.array([4, 10, 7, 1, 7, 4, 9, 6])        # champion row 1, last-ranked row 3
    counts = np.zeros(8, dtype=int)
    for seed in range(300):
        off = iga.breed_by_fitness(targets, U, fitness, cfg, rng_for(seed, 1, "breed"), repair, n_targets=3)
        counts += np.bincount(off.parents[off.source < 0].ravel(), minlength=8)
    assert counts[1] > 2 * counts[3]
    assert counts[1] == counts.max() and counts[3] == counts.min()


def test_breed_rejects_bad_input():
    cfg = IGAConfig()
    targets, U, fitness = population(4)
    with pytest.raises(ValueError, match="breed needs"):
        iga.breed_by_fitness(targets, U[:7], fitness, cfg, rng(0), repair, n_targets=3)
    with pytest.raises(ValueError, match="repair returned shape"):
        iga.breed_by_fitness(targets, U, fitness, cfg, rng(0), lambda x: x[:1], n_targets=3)
    with pytest.raises(ValueError, match="outside"):
        iga.breed_by_fitness(targets, U, fitness, cfg, rng(0), lambda x: x + 5.0, n_targets=3)
    with pytest.raises(ValueError):
        iga.breed_by_fitness(targets, U, fitness, IGAConfig(e_narrow=5), rng(0), repair, n_targets=3)


def test_breed_takes_the_parent_selection_and_the_childs_target_rule():
    """The one breed composes what it is given: these parents and these targets, in the rng order
    select -> UNDX -> target rule -> mutation (an engine's variant plugs in here)."""
    targets, U, fitness = population(5)
    seen = []

    def select(pool, k, r):
        return np.tile([4, 5, 6], (k, 1))

    def last_target(pool, parents, r):
        seen.append(parents.copy())
        return np.full(len(parents), 2)

    cfg = IGAConfig(mutation_rate=0.0)
    pool = iga.Pool(targets, U, 3, fitness)
    mating = iga.Mating(select, iga.UNDX(cfg.undx_alpha, cfg.undx_beta), iga.UniformMutation(0.0), last_target)
    off = iga.breed(pool, np.array([7, 1]), mating, cfg, rng(3), repair)
    assert off.source.tolist() == [7, 1, -1, -1, -1, -1, -1, -1] and off.n_elites == 2
    assert np.all(off.parents[2:] == [4, 5, 6]) and np.all(off.targets[2:] == 2) and len(seen[0]) == 6
    assert np.array_equal(off.U[:2], U[[7, 1]]) and np.array_equal(off.targets[:2], targets[[7, 1]])
    paper = iga.breed(pool, iga.elite_indices(fitness, 2), iga.Mating(iga.RankingSelection(), iga.UNDX(0.5, 0.35),
                      iga.UniformMutation(IGAConfig().mutation_rate), iga.FitnessShare()), IGAConfig(), rng(3), repair)
    same = iga.breed_by_fitness(targets, U, fitness, IGAConfig(), rng(3), repair, n_targets=3)
    assert paper.U.tobytes() == same.U.tobytes() and paper.targets.tobytes() == same.targets.tobytes()
    more = iga.breed(pool, np.array([0]), mating, cfg, rng(3), repair, children=20)
    kept = more.keep_children([19, 3])
    assert len(more.U) == 21 and kept.source.tolist() == [0, -1, -1]
    assert np.array_equal(kept.U[1:], more.U[[20, 4]]) and np.array_equal(kept.parents, more.parents[[0, 20, 4]])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(1, 10), min_size=8, max_size=8), st.integers(0, 2 ** 32 - 1),
       st.integers(1, 5))
def test_breed_property_always_valid(fitness, seed, n_targets):
    r = rng(seed)
    targets = r.integers(0, n_targets, size=8)
    U = repair(r.random((8, 16)))
    off = iga.breed_by_fitness(targets, U, np.array(fitness), IGAConfig(), r, repair, n_targets=n_targets)
    assert off.U.shape == (8, 16)
    assert_valid(off.U)
    assert np.all((off.targets >= 0) & (off.targets < n_targets))


# ---------------------------------------------------------------------------------- generation 0

def test_initial_targets_equal_share():
    t = iga.initial_targets(2, 8, rng(0))
    assert np.bincount(t).tolist() == [4, 4]
    assert sorted(iga.initial_targets(8, 8, rng(0)).tolist()) == list(range(8))
    assert iga.initial_targets(4, 8, rng(0), shuffle=False).tolist() == [0, 0, 1, 1, 2, 2, 3, 3]
    many = iga.initial_targets(10, 8, rng(0))
    assert len(set(many.tolist())) == 8


def test_initial_targets_remainder_spread_by_seed():
    extra_owners = set()
    for seed in range(60):
        counts = np.bincount(iga.initial_targets(3, 8, rng_for(seed, 0, "init")), minlength=3)
        assert counts.sum() == 8 and sorted(counts.tolist()) == [2, 3, 3]
        extra_owners.add(int(np.argmin(counts)))
    assert extra_owners == {0, 1, 2}
    a = iga.initial_targets(3, 8, rng_for(9, 0, "init"))
    b = iga.initial_targets(3, 8, rng_for(9, 0, "init"))
    assert np.array_equal(a, b)
