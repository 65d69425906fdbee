"""gazeiga.ga.preference against references: a posterior known in closed form, and a dense
implementation of the same Laplace approximation (explicit K^-1, finite-difference gradients and
Hessians) that shares none of the module's algebra (no B, no C, no Newton on `a`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gazeiga.ga import preference


def problem(seed: int, n: int = 6, m: int = 10):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 2))
    K = preference.se_kernel(((X[:, None] - X[None]) ** 2).sum(-1), 1.7, 1.2)
    winners = rng.integers(0, n, m)
    losers = (winners + rng.integers(1, n, m)) % n
    weights = rng.choice([1.0, 2.0], m)
    return rng, X, K, winners, losers, weights


def dense_reference(K, winners, losers, weights, ll=None):
    """Mode by plain gradient ascent on log lik(f) - f K^-1 f / 2, then the Laplace pieces densely
    (`ll(f)`: the log-likelihood; default Bradley-Terry with weights)."""
    n = K.shape[0]
    Ki = np.linalg.inv(K)

    if ll is None:
        def ll(f):
            return preference.log_likelihood(f, winners, losers, weights)

    def grad(f, eps=1e-6):
        return np.array([(ll(f + eps * e) - ll(f - eps * e)) / (2 * eps) for e in np.eye(n)])

    f = np.zeros(n)
    for _ in range(4000):
        f = f + 0.2 * np.linalg.solve(Ki + np.eye(n), grad(f) - Ki @ f)  # preconditioned ascent
    eps = 1e-4
    H = np.array([[-(ll(f + eps * (a + b)) - ll(f + eps * (a - b)) - ll(f - eps * (a - b)) + ll(f - eps * (a + b)))
                   / (4 * eps * eps) for b in np.eye(n)] for a in np.eye(n)])
    cov = np.linalg.inv(Ki + H)
    evidence = ll(f) - 0.5 * f @ Ki @ f - 0.5 * np.linalg.slogdet(np.eye(n) + K @ H)[1]
    return f, cov, Ki, evidence


@pytest.mark.parametrize("seed,tau", [(0, 1.0), (1, 2.5), (2, 4.0)])
def test_ordinal_votes_match_a_dense_reference_of_the_four_level_likelihood(seed, tau):
    """Ordinal votes: clearly = sigmoid(z - tau), narrowly = sigmoid(z) - sigmoid(z - tau), written
    here directly (no factored form), with the same dense Laplace reference."""
    rng, X, K, winners, losers, _ = problem(seed)
    clearly = rng.random(len(winners)) < 0.4

    def sig(z):
        return 1.0 / (1.0 + np.exp(-z))

    def ll(f):
        z = f[winners] - f[losers]
        return float(np.sum(np.where(clearly, np.log(sig(z - tau)), np.log(sig(z) - sig(z - tau)))))

    post = preference.fit(K, winners, losers, clearly=clearly, threshold=tau)
    f, cov, _, evidence = dense_reference(K, winners, losers, None, ll)
    np.testing.assert_allclose(post.mean, f, atol=1e-6)
    np.testing.assert_allclose(post.covariance(K), cov, atol=1e-5)
    assert post.log_evidence == pytest.approx(evidence, abs=1e-6)
    # a narrow vote says "not by much": the winner's lead is smaller than after a clear one
    lead = [preference.fit(K[:2, :2], [0], [1], clearly=[c], threshold=tau).mean @ [1, -1] for c in (False, True)]
    assert 0 < lead[0] < lead[1]
    with pytest.raises(ValueError, match="ordinal"):
        preference.fit(K, winners, losers, np.full(len(winners), 2.0), clearly=clearly, threshold=tau)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_laplace_posterior_matches_a_dense_reference(seed):
    rng, X, K, winners, losers, weights = problem(seed)
    post = preference.fit(K, winners, losers, weights)
    f, cov, Ki, evidence = dense_reference(K, winners, losers, weights)
    np.testing.assert_allclose(post.mean, f, atol=1e-6)
    np.testing.assert_allclose(post.covariance(K), cov, atol=1e-5)  # finite-difference Hessian
    assert post.log_evidence == pytest.approx(evidence, abs=1e-6)
    # new items: mean k* K^-1 f, variance k** - k* K^-1 k* + k* K^-1 cov K^-1 k*
    Xs = rng.normal(size=(4, 2))
    ks = preference.se_kernel(((Xs[:, None] - X[None]) ** 2).sum(-1), 1.7, 1.2)
    mean, var = post.predict(ks, np.full(4, 1.7 ** 2))
    np.testing.assert_allclose(mean, ks @ Ki @ f, atol=1e-6)
    dense_var = 1.7 ** 2 - np.einsum("qi,ij,qj->q", ks, Ki - Ki @ cov @ Ki, ks)
    np.testing.assert_allclose(var, dense_var, atol=1e-5)


def test_two_items_one_vote_has_the_closed_form_mode():
    """K = [[1, r], [r, 1]], item 0 beat item 1 once. At the mode f = K a with a = grad log lik =
    sigmoid(-d) (1, -1), d = f0 - f1, so d = 2 (1 - r) sigmoid(-d) and f0 = -f1 = d / 2."""
    r = 0.3
    post = preference.fit(np.array([[1.0, r], [r, 1.0]]), [0], [1])
    lo, hi = 0.0, 5.0
    for _ in range(200):  # bisection on the fixed point
        d = (lo + hi) / 2
        lo, hi = (d, hi) if d < 2 * (1 - r) / (1 + math.exp(d)) else (lo, d)
    np.testing.assert_allclose(post.mean, [d / 2, -d / 2], atol=1e-9)
    # the variance of the difference shrinks from the prior's 2 (1 - r) by the vote's curvature
    s = 1 / (1 + math.exp(-d))
    prior = 2 * (1 - r)
    expected = prior / (1 + prior * s * (1 - s))
    diff = post.difference_variance(np.array([[1.0, r]]), [1.0], np.array([r, 1.0]), 1.0, [r])
    assert diff[0] == pytest.approx(expected, rel=1e-9)


def test_a_weight_of_two_is_the_same_vote_cast_twice():
    _, _, K, winners, losers, _ = problem(4)
    weights = np.where(np.arange(len(winners)) % 3 == 0, 2.0, 1.0)
    twice = np.flatnonzero(weights == 2.0)
    a = preference.fit(K, winners, losers, weights)
    b = preference.fit(K, np.concatenate([winners, winners[twice]]), np.concatenate([losers, losers[twice]]))
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-9)
    np.testing.assert_allclose(a.covariance(K), b.covariance(K), atol=1e-9)
    assert a.log_evidence == pytest.approx(b.log_evidence, abs=1e-9)


def test_difference_variance_agrees_with_the_covariance():
    _, _, K, winners, losers, weights = problem(5)
    post = preference.fit(K, winners, losers, weights)
    cov = post.covariance(K)
    ref = 2
    var = post.difference_variance(K, np.diag(K), K[ref], K[ref, ref], K[:, ref])
    np.testing.assert_allclose(var, np.diag(cov) + cov[ref, ref] - 2 * cov[:, ref], atol=1e-9)
    assert var[ref] == pytest.approx(0.0, abs=1e-9)


def test_identical_items_and_no_votes():
    K = preference.se_kernel(np.array([[0.0, 0.0, 4.0], [0.0, 0.0, 4.0], [4.0, 4.0, 0.0]]), 1.0, 2.0)
    post = preference.fit(K, [0, 1], [2, 2])  # items 0 and 1 are the same clip: K is singular
    assert np.all(np.isfinite(post.mean)) and post.mean[0] == pytest.approx(post.mean[1])
    assert post.mean[0] > post.mean[2]
    empty = preference.fit(K, [], [])
    np.testing.assert_array_equal(empty.mean, np.zeros(3))
    np.testing.assert_allclose(empty.covariance(K), K)
    assert empty.log_evidence == 0.0


@pytest.mark.parametrize("args", [
    ([0], [0], None),            # an item against itself
    ([0], [3], None),            # index out of range
    ([0, 1], [1], None),         # shapes differ
    ([0], [1], [0.0]),           # weight not positive
])
def test_bad_votes_are_rejected(args):
    with pytest.raises(ValueError):
        preference.fit(np.eye(3), *args)
