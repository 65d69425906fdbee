"""The gaze controller with several shifts (`gazeiga.anim.sequence`): ordered shifts, a return to the
base motion between separated ones, a direct swing between overlapping ones, no jump anywhere."""

import numpy as np
import pytest

from gazeiga.anim.gaze import CURVE_JOINTS, animate, apply_gaze, min_jerk, shift_weights
from gazeiga.anim.genome import Genome, Shift
from gazeiga.anim.placed import place
from gazeiga.anim.sequence import current_shift, swing, track
from gazeiga.formats.scene_toml import parse_scene
from gazeiga.ga.space import GenomeSpace

FPS = 30
MIN_JERK_PEAK_SLOPE = 1.875   # max of d/ds (10 s^3 - 15 s^4 + 6 s^5), at s = 1/2

# He stands (his idle sway turns his head by under IDLE_DEG a frame); two markers stand still, one
# ahead to his left, one ahead to his right: nearly every change of an angle is the controller's own.
IDLE_DEG = 0.05
STILL = {
    "name": "still", "duration_s": 6.0,
    "camera": {"position": [0.0, 1.6, 4.0], "look_at": [0.0, 1.4, 0.0], "yfov_deg": 50.0},
    "character": {"path": [{"t": 0.0, "position": [0.0, 0.0, 0.0]}]},
    "target": [{"name": name, "body": "marker", "size": [0.3, 2.0, 0.3], "color": [1.0, 0.5, 0.0],
                "offset_min": [0.0, 1.6, 0.0], "offset_max": [0.0, 1.6, 0.0], "path": [{"t": 0.0, "position": p}]}
               for name, p in (("left", [3.0, 0.0, 4.0]), ("right", [-3.0, 0.0, 4.0]))],
}
EYES_ONLY = {"blend": (1.0, 0.0, 0.0), "threshold": (0.0, 0.0, 0.0), "max": (45.0, 75.0, 40.0)}
WHOLE_CHAIN = {"blend": (1.0, 0.6, 0.3), "threshold": (0.0, 4.0, 10.0), "max": (45.0, 60.0, 30.0)}


@pytest.fixture(scope="module")
def still():
    return place(parse_scene(STILL, "still.toml"))


def sequence(times_a, times_b, how=EYES_ONLY, targets=("left", "right"), offsets=((0.0, 1.6, 0.0),) * 2):
    return Genome((Shift(targets[0], offsets[0], *times_a), Shift(targets[1], offsets[1], *times_b)),
                  how["blend"], how["threshold"], how["max"])


def direction_deg(scene, name):
    """Horizontal angle of a marker from his head, degrees (positive: to his left)."""
    p = scene.targets[scene.target_index(name)].path.position(np.zeros(1))[0]
    return np.degrees(np.arctan2(p[0], p[2]))


def eye_bound_deg(scene, genome, removal_s, switch_s):
    """Per-frame bound of an eye's applied angle in the still scene, set by the limits: the applied
    angle is W phi, |phi| <= MA, and phi swings by at most the angle between the markers; with W' and
    W times the swing's share both bounded by the two ramps' steepest slopes."""
    omega = abs(direction_deg(scene, "left") - direction_deg(scene, "right"))
    slopes = MIN_JERK_PEAK_SLOPE * (1.0 / removal_s + 1.0 / switch_s)
    return (genome.max[0] + omega) * slopes / FPS + IDLE_DEG


DIRECT = ((0.5, 1.2, 2.4, 3.2), (2.6, 3.4, 4.6, 5.2))     # the switch to "right" overlaps the removal
SEPARATED = ((0.5, 1.2, 2.0, 2.7), (3.2, 3.9, 4.6, 5.3))  # back to the base motion in between
SAME_RAMP = ((0.5, 1.2, 2.4, 3.2), (2.4, 3.2, 4.6, 5.2))  # the switch takes exactly the removal's interval


def test_in_the_still_scene_his_head_hardly_moves(still):
    base = still.base_motion(FPS)
    head = base.world()[:, base.skeleton.index("head"), :3, :3]
    cos = (np.einsum("tij,tij->t", head[1:], head[:-1]) - 1.0) / 2.0
    assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() < IDLE_DEG


@pytest.mark.parametrize("times", [DIRECT, SEPARATED, SAME_RAMP])
def test_no_frame_jumps_beyond_the_bound_set_by_the_limits(still, times):
    genome = sequence(*times)
    result = animate(still, genome, FPS)
    eyes = result.angles_deg[:, 2:]
    bound = eye_bound_deg(still, genome, times[0][3] - times[0][2], times[1][1] - times[1][0])
    steps = np.abs(np.diff(eyes, axis=0)).max()
    assert 0.5 < steps <= bound, (steps, bound)  # the eyes do move, and never faster than the bound
    assert np.abs(eyes).max() <= genome.max[0] + 1e-9


def test_the_bound_catches_a_jump(still):
    """The same sequence with the gaze point switched at once at the next t_start (no swing) and the
    weight the larger of the two: a jump of nearly the markers' angle, which the bound must refuse."""
    genome = sequence(*DIRECT)
    base = still.base_motion(FPS)
    w = shift_weights(base.times, genome)
    points = np.stack([still.targets[still.target_index(s.target)].gaze_point(base.times, s.offset) for s in genome.shifts])
    now = current_shift(base.times, [s.t_start for s in genome.shifts])
    naive = apply_gaze(base, points[now, np.arange(len(now))], w.max(axis=0), genome)
    bound = eye_bound_deg(still, genome, DIRECT[0][3] - DIRECT[0][2], DIRECT[1][1] - DIRECT[1][0])
    assert np.abs(np.diff(naive.angles_deg[:, 2:], axis=0)).max() > 2 * bound


@pytest.mark.parametrize("times", [DIRECT, SEPARATED])
def test_no_jump_at_any_transition_along_the_whole_chain(scene, times):
    """The crossing (everything moves) with chest, head and eyes: refine the frame rate 8 times and
    the largest per-frame step shrinks with it (a jump would stay as large as it is)."""
    genome = sequence(*times, how=WHOLE_CHAIN, targets=("car", "pedestrian"),
                      offsets=((0.0, 0.9, 0.4), (0.0, 1.6, 0.0)))
    coarse, fine = (np.abs(np.diff(animate(scene, genome, fps).angles_deg, axis=0)).max(axis=(0, 2))
                    for fps in (FPS, 8 * FPS))
    assert np.all(fine <= coarse / 8 * 1.5), (coarse, fine)


def test_separated_shifts_return_to_the_base_pose_in_between(still):
    genome = sequence(*SEPARATED, how=WHOLE_CHAIN)
    result = animate(still, genome, FPS)
    between = (result.times >= SEPARATED[0][3]) & (result.times <= SEPARATED[1][0])
    assert between.sum() >= 10 and np.all(result.weight[between] == 0.0)
    assert np.array_equal(result.motion.local[between], result.base.local[between])


def test_outside_an_overlap_each_shift_is_the_papers_controller(still):
    """Away from the handover a sequence is exactly its shifts' one-shift genomes."""
    genome = sequence(*DIRECT, how=WHOLE_CHAIN)
    result = animate(still, genome, FPS)
    for k, shift in enumerate(genome.shifts):
        alone = animate(still, Genome((shift,), genome.blend, genome.threshold, genome.max), FPS)
        mine = (result.times < DIRECT[1][0]) if k == 0 else (result.times > DIRECT[0][3])
        np.testing.assert_allclose(result.angles_deg[mine], alone.angles_deg[mine], atol=1e-9)
        np.testing.assert_allclose(result.gaze_point[mine], alone.gaze_point[mine], atol=1e-12)


def test_a_direct_shift_sweeps_from_one_target_to_the_next_without_looking_ahead(still):
    genome = sequence(*SAME_RAMP, how=EYES_ONLY)
    result = animate(still, genome, FPS)
    handover = (result.times > SAME_RAMP[1][0]) & (result.times < SAME_RAMP[0][3])
    np.testing.assert_allclose(result.weight[handover], 1.0, atol=1e-12)  # never towards the base motion
    yaw = result.angles_deg[handover, 2, 0]
    assert np.all(np.diff(yaw) < 0)  # from the left marker straight to the right one
    left, right = direction_deg(still, "left"), direction_deg(still, "right")
    assert right - 1.0 < yaw.min() < yaw.max() < left + 1.0


def test_a_later_switch_lets_the_weight_dip_continuously(still):
    """The further the next switch starts into the removal, the lower W sinks, down to the separated
    case; W never exceeds 1 (the order keeps the switch ramp below the removal's complement)."""
    lows = []
    for start in (2.4, 2.7, 3.0, 3.19, 3.2):
        genome = sequence((0.5, 1.2, 2.4, 3.2), (start, start + 0.8, 4.6, 5.2))
        w = animate(still, genome, FPS).weight
        assert w.max() <= 1.0
        lows.append(w[(np.arange(len(w)) / FPS > 2.4) & (np.arange(len(w)) / FPS < 4.0)].min())
    assert lows[0] == pytest.approx(1.0) and all(a > b for a, b in zip(lows, lows[1:-1])) and lows[-1] == 0.0


def test_eyes_converge_on_the_current_point(still):
    genome = sequence(*DIRECT, how=EYES_ONLY)
    result = animate(still, genome, FPS)
    full = result.weight > 1.0 - 1e-12
    to_point = result.gaze_point[:, None, :] - result.eye_position
    to_point /= np.linalg.norm(to_point, axis=2, keepdims=True)
    error = np.degrees(np.arccos(np.clip((to_point * result.eye_forward).sum(axis=2), -1.0, 1.0)))
    assert full.sum() > 30 and error[full].max() < 0.5
    assert np.abs(result.angles_deg[full, 2, 0] - result.angles_deg[full, 3, 0]).max() > 0.1  # vergence


def test_swing_turns_on_the_great_circle_and_keeps_the_distance_linear():
    centre = np.zeros((5, 3))
    a, b = np.tile([0.0, 0.0, 2.0], (5, 1)), np.tile([4.0, 0.0, 0.0], (5, 1))
    s = np.linspace(0, 1, 5)
    p = swing(centre, a, b, s)
    np.testing.assert_allclose(p[0], a[0], atol=1e-12) and np.testing.assert_allclose(p[-1], b[0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 2.0 + 2.0 * s, atol=1e-12)
    np.testing.assert_allclose(np.degrees(np.arctan2(p[:, 0], p[:, 2])), 90.0 * s, atol=1e-9)
    behind = swing(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.0, -1.0]]), np.array([0.5]))
    np.testing.assert_allclose(np.abs(behind[0]), [1.0, 0.0, 0.0], atol=1e-12)  # through the horizontal


def test_one_shift_is_returned_as_it_is():
    t = np.linspace(0, 6, 61)
    w = min_jerk((t[None] - 1.0) / 2.0)
    points = np.random.default_rng(3).normal(size=(1, 61, 3))
    point, weight = track(t, [1.0], w, points, None)
    assert np.array_equal(point, points[0]) and np.array_equal(weight, w[0])


def test_random_sequences_stay_finite_within_limits_and_in_order(scene):
    space = GenomeSpace.from_scene(scene, shifts=3)
    rng = np.random.default_rng(5)
    for u in space.random_unit(20, rng):
        targets = rng.choice(space.n_targets, size=3, replace=False)
        genome = space.decode(targets, u)
        result = animate(scene, genome, 10)
        assert np.all(np.isfinite(result.angles_deg)) and np.all((result.weight >= 0) & (result.weight <= 1))
        limits = np.array([genome.max[2], genome.max[1], genome.max[0], genome.max[0]])
        assert np.all(np.abs(result.angles_deg) <= limits[None, :, None] + 1e-9)
        assert CURVE_JOINTS == ("chest", "head", "eye_l", "eye_r")
