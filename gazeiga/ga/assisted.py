"""The model-assisted engine (`--engine assisted`): the paper's workflow (8 per generation, the
knockout tournament, the four answers), with parents, elites and the answer chosen by a preference
model fit on EVERY vote of the run. Pure: arrays in, arrays out; no ids, no files; `rng` passed in.

- Features: what the viewer sees. A clip is its gaze curves (`gazeiga.anim.gaze.gaze_angles`: yaw
  and pitch of chest, head and both eyes per frame), scaled so that the Euclidean distance of two
  clips is the RMS difference of their angles in degrees; clips looking at different targets are
  `target_gap_deg` further apart (`full_features`).
- Model: `gazeiga.ga.preference` (Laplace GP preference model) with a squared-exponential kernel on
  that distance; a "clearly" vote weighs `clearly_weight` ordinary votes; lengthscale and amplitude
  are the grid point of highest Laplace evidence (`fit_model`).
- Breeding (`breed`): the archive is every individual shown so far, of every generation. Elites are
  its best by the model's mean. A child's UNDX parents come from the archive's model-ranked best
  `pool`, p2 and p3 looking at the same target as p1, and the child keeps that target: the offset
  genes live in the target's frame. Screening (breed `candidates`, show the `population - elites`
  of highest expected improvement over the best) runs only once the rater has proved predictable
  (`screen_consistency`, judged by the caller): it finds much better clips for a consistent rater
  and hurts under realistic noise, where the model's optimism about unvoted clips does not pay.
- The answer (`pick`) is the archive individual with the highest model mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gazeiga.anim.gaze import gaze_angles
from gazeiga.anim.placed import PlacedScene
from gazeiga.ga import operators, preference
from gazeiga.ga.config import SELECTION_PRESSURE, IGAConfig
from gazeiga.ga.rater import look_terms
from gazeiga.ga.space import GenomeSpace


@dataclass(frozen=True)
class AssistedConfig:
    """Settings of the assisted engine; the defaults are the ones `make bench-iga` measures.

    - `feature_fps`: frame rate of the gaze curves the model sees (10: 60 frames for 6 s).
    - `target_gap_deg`: extra feature distance between clips looking at different targets.
    - `lengthscales_deg`, `amplitudes`: the kernel grid (degrees of RMS curve difference; latent
      utility in vote-noise units); the fit keeps the point of highest Laplace evidence.
    - `clearly_weight`: a "clearly" vote (A-1 / B-1) counts as this many ordinary votes.
    - `elites`: the archive's best by model mean, shown again (they keep their id and clip).
    - `pool`, `pressure`: p1 is drawn by linear ranking among the model's best `pool` individuals;
      p2, p3 among the best `pool // 2` (at least 2) looking at p1's target.
    - `candidates`, `screen_consistency`: once the share of votes the model predicted before they
      were cast reaches `screen_consistency`, breed `candidates` children and show those of highest
      expected improvement; `None` never screens.

    Tried for issue 21 and left off, as measured worse or not confirmed on held-out cases
    (`benchmarks/bench_iga_variants.md`; `bench_iga.py --assisted KEY=VALUE` replays them):
    - `thresholds`: ordinal votes (`preference.fit(threshold=)`), the threshold chosen by evidence
      among these; `()` is Bradley-Terry with `clearly_weight`.
    - `summary_weight`: look summaries (`SUMMARY_SCALES`) times this beside the curves.
    - `pick_sd`: the answer is the best `mean - pick_sd sd` instead of the best mean.
    - `spread_pairs`: round 1 pairs the bred generation's clips as far apart as can be (`spread_order`).
    - `thompson`: always screen, by one joint posterior draw (`thompson_candidates`) instead of EI.
    """

    feature_fps: float = 10.0
    target_gap_deg: float = 10.0
    lengthscales_deg: tuple = (4.0, 7.0, 12.0)
    amplitudes: tuple = (1.0, 2.0, 4.0, 8.0)
    clearly_weight: float = 2.0
    elites: int = 2
    pool: int = 8
    pressure: float = SELECTION_PRESSURE
    candidates: int = 64
    screen_consistency: float | None = 0.7
    thresholds: tuple = ()
    summary_weight: float = 0.0
    pick_sd: float = 0.0
    spread_pairs: bool = False
    thompson: bool = False


# Summaries of a clip beside its curves (`summary_weight` > 0): onset and offset of the visible turn
# (s), its peak (deg), the head's share of it and the chest's peak (deg), each in roughly degrees.
SUMMARY_SCALES = {"onset_s": 1.0, "offset_s": 1.0, "turn_deg": 0.1, "head_share": 3.0, "chest_deg": 0.1}


class Features:
    """Gaze-curve features of individuals `(targets (N,), U (N, 16))` in one scene; each distinct
    individual is animated once (a run's archive is featurised again at every generation). With
    `summary_weight` > 0 the look summaries (`SUMMARY_SCALES`) times that weight follow the curves."""

    def __init__(self, scene: PlacedScene, space: GenomeSpace, fps: float, summary_weight: float = 0.0):
        self.scene, self.space, self.fps = scene, space, float(fps)
        self.summary_weight = float(summary_weight)
        self.base = scene.base_motion(self.fps)
        self._cache: dict = {}

    @classmethod
    def for_config(cls, scene: PlacedScene, space: GenomeSpace, acfg: "AssistedConfig") -> "Features":
        return cls(scene, space, acfg.feature_fps, acfg.summary_weight)

    def __call__(self, targets: np.ndarray, U: np.ndarray) -> np.ndarray:
        """`(N, F)`: the angles in degrees over sqrt(F), so |x - x'| is their RMS difference."""
        keys = [(tuple(int(j) for j in np.atleast_1d(t)), np.asarray(u, float).tobytes()) for t, u in zip(targets, U)]
        todo = list(dict.fromkeys(k for k in keys if k not in self._cache))
        if todo:
            genomes = [self.space.decode(t, np.frombuffer(b)) for t, b in todo]
            angles = gaze_angles(self.scene, genomes, self.fps, self.base)
            rows = angles.reshape(len(todo), -1) / math.sqrt(angles[0].size)
            if self.summary_weight > 0:
                terms = look_terms(angles, self.base.times)
                rows = np.concatenate([rows, self.summary_weight * np.stack(
                    [SUMMARY_SCALES[k] * np.asarray(terms[k], float) for k in SUMMARY_SCALES], axis=1)], axis=1)
            if len(self._cache) > 20000:  # a long-lived process: start over rather than grow
                self._cache.clear()
            self._cache.update(zip(todo, rows))
        n = len(self.base.times) * 8 + (len(SUMMARY_SCALES) if self.summary_weight > 0 else 0)
        return np.array([self._cache[k] for k in keys]).reshape(len(keys), n)


def full_features(X: np.ndarray, targets: np.ndarray, n_targets: int, gap_deg: float) -> np.ndarray:
    """`(N, F + K n_targets)`: curve features and each shift's target one-hot times gap / sqrt(2 K),
    so the squared distance of two clips grows by gap^2 when they look at different targets (by the
    share of the K shifts that do, for sequences: `targets (N, K)`)."""
    t = np.asarray(targets, dtype=np.int64).reshape(len(X), -1)
    onehot = np.zeros((len(X), t.shape[1], n_targets))
    for k in range(t.shape[1]):
        onehot[np.arange(len(X)), k, t[:, k]] = gap_deg / math.sqrt(2.0 * t.shape[1])
    return np.concatenate([np.asarray(X, float).reshape(len(X), -1), onehot.reshape(len(X), -1)], axis=1)


def _sq_dist(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.maximum(np.sum(A * A, 1)[:, None] + np.sum(B * B, 1)[None, :] - 2.0 * A @ B.T, 0.0)


@dataclass(frozen=True, eq=False)
class Model:
    """A preference model fit on an archive: full features `Z (N, D)`, kernel and posterior."""

    Z: np.ndarray
    amplitude: float
    lengthscale: float
    posterior: preference.Posterior
    n_targets: int
    gap_deg: float

    @property
    def mean(self) -> np.ndarray:
        """`(N,)` posterior mean utility of the archive (vote-noise units; only differences count)."""
        return self.posterior.mean

    def kernel(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        return preference.se_kernel(_sq_dist(A, B), self.amplitude, self.lengthscale)

    def z(self, X: np.ndarray, targets: np.ndarray) -> np.ndarray:
        return full_features(X, targets, self.n_targets, self.gap_deg)

    def relative(self, reference) -> tuple[np.ndarray, np.ndarray]:
        """(mean (N,), sd (N,)) of each archive item's utility minus the average utility of the
        archive rows `reference`: what the votes know (they fix differences, not the level)."""
        n = len(self.Z)
        cov = self.posterior.covariance(self.kernel(self.Z, self.Z))
        ref = np.zeros(n)
        ref[np.asarray(reference, dtype=np.int64)] = 1.0 / len(reference)
        w = np.eye(n) - ref[None, :]
        var = np.einsum("ij,jk,ik->i", w, cov, w)
        return self.mean - float(ref @ self.mean), np.sqrt(np.maximum(var, 0.0))

    def gain(self, X: np.ndarray, targets: np.ndarray, ref: int) -> tuple[np.ndarray, np.ndarray]:
        """(mean (q,), sd (q,)) of `f(x) - f(archive[ref])` for q new items `X (q, F)`, `targets`."""
        Z, zr = self.z(X, targets), self.Z[ref:ref + 1]
        k = self.kernel(Z, self.Z)
        var = self.posterior.difference_variance(k, np.full(len(Z), self.amplitude ** 2), self.kernel(zr, self.Z)[0],
                                                 self.amplitude ** 2, self.kernel(Z, zr)[:, 0])
        return k @ self.posterior.alpha - self.mean[ref], np.sqrt(var)

    def predict(self, X: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """`(q,)` posterior mean utility of q new items (comparable with `mean`)."""
        return self.kernel(self.z(X, targets), self.Z) @ self.posterior.alpha


def fit_model(X: np.ndarray, targets: np.ndarray, winners, losers, clearly, acfg: AssistedConfig,
              n_targets: int) -> Model:
    """The kernel grid point of highest Laplace evidence, with its posterior.

    `X (N, F)`, `targets (N,)`: the archive; `winners`, `losers (m,)`: archive rows of every vote of
    the run; `clearly (m,) bool`."""
    Z = full_features(X, targets, n_targets, acfg.target_gap_deg)
    d2 = _sq_dist(Z, Z)
    clearly = np.asarray(clearly, bool)
    weights = np.where(clearly, acfg.clearly_weight, 1.0)
    best = None
    for ell in acfg.lengthscales_deg:
        for amp in acfg.amplitudes:
            K = preference.se_kernel(d2, amp, ell)
            if acfg.thresholds:  # ordinal votes: the threshold too by evidence
                posts = [preference.fit(K, winners, losers, clearly=clearly, threshold=tau) for tau in acfg.thresholds]
            else:
                posts = [preference.fit(K, winners, losers, weights)]
            for post in posts:
                if best is None or post.log_evidence > best[2].log_evidence:
                    best = (float(amp), float(ell), post)
    return Model(Z, best[0], best[1], best[2], int(n_targets), float(acfg.target_gap_deg))


def pick(model: Model, sd_penalty: float = 0.0) -> int:
    """Archive row of the answer: the highest mean (the first on ties); with `sd_penalty` k > 0 the
    highest `mean - k sd` of the utility over the archive's average (a pick wary of a lucky record)."""
    if sd_penalty <= 0:
        return int(np.argmax(model.mean))
    mean, sd = model.relative(np.arange(len(model.mean)))
    return int(np.argmax(mean - sd_penalty * sd))


def _ranked(scores: np.ndarray) -> np.ndarray:
    """Rows by descending score; ties to the lower row (deterministic)."""
    return np.argsort(-np.asarray(scores), kind="stable")


@dataclass(frozen=True, eq=False)
class ModelRanking:
    """The assisted engine's parent selection over the archive ranked by the model (`order`: rows, best mean
    first): p1 by linear ranking (`pressure`) among the best `pool`; p2, p3 two distinct of the best
    `max(2, pool // 2)` others looking at p1's target (fewer: repeats)."""

    order: np.ndarray
    pool: int
    pressure: float

    def __call__(self, archive: operators.Pool, k: int, rng: np.random.Generator) -> np.ndarray:
        """`(k, 3)` archive rows (p1, p2, p3)."""
        return _parents(np.asarray(archive.targets), self.order, k, self.pool, self.pressure, rng)


def _parents(targets: np.ndarray, order: np.ndarray, k: int, pool_size: int, pressure: float, rng) -> np.ndarray:
    pool = order[: max(1, min(pool_size, order.size))]
    p = operators.rank_probabilities(-np.arange(pool.size, dtype=float), pressure)
    parents = np.empty((k, 3), dtype=np.int64)
    for c in range(k):
        p1 = int(pool[rng.choice(pool.size, p=p)])
        mates = [int(r) for r in order if np.array_equal(targets[r], targets[p1]) and r != p1][: max(2, pool_size // 2)]
        if len(mates) >= 2:
            a, b = rng.choice(len(mates), size=2, replace=False)
            parents[c] = (p1, mates[a], mates[b])
        elif mates:
            parents[c] = (p1, mates[0], mates[0])
        else:  # the only one looking at its target: UNDX around itself (p1 = p2), spread by p3
            parents[c] = (p1, p1, order[0] if order[0] != p1 else order[-1])
    return parents


def breed(targets: np.ndarray, U: np.ndarray, model: Model, cfg: IGAConfig, acfg: AssistedConfig,
          rng: np.random.Generator, repair, features, *, n_targets: int, screen: bool) -> operators.Offspring:
    """The next generation of `cfg.population` from the archive (`targets (N,)`, `U (N, g)`, rows as
    the model's): elites first (`source` = archive row), then children (`parents` = archive rows).

    `operators.breed` with the model's order: the archive's best by mean as elites, `_parents` as the
    selection and the target of p1 as the child's. With `screen`, `acfg.candidates` children are bred
    and the `population - elites` of highest expected improvement over the best mean are kept.
    `features(targets, U) -> (N, F)` gives the model's features of the candidates."""
    order = _ranked(model.mean)
    elites = order[: min(acfg.elites, order.size, cfg.population - 1)]
    k = cfg.population - elites.size
    screen = screen or acfg.thompson
    mating = operators.Mating(ModelRanking(order, acfg.pool, acfg.pressure), operators.UNDX(cfg.undx_alpha, cfg.undx_beta),
                              operators.UniformMutation(cfg.mutation_rate), operators.FirstParentsTarget())
    offspring = operators.breed(operators.Pool(targets, U, n_targets), elites, mating, cfg, rng, repair,
                                children=max(k, acfg.candidates) if screen else k)
    if len(offspring.targets) - elites.size > k:
        kid_t, kids = offspring.targets[elites.size:], offspring.U[elites.size:]
        X = features(kid_t, kids)
        keep = thompson_candidates(model, X, kid_t, k, rng) if acfg.thompson else screen_candidates(model, X, kid_t, k)
        offspring = offspring.keep_children(keep)
    return offspring


def thompson_candidates(model: Model, X: np.ndarray, targets: np.ndarray, k: int, rng) -> np.ndarray:
    """Rows (ascending) of the `k` candidates `X (q, F)` highest in one joint draw of the posterior
    utility (Thompson sampling: each is shown as often as the model thinks it may be the best)."""
    Z = model.z(X, targets)
    Kq = model.kernel(Z, model.Z)
    cov = model.posterior.joint_covariance(Kq, model.kernel(Z, Z))
    w, V = np.linalg.eigh(0.5 * (cov + cov.T))
    draw = Kq @ model.posterior.alpha + V @ (np.sqrt(np.maximum(w, 0.0)) * rng.standard_normal(len(w)))
    return np.sort(_ranked(draw)[:k])


def spread_order(Z: np.ndarray) -> np.ndarray:
    """An order of the n rows of `Z (n, D)` whose round-1 pairs (rows 0-1, 2-3, ...) are as far apart
    as can be: the perfect matching of the largest smallest pair distance (then the largest sum), so
    that no first-round vote is spent on two near-identical clips. Ties keep the given order; more
    than 8 rows (2 million matchings at 16) or an odd number are left as they are."""
    n = len(Z)
    if n > 8 or n % 2:
        return np.arange(n)
    d = np.sqrt(_sq_dist(Z, Z))
    best = (None, None)

    def search(left, pairs):
        nonlocal best
        if not left:
            dist = [d[a, b] for a, b in pairs]
            score = (min(dist), sum(dist))
            if best[0] is None or score > best[0]:
                best = (score, list(pairs))
            return
        a = left[0]
        for b in left[1:]:
            search([r for r in left[1:] if r != b], pairs + [(a, b)])

    search(list(range(n)), [])
    return np.array([r for pair in best[1] for r in pair], dtype=np.int64)


def screen_candidates(model: Model, X: np.ndarray, targets: np.ndarray, k: int) -> np.ndarray:
    """Rows (ascending) of the `k` candidates `X (q, F)`, `targets (q,)` of highest expected improvement."""
    return np.sort(_ranked(expected_improvement(model, X, targets))[:k])


def expected_improvement(model: Model, X: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """`(q,)` expected improvement `E[max(0, f(x) - f(best))]` of q candidates over the archive's best
    mean, with the posterior of the DIFFERENCE (its sd is small near the best, large far away)."""
    mean, sd = model.gain(X, targets, pick(model))
    z = mean / np.maximum(sd, 1e-12)
    cdf = 0.5 * (1.0 + np.array([math.erf(v / math.sqrt(2.0)) for v in z]))
    return mean * cdf + sd * np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
