"""The information limit of the IGA benchmark: an engine that KNOWS the simulated rater (its loss
model, its logistic noise and its "clearly" threshold) and the prior the benchmark draws ideals from.
It lives here, never in the product: a person's taste is not a known formula.

- Prior: `draw_prior` draws `m` ideals the way `bench_iga.py` does (`rater.random_ideal`: a target
  uniformly, uniform repaired genes, kept only if the head or an eye turns >= 5 deg), in batches.
- Posterior: importance weights over those draws, `w(theta) ∝ prod_votes P(vote | theta)` with the
  rater's exact 4-level likelihood: the perceived advantage of the winner is `d = loss_l - loss_w +
  s z`, `z ~ Logistic(0, 1)`; "clearly" iff `d >= c`, so P(clearly) = sigmoid((D - c)/s) and
  P(narrowly) = sigmoid(D/s) - sigmoid((D - c)/s) with `D = loss_l(theta) - loss_w(theta)`.
  A noiseless rater (s = 0) is given s = `NOISELESS_SCALE_DEG` (a hard likelihood leaves no draw).
- Engine (`TrueModelEngine`, the benchmark's audit design): each generation shows the 2 candidates of
  lowest posterior expected loss (among the clips shown so far and the likeliest prior draws; a shown
  one keeps its id) and 6 Thompson samples (prior draws drawn by weight), in the same knockout, 7 votes
  a generation; its answer is the shown clip of lowest posterior expected loss (`true_pick`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gazeiga.anim.gaze import gaze_angles
from gazeiga.ga import evolution
from gazeiga.ga.rater import JOINT_WEIGHTS, TERM_WEIGHTS, SimulatedRater, look_terms
from gazeiga.ga.space import GenomeSpace
from gazeiga.seeding import rng_for

NOISELESS_SCALE_DEG = 0.5   # the likelihood's noise for a noiseless rater (a tempered indicator)
CANDIDATE_DRAWS = 400       # prior draws of highest weight considered as the engine's best candidates
POSTERIOR_DRAWS = 2000      # highest-weight draws over which a candidate's expected loss is taken
MIN_PEAK_DEG = 5.0          # rater.random_ideal's visibility rule


@dataclass(frozen=True, eq=False)
class Prior:
    """`m` ideals drawn as the benchmark draws them: `targets (m,)`, `U (m, 16)`, and what a rater of
    either model measures of them: `curves (m, D)` (weighted so that the Euclidean distance is the
    `curves` rater's RMS) and `terms (m, 5)` (weighted so that the L1 distance is the `terms` rater's)."""

    targets: np.ndarray
    U: np.ndarray
    curves: np.ndarray
    terms: np.ndarray


class Measure:
    """What the rater measures of genomes in one scene: weighted curve rows and weighted term rows."""

    def __init__(self, scene, fps: float = 10.0):
        self.scene, self.fps = scene, fps
        self.base = scene.base_motion(fps)
        w = np.array([JOINT_WEIGHTS[j] for j in ("chest", "head", "eye_l", "eye_r")], float)
        self.joint_scale = np.sqrt(w / w.sum() / (len(self.base.times) * 2))  # per joint, per sample

    def __call__(self, genomes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(angles (N, T, 4, 2), curve rows (N, T*8) float32, term rows (N, 5) float32)."""
        angles = gaze_angles(self.scene, list(genomes), self.fps, self.base)
        curves = (angles * self.joint_scale[None, None, :, None]).reshape(len(angles), -1)
        terms = look_terms(angles, self.base.times)
        rows = np.stack([TERM_WEIGHTS[k] * np.asarray(terms[k], float) for k in TERM_WEIGHTS], axis=1)
        return angles, curves.astype(np.float32), rows.astype(np.float32)


def draw_prior(scene, space: GenomeSpace, m: int, rng: np.random.Generator, measure: Measure) -> Prior:
    """`m` prior ideals (a third per target, each drawn as `random_ideal` draws)."""
    targets, U, curves, terms = [], [], [], []
    for target in range(space.n_targets):
        want = m // space.n_targets + (target < m % space.n_targets)
        got = 0
        while got < want:
            u = space.random_unit(max(256, 2 * (want - got)), rng)
            genomes = [space.decode(target, row) for row in u]
            angles, c, t = measure(genomes)
            keep = np.flatnonzero(np.abs(angles[:, :, 1:]).max(axis=(1, 2, 3)) >= MIN_PEAK_DEG)[: want - got]
            targets.append(np.full(keep.size, target)), U.append(u[keep]), curves.append(c[keep]), terms.append(t[keep])
            got += keep.size
    return Prior(np.concatenate(targets), np.concatenate(U), np.concatenate(curves), np.concatenate(terms))


def _sq(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.maximum(np.sum(A * A, 1)[:, None] + np.sum(B * B, 1)[None, :] - 2.0 * A @ B.T, 0.0)


class TrueModel:
    """The simulated rater's model, with the ideal unknown: losses of clips under every prior ideal,
    the posterior weights given votes, and posterior expected losses."""

    def __init__(self, rater: SimulatedRater, prior: Prior, measure: Measure):
        self.rater, self.prior, self.measure = rater, prior, measure
        self.scale = rater.scale_deg if rater.scale_deg > 0 else NOISELESS_SCALE_DEG
        self.clear = rater.clear_gap_deg

    def rows(self, genomes) -> tuple[np.ndarray, np.ndarray]:
        """(what the rater measures of `genomes` (N, D), their targets (N,))."""
        _, curves, terms = self.measure(genomes)
        names = self.rater.scene.target_names
        return (curves if self.rater.model == "curves" else terms), np.array([names.index(g.targets[0]) for g in genomes])

    def losses(self, rows: np.ndarray, targets: np.ndarray, ideals=slice(None)) -> np.ndarray:
        """`(N, m')` loss of N clips under the prior ideals `ideals` (the rater's formula exactly)."""
        if self.rater.model == "curves":
            dist = np.sqrt(_sq(rows.astype(np.float64), self.prior.curves[ideals].astype(np.float64)))
        else:
            dist = np.abs(rows[:, None, :] - self.prior.terms[ideals][None, :, :]).sum(axis=2)
        wrong = targets[:, None] != self.prior.targets[ideals][None, :]
        return dist + self.rater.wrong_target_penalty_deg * wrong

    def log_weights(self, L: np.ndarray, winners, losers, clearly) -> np.ndarray:
        """`(m,)` log posterior weights (unnormalised) given votes over the clips of the loss rows `L (N, m)`."""
        logw = np.zeros(L.shape[1])
        for w, lo, c in zip(winners, losers, clearly):
            gap = (L[lo] - L[w]) / self.scale
            if c:
                logw += _log_sigmoid(gap - self.clear / self.scale)
            else:
                logw += _log_sigmoid(gap) + np.log1p(-np.exp(np.minimum(
                    _log_sigmoid(gap - self.clear / self.scale) - _log_sigmoid(gap), -1e-12)))
        return logw

    def posterior(self, logw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows of the `POSTERIOR_DRAWS` likeliest draws, their normalised weights)."""
        top = np.argsort(-logw, kind="stable")[:POSTERIOR_DRAWS]
        w = np.exp(logw[top] - logw[top[0]])
        return top, w / w.sum()


def _log_sigmoid(z: np.ndarray) -> np.ndarray:
    return -np.logaddexp(0.0, -z)


def true_pick(model: TrueModel, genomes, winners, losers, clearly) -> int:
    """The row of `genomes` (the clips shown) of lowest posterior expected loss given the votes."""
    rows, targets = model.rows(genomes)
    L = model.losses(rows, targets)
    top, w = model.posterior(model.log_weights(L, winners, losers, clearly))
    return int(np.argmin(L[:, top] @ w))


class TrueModelEngine:
    """The information-limit engine (module docstring) for one simulated rater; same interface as
    `gazeiga.ga.evolution`'s engines, so `simulate` plays it in the same knockout with the same streams."""

    name = "true-model"

    def __init__(self, model: TrueModel, space: GenomeSpace, elites: int = 2):
        self.model, self.space, self.elites = model, space, elites
        self._rows: dict = {}  # id -> (loss row (m,), genome)

    def _archive(self, history) -> tuple[list, np.ndarray, list, list, list]:
        """(ids, loss rows (N, m), winners, losers, clearly) of every clip shown and every vote."""
        seen = {}
        for rated in history:
            for mem in rated.members:
                seen.setdefault(mem.id, mem)
        todo = [i for i in seen if i not in self._rows]
        if todo:
            genomes = [self.space.decode(seen[i].targets, np.array(seen[i].u)) for i in todo]
            rows, targets = self.model.rows(genomes)
            for i, row in zip(todo, self.model.losses(rows, targets)):
                self._rows[i] = row
        ids = list(seen)
        at = {i: k for k, i in enumerate(ids)}
        votes = [r for rated in history for r in rated.comparisons]
        return (ids, np.array([self._rows[i] for i in ids]), [at[r.winner] for r in votes],
                [at[r.loser] for r in votes], [r.clearly for r in votes])

    def _posterior(self, history):
        ids, L, winners, losers, clearly = self._archive(history)
        logw = self.model.log_weights(L, winners, losers, clearly)
        return ids, L, logw, *self.model.posterior(logw)

    def answer(self, cfg, history) -> evolution.Answer:
        ids, L, _, top, w = self._posterior(history)
        return evolution.Answer(ids[int(np.argmin(L[:, top] @ w))])

    def next_generation(self, cfg, seed: int, generation: int, history) -> list:
        ids, L, logw, top, w = self._posterior(history)
        prior, rng = self.model.prior, rng_for(seed, generation, "breed")
        shown = {m.id: m for rated in history for m in rated.members}
        draws = np.argsort(-logw, kind="stable")[:CANDIDATE_DRAWS]
        draw_loss = self.model.losses(_rows_of(self.model, draws), prior.targets[draws], top) @ w
        expected = np.concatenate([L[:, top] @ w, draw_loss])   # shown clips first, then draws
        best = np.argsort(expected, kind="stable")[: self.elites]
        first, out = evolution.next_id(history), []
        for k in best:
            if k < len(ids):
                m = shown[ids[k]]
                out.append(evolution.Individual(m.id, m.targets, m.u, m.id, None))
            else:
                out.append(self._draw(draws[k - len(ids)], first + len(out)))
        p = np.exp(logw - logw.max())
        for d in rng.choice(len(p), size=cfg.population - len(out), p=p / p.sum()):
            out.append(self._draw(d, first + len(out)))
        order = rng_for(seed, generation, "placement", 0).permutation(len(out))
        return [out[k] for k in order]

    def _draw(self, d: int, ident: int) -> evolution.Individual:
        return evolution.Individual(ident, (int(self.model.prior.targets[d]),), tuple(float(x) for x in self.model.prior.U[d]))


def _rows_of(model: TrueModel, draws: np.ndarray) -> np.ndarray:
    return model.prior.curves[draws] if model.rater.model == "curves" else model.prior.terms[draws]


def shares(limit: float, engine: float, reference: float) -> float:
    """The engine's share of the limit's gain over the reference: (reference - engine) / (reference - limit)."""
    gain = reference - limit
    return float("nan") if not math.isfinite(gain) or abs(gain) < 1e-12 else (reference - engine) / gain
