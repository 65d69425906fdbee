"""A Gaussian-process preference model fit to paired comparisons (Chu & Ghahramani 2005), with the
Laplace approximation. Pure numpy: a kernel matrix and votes in, a posterior out; no randomness.

Model: a latent utility `f ~ GP(0, K)` over n items; a vote "winner w beat loser l" has likelihood
`sigmoid(f_w - f_l)` (Bradley-Terry, the logistic form of Chu & Ghahramani's probit; the latent
unit is the vote noise: a difference of 1 wins 73% of votes), raised to the vote's `weight` (a
"clearly" vote counts as `weight` ordinary ones). The posterior `p(f | votes)` is approximated by
a normal at its mode `f_hat` with the curvature there (Laplace):

    Lambda = A^T D A        (n, n): A (m, n) has +1 at the winner and -1 at the loser of each
                            vote, D = diag(weight * sigmoid(z) * sigmoid(-z)), z = f_w - f_l
    cov(f | votes) = (K^-1 + Lambda)^-1 = K - K C^T B^-1 C K,  C = D^1/2 A,  B = I_m + C K C^T

B has eigenvalues >= 1, so its Cholesky factor L is well conditioned even when K is singular (two
items with the same features). The mode is found by Newton's method on `f = K a` with a halving
line search (Rasmussen & Williams, Algorithm 3.1, with the m x m matrix B in place of n x n).
A new item with kernel row `k*` has posterior mean `k* . a` and variance `k** - |L^-1 C k*|^2`.
Votes fix differences of utility, never its level: ask for differences (`difference_variance`).

With `threshold` tau the four answers are ordinal (`fit(..., clearly=, threshold=)`): the winner's
perceived advantage is `z + eps` (logistic noise), "clearly" when it exceeds tau, so a clear vote has
likelihood `sigmoid(z - tau)` and a narrow one `sigmoid(z) - sigmoid(z - tau) = sigmoid(z) sigmoid(tau - z)
(1 - e^-tau)`: a narrow vote also says "not by much". Both are log-concave in z (negative second
derivatives `s'(z - tau)`, and `s'(z) + s'(z - tau)` with `s' = sigmoid(z) sigmoid(-z)`), so the same
Newton iteration and Laplace evidence hold with D = diag of those curvatures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NEWTON_TOL = 1e-10     # stop once the log posterior improves by less than this
MAX_NEWTON = 100


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return np.exp(-np.logaddexp(0.0, -z))


def log_likelihood(f: np.ndarray, winners: np.ndarray, losers: np.ndarray, weights: np.ndarray) -> float:
    """`sum_k weight_k log sigmoid(f[winner_k] - f[loser_k])`."""
    return float(-np.sum(weights * np.logaddexp(0.0, -(f[winners] - f[losers]))))


def se_kernel(sq_dist: np.ndarray, amplitude: float, lengthscale: float) -> np.ndarray:
    """Squared-exponential kernel `amplitude^2 exp(-d^2 / (2 lengthscale^2))` of squared distances."""
    return amplitude ** 2 * np.exp(-0.5 * np.asarray(sq_dist, float) / lengthscale ** 2)


def _solve_lower(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    """L^-1 b for the lower-triangular L (m, m); with no votes (m = 0) there is nothing to solve."""
    return b if L.shape[0] == 0 else np.linalg.solve(L, b)


@dataclass(frozen=True, eq=False)
class Posterior:
    """The Laplace posterior over the latent utility of the n training items.

    `mean (n,)` (the mode f_hat), `alpha (n,)` (f_hat = K alpha), `C (m, n)` and `L (m, m)` (see the
    module docstring), `log_evidence` (Laplace's approximation of log p(votes | K)), `newton_steps`.
    """

    mean: np.ndarray
    alpha: np.ndarray
    C: np.ndarray
    L: np.ndarray
    log_evidence: float
    newton_steps: int

    def _v(self, k_rows: np.ndarray) -> np.ndarray:
        return _solve_lower(self.L, self.C @ np.atleast_2d(np.asarray(k_rows, float)).T)

    def predict(self, k_star: np.ndarray, k_star_diag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean (q,), variance (q,)) of q new items with kernel rows `k_star (q, n)` against the
        training items and prior variances `k_star_diag (q,)`."""
        k_star = np.atleast_2d(np.asarray(k_star, float))
        v = self._v(k_star)
        return k_star @ self.alpha, np.maximum(np.asarray(k_star_diag, float) - np.sum(v * v, axis=0), 0.0)

    def difference_variance(self, k_star: np.ndarray, k_star_diag: np.ndarray, k_ref: np.ndarray,
                            k_ref_ref: float, k_star_ref: np.ndarray) -> np.ndarray:
        """`(q,)` posterior variance of `f(x*) - f(ref)` for q new items and one reference item, from
        kernel rows against the training items (`k_star (q, n)`, `k_ref (n,)`), prior variances
        (`k_star_diag (q,)`, `k_ref_ref`) and prior covariances `k_star_ref (q,)` between them."""
        v, v_ref = self._v(k_star), self._v(k_ref)[:, 0]
        var = np.asarray(k_star_diag, float) - np.sum(v * v, axis=0)
        cov = np.asarray(k_star_ref, float) - v_ref @ v
        return np.maximum(var + (float(k_ref_ref) - float(v_ref @ v_ref)) - 2.0 * cov, 0.0)

    def covariance(self, K: np.ndarray) -> np.ndarray:
        """`(n, n)` posterior covariance of the training items, given their prior `K`."""
        return self.joint_covariance(K, K)

    def joint_covariance(self, k_star: np.ndarray, K_star: np.ndarray) -> np.ndarray:
        """`(q, q)` joint posterior covariance of q items with kernel rows `k_star (q, n)` against the
        training items and prior covariance `K_star (q, q)` among themselves (a joint posterior draw)."""
        v = self._v(k_star)
        return np.asarray(K_star, float) - v.T @ v


class _Likelihood:
    """Per vote, as functions of z = f_w - f_l: log-likelihood, its gradient and its negative second
    derivative. Bradley-Terry with `weights`, or ordinal with `clearly` and `threshold` (module docstring)."""

    def __init__(self, weights: np.ndarray, clearly: np.ndarray | None, threshold: float | None):
        self.weights, self.clearly, self.tau = weights, clearly, threshold

    def log(self, z: np.ndarray) -> float:
        if self.tau is None:
            return float(-np.sum(self.weights * np.logaddexp(0.0, -z)))
        clear = -np.logaddexp(0.0, -(z - self.tau))
        narrow = -np.logaddexp(0.0, -z) - np.logaddexp(0.0, z - self.tau) + np.log1p(-np.exp(-self.tau))
        return float(np.sum(np.where(self.clearly, clear, narrow)))

    def gradient(self, z: np.ndarray) -> np.ndarray:
        if self.tau is None:
            return self.weights * _sigmoid(-z)
        return np.where(self.clearly, _sigmoid(self.tau - z), _sigmoid(-z) - _sigmoid(z - self.tau))

    def curvature(self, z: np.ndarray) -> np.ndarray:
        if self.tau is None:
            return self.weights * _sigmoid(z) * _sigmoid(-z)
        s_tau = _sigmoid(z - self.tau) * _sigmoid(self.tau - z)
        return np.where(self.clearly, s_tau, _sigmoid(z) * _sigmoid(-z) + s_tau)


def _curvature(A: np.ndarray, f: np.ndarray, lik: _Likelihood) -> tuple[np.ndarray, np.ndarray]:
    """(C (m, n), z (m,)) at utilities f: the vote differences z = A f and C = D^1/2 A."""
    z = A @ f
    return np.sqrt(lik.curvature(z))[:, None] * A, z


def fit(K: np.ndarray, winners, losers, weights=None, *, clearly=None, threshold: float | None = None) -> Posterior:
    """The Laplace posterior of the utilities of n items with prior covariance `K (n, n)` given m
    votes: `winners (m,)`, `losers (m,)` item indices, `weights (m,) > 0` (default 1). With a
    `threshold` tau > 0 the votes are ordinal (`clearly (m,) bool`; weights must then be 1)."""
    K = np.asarray(K, float)
    n = K.shape[0]
    if K.shape != (n, n) or not np.all(np.isfinite(K)):
        raise ValueError(f"K must be a finite square matrix, got shape {K.shape}")
    w_idx, l_idx = np.asarray(winners, dtype=np.int64), np.asarray(losers, dtype=np.int64)
    m = w_idx.size
    weights = np.ones(m) if weights is None else np.asarray(weights, float)
    if w_idx.shape != (m,) or l_idx.shape != (m,) or weights.shape != (m,):
        raise ValueError(f"winners, losers and weights must all be (m,), got {w_idx.shape}, {l_idx.shape}, "
                         f"{weights.shape}")
    if m and (min(w_idx.min(), l_idx.min()) < 0 or max(w_idx.max(), l_idx.max()) >= n):
        raise ValueError(f"vote indices must be in [0, {n})")
    if np.any(w_idx == l_idx) or np.any(~(weights > 0)):
        raise ValueError("a vote needs two different items and a positive weight")
    if threshold is not None and not (threshold > 0 and np.shape(clearly) == (m,) and np.all(weights == 1)):
        raise ValueError("ordinal votes need a threshold > 0, clearly (m,) and unit weights")
    lik = _Likelihood(weights, None if threshold is None else np.asarray(clearly, bool), threshold)
    A = np.zeros((m, n))
    A[np.arange(m), w_idx] += 1.0
    A[np.arange(m), l_idx] -= 1.0

    def log_posterior(a: np.ndarray) -> tuple[float, np.ndarray]:
        f = K @ a
        return lik.log(f[w_idx] - f[l_idx]) - 0.5 * float(a @ f), f

    a = np.zeros(n)
    psi, f = log_posterior(a)
    steps = 0
    for steps in range(1, MAX_NEWTON + 1):
        C, z = _curvature(A, f, lik)
        CK = C @ K
        b = C.T @ (C @ f) + A.T @ lik.gradient(z)                             # Lambda f + grad log lik
        step = b - C.T @ np.linalg.solve(np.eye(m) + CK @ C.T, CK @ b) - a if m else b - a
        for _ in range(30):                                                   # halve until no worse
            psi_new, f_new = log_posterior(a + step)
            if psi_new >= psi - 1e-12:
                break
            step = step / 2.0
        a, f, improvement, psi = a + step, f_new, psi_new - psi, psi_new
        if improvement < NEWTON_TOL:
            break
    C, _ = _curvature(A, f, lik)
    L = np.linalg.cholesky(np.eye(m) + C @ K @ C.T)
    log_evidence = psi - float(np.sum(np.log(np.diag(L))))
    return Posterior(mean=f, alpha=a, C=C, L=L, log_evidence=log_evidence, newton_steps=steps)
