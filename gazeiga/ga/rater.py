"""A simulated rater: a stand-in for a person in the paired-comparison tournament (benchmarks, tests).

The rater has a hidden ideal genome and judges what a viewer SEES, not the genes: the gaze curves
(`GazeResult.angles_deg`, yaw and pitch of chest, head and both eyes per frame). Two utility
models, so that no engine is tuned to a single definition of taste (`model=`):

- `"curves"` (default): `loss(g) = curve_distance(animate(g), animate(ideal))
  + wrong_target_penalty_deg * [g.target != ideal.target]` (for a sequence of shifts, times the
  share of shifts looking at another target than the ideal's shift at the same place). The curves
  already differ when the target is wrong; the explicit penalty makes "where to look" dominate "how
  to look", as it does for the paper's viewers.
- `"terms"`: a viewer who judges a few separate things (`look_terms`) and adds their differences
  from the ideal's: the target (same penalty), when the gaze visibly starts and ends (the times the
  head + eye turn crosses half its peak), how far the gaze turns (peak of the head + eye turn), the
  head's share of that turn (head vs eyes) and how much the chest joins in. Weights
  (`TERM_WEIGHTS`) make each term's median over random same-target genomes about 1.2 degrees and
  the sum's median that of the curve model, so one noise calibration fits both. Not a distance in
  curve space: it ignores the shape of the curves between the crossings, and it is flat where they
  do not move.

`utility(g) = -loss(g)` in both.
- Answer (Bradley-Terry / logistic latent-variable model): the rater perceives
  `d = (loss_b - loss_a) + eps`, `eps ~ Logistic(0, s)` (d > 0 favours A, the left clip), answers A
  when d > 0 and B otherwise, and "clearly" (A-1 / B-1) when `|d| >= clear_gap_deg`, else A-2 / B-2.
  So `P(prefer A) = 1 / (1 + exp(-(loss_b - loss_a) / s))`.
- Calibration: `error_rate` is the probability of preferring the clip with the HIGHER loss when the two
  losses differ by exactly `reference_gap_deg`; hence `s = reference_gap_deg / ln((1 - e) / e)`, and at
  any other gap g the error probability is `1 / (1 + exp(|g| / s))` (`error_probability`).
  `error_rate = 0` is a noiseless rater (exact ties then go to a fair coin).

Randomness comes only from the `rng` passed to `compare`, as everywhere in the GA: the rater holds no
stream of its own, so the caller decides which seeded stream a vote consumes (one standard-logistic draw per
answer, always, so streams stay aligned whatever the noise level).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gazeiga.anim.gaze import CURVE_JOINTS, GazeResult, animate, gaze_angles
from gazeiga.anim.genome import Genome
from gazeiga.anim.placed import PlacedScene
from gazeiga.ga.space import GenomeSpace
from gazeiga.ga.votes import vote_code

# What the viewer looks at most: the head turns the whole face; two eyes count twice as much as one
# eye, together as much as the head; the chest moves least and counts least.
JOINT_WEIGHTS = {"chest": 1.0, "head": 2.0, "eye_l": 1.0, "eye_r": 1.0}
RATER_FPS = 10                  # curves sampled at 10 fps: 60 frames for a 6 s clip, enough for RMS
WRONG_TARGET_PENALTY_DEG = 10.0  # about twice the median curve distance of two random genomes
REFERENCE_GAP_DEG = 5.0          # the median curve distance of two random same-target genomes (crossing)
CLEAR_GAP_DEG = 10.0             # perceived difference from which the rater answers "clearly"
REALISTIC_ERROR_RATE = 0.2       # see benchmarks/bench_iga.py for why this counts as realistic
RATER_MODELS = ("curves", "terms")
# "terms" model: degrees of loss per unit of each look term (see look_terms). Each weight puts the
# term's median difference between random same-target genomes and a random ideal at about 1.2 degrees,
# and their sum's median (6.7) at the curve model's (benchmarks/bench_iga.py prints both spreads).
TERM_WEIGHTS = {"onset_s": 1.2, "offset_s": 1.2, "turn_deg": 0.12, "head_share": 4.0, "chest_deg": 0.12}
VISIBLE_TURN_DEG = 1.0           # a head + eye turn below this peak is no visible gaze at all


def _weights(joint_weights: dict) -> np.ndarray:
    w = np.array([float(joint_weights[j]) for j in CURVE_JOINTS])
    if np.any(w < 0) or w.sum() <= 0:
        raise ValueError(f"joint weights must be >= 0 with a positive sum, got {joint_weights!r}")
    return w / w.sum()


def curve_distance(result_a: GazeResult, result_b: GazeResult,
                   joint_weights: dict = JOINT_WEIGHTS) -> float:
    """Weighted RMS difference in degrees of the applied gaze angles of two clips.

    `sqrt(sum_j w_j mean_{t, axis} (angle_a - angle_b)^2)` over frames t, joints j (chest, head,
    eye_l, eye_r; weights normalised to sum 1) and both axes (yaw, pitch). Symmetric, 0 for identical
    curves; both results must have the same frames (same scene and fps).
    """
    a, b = np.asarray(result_a.angles_deg, float), np.asarray(result_b.angles_deg, float)
    if a.shape != b.shape or a.ndim != 3 or a.shape[1:] != (len(CURVE_JOINTS), 2):
        raise ValueError(f"curve_distance needs two (T, 4, 2) curves of equal T, got {a.shape} and {b.shape}")
    per_joint = np.mean((a - b) ** 2, axis=(0, 2))  # (4,)
    return float(np.sqrt(np.dot(_weights(joint_weights), per_joint)))


def curve_distances(angles_deg: np.ndarray, reference_deg: np.ndarray,
                    joint_weights: dict = JOINT_WEIGHTS) -> np.ndarray:
    """`(N,)` `curve_distance` of N curves `(N, T, 4, 2)` to one reference `(T, 4, 2)`, in degrees."""
    a, ref = np.asarray(angles_deg, float), np.asarray(reference_deg, float)
    if a.ndim != 4 or a.shape[1:] != ref.shape:
        raise ValueError(f"curve_distances needs (N, T, 4, 2) curves and a (T, 4, 2) reference, got {a.shape}, {ref.shape}")
    return np.sqrt(np.mean((a - ref) ** 2, axis=(1, 3)) @ _weights(joint_weights))


def look_terms(angles_deg: np.ndarray, times: np.ndarray) -> dict:
    """What the "terms" rater judges of N clips `(N, T, 4, 2)` at frame `times (T,)`; each `(N,)`:

    - `onset_s`, `offset_s`: first and last frame time at which the visible turn (head turn + the
      mean eye turn, each the magnitude of (yaw, pitch)) reaches half its peak; a clip whose turn
      never reaches VISIBLE_TURN_DEG has no gaze and both times are the clip's end;
    - `turn_deg`: the peak of that visible turn;
    - `head_share`: head peak / (head peak + eye peak), 0.5 when neither moves;
    - `chest_deg`: the peak chest turn.
    """
    mag = np.hypot(angles_deg[..., 0], angles_deg[..., 1])          # (N, T, 4)
    head, eye, chest = mag[:, :, 1], mag[:, :, 2:].mean(axis=2), mag[:, :, 0]
    turn = head + eye
    peak = turn.max(axis=1)
    above = turn >= 0.5 * peak[:, None]
    visible = peak >= VISIBLE_TURN_DEG
    end = float(times[-1])
    onset = np.where(visible, times[np.argmax(above, axis=1)], end)
    offset = np.where(visible, times[above.shape[1] - 1 - np.argmax(above[:, ::-1], axis=1)], end)
    hp, ep = head.max(axis=1), eye.max(axis=1)
    share = np.where(hp + ep > 0, hp / np.maximum(hp + ep, 1e-12), 0.5)
    return {"onset_s": onset, "offset_s": offset, "turn_deg": peak, "head_share": share,
            "chest_deg": chest.max(axis=1)}


def term_distances(terms: dict, reference: dict, weights: dict = TERM_WEIGHTS) -> np.ndarray:
    """`(N,)` weighted sum of |term - reference term| (the "terms" model without the target)."""
    return sum(float(weights[k]) * np.abs(np.asarray(terms[k]) - np.asarray(reference[k])[0]) for k in weights)


def logistic_scale(error_rate: float, reference_gap_deg: float) -> float:
    """Scale s (degrees) of the logistic noise with `P(prefer worse | gap = reference_gap_deg) = error_rate`;
    0 for a noiseless rater."""
    if not 0.0 <= error_rate < 0.5:
        raise ValueError(f"error_rate must be in [0, 0.5) (0.5 is a coin flip), got {error_rate!r}")
    if not reference_gap_deg > 0 or not math.isfinite(reference_gap_deg):
        raise ValueError(f"reference_gap_deg must be a positive number of degrees, got {reference_gap_deg!r}")
    if error_rate == 0.0:
        return 0.0
    return reference_gap_deg / math.log((1.0 - error_rate) / error_rate)


def error_probability(gap_deg: float, scale_deg: float) -> float:
    """Probability of preferring the worse clip when the losses differ by `gap_deg` (noise scale s);
    a tie (gap 0) is 0.5."""
    g = abs(float(gap_deg))
    if scale_deg == 0.0:
        return 0.5 if g == 0.0 else 0.0
    return 1.0 / (1.0 + math.exp(min(g / scale_deg, 700.0)))


def answer(loss_a: float, loss_b: float, scale_deg: float, clear_gap_deg: float,
           rng: np.random.Generator) -> str:
    """The vote "A-1" | "A-2" | "B-2" | "B-1" for clips with losses `loss_a` (left) and `loss_b` (right).

    Exactly one `rng.logistic()` draw per call. Perceived `d = (loss_b - loss_a) + scale_deg * z`;
    an exact tie (d == 0, only possible without noise) goes to the side of the sign of z.
    """
    z = float(rng.logistic())
    d = (float(loss_b) - float(loss_a)) + float(scale_deg) * z
    a_wins = d > 0.0 if d != 0.0 else z > 0.0
    return vote_code(a_wins, clearly=abs(d) >= clear_gap_deg)


class SimulatedRater:
    """A noisy viewer whose taste is `ideal` (see the module docstring for the model).

    `error_rate` is calibrated at `reference_gap_deg` (degrees of loss difference); `clear_gap_deg` is the
    perceived difference from which answers are "clearly". Losses are cached per genome content hash,
    so elites and repeated comparisons never re-animate.
    """

    def __init__(self, scene: PlacedScene, ideal: Genome, *, fps: float = RATER_FPS,
                 error_rate: float = REALISTIC_ERROR_RATE, reference_gap_deg: float = REFERENCE_GAP_DEG,
                 clear_gap_deg: float = CLEAR_GAP_DEG, wrong_target_penalty_deg: float = WRONG_TARGET_PENALTY_DEG,
                 joint_weights: dict = JOINT_WEIGHTS, model: str = "curves"):
        GenomeSpace.from_scene(scene).validate(ideal, "ideal genome")
        if model not in RATER_MODELS:
            raise ValueError(f"rater model must be one of {', '.join(RATER_MODELS)}, got {model!r}")
        if not wrong_target_penalty_deg >= 0:
            raise ValueError(f"wrong_target_penalty_deg must be >= 0, got {wrong_target_penalty_deg!r}")
        if not clear_gap_deg >= 0:
            raise ValueError(f"clear_gap_deg must be >= 0, got {clear_gap_deg!r}")
        _weights(joint_weights)
        self.scene, self.ideal, self.fps = scene, ideal, fps
        self.error_rate, self.reference_gap_deg = float(error_rate), float(reference_gap_deg)
        self.scale_deg = logistic_scale(self.error_rate, self.reference_gap_deg)
        self.clear_gap_deg = float(clear_gap_deg)
        self.wrong_target_penalty_deg = float(wrong_target_penalty_deg)
        self.joint_weights = dict(joint_weights)
        self.model = model
        self._base = scene.base_motion(fps)
        self._ideal_angles = gaze_angles(scene, [ideal], fps, self._base)
        self._ideal_terms = look_terms(self._ideal_angles, self._base.times)
        self._losses: dict[str, float] = {}
        self.animations = 0  # clips actually animated (cache misses)

    def curves(self, genome: Genome) -> GazeResult:
        """The clip's gaze at the rater's fps (not cached; `loss` is)."""
        return animate(self.scene, genome, self.fps, base=self._base)

    def loss(self, genome: Genome) -> float:
        """Degrees from the ideal (the model's distance + wrong-target penalty); lower is better; cached."""
        return float(self.losses([genome])[0])

    def losses(self, genomes) -> np.ndarray:
        """`(N,)` `loss` of each genome; the cache misses are animated together (`gaze_angles`)."""
        genomes = list(genomes)
        keys = [g.content_hash() for g in genomes]
        missing = {k: g for k, g in zip(keys, genomes) if k not in self._losses}
        if missing:
            todo = list(missing.values())
            self.animations += len(todo)
            angles = gaze_angles(self.scene, todo, self.fps, self._base)
            if self.model == "curves":
                distance = curve_distances(angles, self._ideal_angles[0], self.joint_weights)
            else:
                distance = term_distances(look_terms(angles, self._base.times), self._ideal_terms)
            wrong = [wrong_targets(g, self.ideal) for g in todo]
            for k, d, w in zip(missing, distance, wrong):
                self._losses[k] = float(d) + (self.wrong_target_penalty_deg * w if w else 0.0)
        return np.array([self._losses[k] for k in keys])

    def utility(self, genome: Genome) -> float:
        """`-loss(genome)`: higher is better, 0 for the ideal."""
        return -self.loss(genome)

    def error_probability(self, gap_deg: float) -> float:
        """Probability of preferring the worse clip at a loss difference of `gap_deg`."""
        return error_probability(gap_deg, self.scale_deg)

    def compare(self, genome_a: Genome, genome_b: Genome, rng: np.random.Generator) -> str:
        """The vote on a pair shown with `genome_a` left (A) and `genome_b` right (B)."""
        return answer(self.loss(genome_a), self.loss(genome_b), self.scale_deg, self.clear_gap_deg, rng)


def wrong_targets(genome: Genome, ideal: Genome) -> float:
    """The share of the ideal's shifts whose target the genome's shift at the same place does not look
    at (0 or 1 for one shift); a genome of another number of shifts is a ValueError."""
    if genome.n_shifts != ideal.n_shifts:
        raise ValueError(f"a genome of {genome.n_shifts} shifts judged against an ideal of {ideal.n_shifts}")
    return sum(a != b for a, b in zip(genome.targets, ideal.targets)) / ideal.n_shifts


@dataclass(frozen=True)
class IdealDraw:
    """A hidden ideal for benchmarks: `genome`, plus how many random draws were rejected as invisible."""

    genome: Genome
    rejected: int


def random_ideal(scene: PlacedScene, target, rng: np.random.Generator, *, fps: float = RATER_FPS,
                 min_peak_deg: float = 5.0, max_tries: int = 1000) -> IdealDraw:
    """A random valid genome looking at `target` (an index; or a sequence of K indices, one per shift)
    whose behaviour a viewer can see: the head or an eye turns at least `min_peak_deg` somewhere
    (in each shift's own time window, for a sequence): a person's ideal is a gaze, not a character that
    ignores every target. Genes from `GenomeSpace.random_unit`."""
    targets = tuple(int(j) for j in np.atleast_1d(target))
    space = GenomeSpace.from_scene(scene, shifts=len(targets))
    base = scene.base_motion(fps)
    for tries in range(max_tries):
        genome = space.decode(target, space.random_unit(1, rng)[0])
        turn = np.abs(animate(scene, genome, fps, base=base).angles_deg[:, 1:]).max(axis=(1, 2))  # (T,)
        if _visible(turn, base.times, genome, min_peak_deg):
            return IdealDraw(genome, tries)
    raise ValueError(f"no random genome for target {target} turned head or eyes >= {min_peak_deg} deg "
                     f"in {max_tries} draws")


def _visible(turn_deg: np.ndarray, times: np.ndarray, genome: Genome, min_peak_deg: float) -> bool:
    """Whether the head or eye turn `(T,)` reaches `min_peak_deg` in every shift's window (the gaze turns
    nothing outside the windows, so for one shift this is the whole clip's peak)."""
    windows = [(times > s.t_start) & (times < s.t_end) for s in genome.shifts]
    return all(w.any() and turn_deg[w].max() >= min_peak_deg for w in windows)
