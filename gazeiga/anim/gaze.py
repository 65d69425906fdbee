"""The gaze controller (paper section 4, after Unity's Head Look Controller).

Chain order chest -> head -> eyes. Each joint measures the horizontal and vertical angle between its
forward (its look frame's +z, after its parents' gaze rotation; see `gazeiga.anim.motion.GazeRig`) and the vector to the gaze point, so a later joint only
turns by what is still left over. Per joint (eq. 1): a' = sign(a) max(0, |a| - TA),
theta = clamp(BM a', -MA, +MA), applied as w(t) * theta on top of the base animation. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim import geometry, sequence
from gazeiga.anim.genome import JOINT_GROUPS, Genome
from gazeiga.anim.motion import Motion
from gazeiga.anim.placed import PlacedScene


@dataclass(frozen=True)
class Stage:
    """One link of the gaze chain: the genome's joint `group` (its blend, threshold and max) and the rig
    roles it turns. Joints of one stage measure after the same parent pose: both eyes aim at the same
    point from their own positions (vergence). The next stage hangs from the stage's first joint."""

    group: str
    joints: tuple


# The chain, parents first: a new stage (a neck between chest and head) is one entry here.
STAGES = (Stage("chest", ("chest",)), Stage("head", ("head",)), Stage("eye", ("eye_l", "eye_r")))
CURVE_JOINTS = tuple(joint for stage in STAGES for joint in stage.joints)


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk ease 10s^3 - 15s^4 + 6s^5 on [0, 1]: zero velocity and acceleration at both ends,
    the velocity profile of human head and arm movements (Flash & Hogan 1985)."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def timeline_weight(t, t_start: float, t_in: float, t_out: float, t_end: float) -> np.ndarray:
    """(T,) weight: 0 before t_start, eased 0->1 on [t_start, t_in] (switching), 1 on [t_in, t_out]
    (keeping), eased 1->0 on [t_out, t_end] (removing), 0 after. A zero-length ramp is a step."""
    t = np.atleast_1d(np.asarray(t, float))
    w = np.zeros_like(t)
    rising = (t > t_start) & (t < t_in)
    falling = (t > t_out) & (t < t_end)
    w[rising] = min_jerk((t[rising] - t_start) / (t_in - t_start))
    w[(t >= t_in) & (t <= t_out)] = 1.0
    w[falling] = min_jerk((t_end - t[falling]) / (t_end - t_out))
    w[(t <= t_start) | (t >= t_end)] = 0.0  # outside the behaviour the pose is the base pose, exactly
    return w


def joint_response(angle: np.ndarray, threshold: float, blend: float, limit: float) -> np.ndarray:
    """Eq. (1): dead zone, gain, limit. All angles in the same unit (radians here)."""
    beyond = np.sign(angle) * np.maximum(0.0, np.abs(angle) - threshold)
    return np.clip(blend * beyond, -limit, limit)


@dataclass(frozen=True)
class GazeResult:
    """Everything a viewer could see of the gaze, per frame (T frames)."""

    times: np.ndarray          # (T,) s
    weight: np.ndarray         # (T,) timeline weight w(t)
    angles_deg: np.ndarray     # (T, 4, 2) applied (yaw, pitch) of chest, head, eye_l, eye_r
    gaze_point: np.ndarray     # (T, 3) world, m
    eye_position: np.ndarray   # (T, 2, 3) world position of eye_l, eye_r after the gaze
    eye_forward: np.ndarray    # (T, 2, 3) unit forward of eye_l, eye_r after the gaze
    motion: Motion             # base motion with the gaze layered on
    base: Motion               # the base motion alone


def steady_yaw(yaw: np.ndarray, axis: int = 0) -> np.ndarray:
    """Yaw (rad) unwrapped along time (`axis`) and clamped to +-pi: a target passing behind the
    character keeps its side (the turn saturates) instead of flipping from +180 to -180 degrees."""
    return np.clip(np.unwrap(yaw, axis=axis), -np.pi, np.pi)


def apply_gaze(base: Motion, gaze_point: np.ndarray, weight: np.ndarray, genome: Genome) -> GazeResult:
    """Layer the gaze of `genome` on `base` (T frames), aiming at gaze_point (T, 3) with weight (T,):
    the controller's angles (`chain_angles`), each joint turned by its own in its look frame (`base.gaze_rig`:
    the character's left, up and forward carried by that joint's animated pose), on top of its animated
    local rotation; a VRM's eye bones by what its range maps give for their angles (`anim.lookat`)."""
    rig = base.gaze_rig
    applied = chain_angles(base, gaze_point[None], weight[None], [genome])[0]  # (T, joints, 2) rad
    local = base.local.copy()
    for c, joint in enumerate(CURVE_JOINTS):
        j = rig.index(joint)
        moving = np.any(applied[:, c] != 0.0, axis=1)  # dead zone or w = 0: the joint keeps its base pose
        angles = applied[moving, c]
        if rig.eye_ranges is not None and joint in ("eye_l", "eye_r"):    # a VRM's eye bones turn as it says
            angles = rig.eye_ranges.bone_turn(angles, joint == "eye_l")
        turn = rig.look[j] @ geometry.yaw_pitch_rotation(angles[:, 0], angles[:, 1]) @ rig.look[j].T
        local[moving, j] = local[moving, j] @ turn
    motion = base.with_local(local)
    world = motion.world()
    eyes = np.stack([rig.look_frames(world, eye) for eye in ("eye_l", "eye_r")], axis=1)
    return GazeResult(base.times, weight, np.degrees(applied), gaze_point, eyes[..., :3, 3], eyes[..., :3, 2],
                      motion, base)


def animate(scene: PlacedScene, genome: Genome, fps: float, base: Motion | None = None) -> GazeResult:
    """The scene character's motion at `fps` with `genome`'s gaze layered on (every shift in turn,
    `gazeiga.anim.sequence`)."""
    base = scene.base_motion(fps) if base is None else base
    points = np.stack([scene.targets[scene.target_index(s.target)].gaze_point(base.times, s.offset)
                       for s in genome.shifts])
    head = base.gaze_rig.look_frames(base.world(), "head")[:, :3, 3]  # where a direct shift swings about
    gaze_point, weight = sequence.track(base.times, shift_starts(genome), shift_weights(base.times, genome),
                                        points, head)
    return apply_gaze(base, gaze_point, weight, genome)


def shift_weights(times: np.ndarray, genome: Genome) -> np.ndarray:
    """`(K, T)`: each shift's own timeline weight (`timeline_weight`)."""
    return np.stack([timeline_weight(times, *s.times) for s in genome.shifts])


def shift_starts(genome: Genome) -> np.ndarray:
    return np.array([s.t_start for s in genome.shifts])


def gaze_angles(scene: PlacedScene, genomes, fps: float, base: Motion | None = None) -> np.ndarray:
    """`(N, T, 4, 2)` applied (yaw, pitch) in degrees of chest, head, eye_l, eye_r for N genomes at
    once: `animate(scene, g, fps).angles_deg` for each genome, without the full-body motion."""
    base = scene.base_motion(fps) if base is None else base
    genomes = list(genomes)
    n, times = len(genomes), base.times
    head = base.gaze_rig.look_frames(base.world(), "head")
    n_shifts = max((g.n_shifts for g in genomes), default=1)
    points = np.empty((n, n_shifts, len(times), 3))
    for target in scene.targets:  # one path evaluation per target, offsets batched
        poses = None
        for k in range(n_shifts):
            rows = [r for r, g in enumerate(genomes) if g.n_shifts > k and g.shifts[k].target == target.name]
            if rows:
                poses = target.pose(times) if poses is None else poses
                offsets = np.array([genomes[r].shifts[k].offset for r in rows], float)
                points[rows, k] = np.einsum("tij,nj->nti", poses[:, :3, :3], offsets) + poses[None, :, :3, 3]
    gaze_point, weight = np.empty((n, len(times), 3)), np.empty((n, len(times)))
    for r, g in enumerate(genomes):  # the head's position: where a direct shift swings about
        gaze_point[r], weight[r] = sequence.track(times, shift_starts(g), shift_weights(times, g),
                                                  points[r, :g.n_shifts], head[:, :3, 3])
    return np.degrees(chain_angles(base, gaze_point, weight, genomes))


def chain_angles(base: Motion, gaze_point: np.ndarray, weight: np.ndarray, genomes) -> np.ndarray:
    """The controller (eq. 1 down the chain `STAGES`): `(N, T, len(CURVE_JOINTS), 2)` applied (yaw, pitch)
    in radians of each curve joint, for N genomes aiming at `gaze_point (N, T, 3)` with `weight (N, T)`.

    Each joint measures the target in its look frame after its parents' turns, so it turns only by what
    is left over. Turning a joint turns everything below it rigidly, so a stage's look frames are the
    turned parent's frame times the base pose's parent-to-joint transform (exactly what forward
    kinematics of the whole turned skeleton would give, at the cost of a few 4x4 products)."""
    genomes = list(genomes)
    n, n_frames = len(genomes), len(base.times)
    world, rig = base.world(), base.gaze_rig
    angles = np.zeros((n, n_frames, len(CURVE_JOINTS), 2))
    if n == 0:
        return angles
    parent = parent_base = None
    for stage in STAGES:
        g = JOINT_GROUPS.index(stage.group)
        own = np.stack([rig.look_frames(world, joint) for joint in stage.joints], axis=1)  # (T, k, 4, 4)
        if parent is None:
            frames = np.broadcast_to(own, (n,) + own.shape)                            # (N, T, k, 4, 4)
        else:
            frames = parent[:, :, None] @ (np.linalg.inv(parent_base)[:, None] @ own)[None]
        rotation, position = frames[..., :3, :3], frames[..., :3, 3]
        to_target = np.einsum("ntkji,ntkj->ntki", rotation, gaze_point[:, :, None] - position)  # into the look frames
        yaw, pitch = geometry.yaw_pitch_of(to_target)
        yaw = steady_yaw(yaw, axis=1)
        shape = (n, 1, 1)
        blend, threshold, limit = (np.array([getattr(genome, name)[g] for genome in genomes], float).reshape(shape)
                                   for name in ("blend", "threshold", "max"))
        threshold, limit = np.radians(threshold), np.radians(limit)
        applied = weight[:, :, None, None] * np.stack(
            [joint_response(a, threshold, blend, limit) for a in (yaw, pitch)], axis=-1)  # (N, T, k, 2)
        for k, joint in enumerate(stage.joints):
            angles[:, :, CURVE_JOINTS.index(joint)] = applied[:, :, k]
        turn = np.zeros((n, n_frames, 4, 4))  # the turned first joint is the next stage's parent frame
        turn[..., :3, :3] = geometry.yaw_pitch_rotation(applied[:, :, 0, 0], applied[:, :, 0, 1])
        turn[..., 3, 3] = 1.0
        parent, parent_base = frames[:, :, 0] @ turn, own[:, 0]
    return angles
