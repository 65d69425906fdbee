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
from gazeiga.anim.base import base_motion
from gazeiga.anim.genome import JOINT_GROUPS, Genome
from gazeiga.anim.motion import Motion
from gazeiga.anim.scene import Scene

# Stages in chain order: (joint group of the genome, joints it turns). Joints of one stage measure
# after the same parent pose: both eyes aim at the same point from their own positions (vergence).
STAGES = (("chest", ("chest",)), ("head", ("head",)), ("eye", ("eye_l", "eye_r")))
CURVE_JOINTS = tuple(joint for _, joints in STAGES for joint in joints)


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
    """Layer the gaze of `genome` on `base` (T frames), aiming at gaze_point (T, 3) with weight (T,).
    Each joint measures in its look frame (`base.gaze_rig`: the character's left, up and forward carried
    by that joint's animated pose) and turns in it, on top of its animated local rotation."""
    rig = base.gaze_rig
    local = base.local.copy()
    angles = np.zeros((len(base.times), len(CURVE_JOINTS), 2))
    for group, joints in STAGES:
        world = base.with_local(local).world()
        g = JOINT_GROUPS.index(group)
        threshold, limit = np.radians([genome.threshold[g], genome.max[g]])
        for joint in joints:
            j, frame = rig.index(joint), rig.look_frames(world, joint)
            rotation, position = frame[:, :3, :3], frame[:, :3, 3]
            to_target = np.einsum("tji,tj->ti", rotation, gaze_point - position)  # into the joint's look frame
            yaw, pitch = geometry.yaw_pitch_of(to_target)
            applied = weight[:, None] * np.stack(
                [joint_response(a, threshold, genome.blend[g], limit) for a in (steady_yaw(yaw), pitch)], axis=1)
            moving = np.any(applied != 0.0, axis=1)  # dead zone or w = 0: the joint keeps its base pose
            turn = rig.look[j] @ geometry.yaw_pitch_rotation(applied[moving, 0], applied[moving, 1]) @ rig.look[j].T
            local[moving, j] = local[moving, j] @ turn
            angles[:, CURVE_JOINTS.index(joint)] = np.degrees(applied)
    motion = base.with_local(local)
    world = motion.world()
    eyes = np.stack([rig.look_frames(world, eye) for eye in ("eye_l", "eye_r")], axis=1)
    return GazeResult(base.times, weight, angles, gaze_point, eyes[..., :3, 3], eyes[..., :3, 2], motion, base)


def animate(scene: Scene, genome: Genome, fps: float, base: Motion | None = None) -> GazeResult:
    """The scene character's motion at `fps` with `genome`'s gaze layered on (every shift in turn,
    `gazeiga.anim.sequence`)."""
    base = base_motion(scene, fps) if base is None else base
    points = np.stack([scene.targets[scene.target_index(s.target)].gaze_point(base.times, s.offset)
                       for s in genome.shifts])
    centre = None if genome.n_shifts == 1 else base.gaze_rig.look_frames(base.world(), "head")[:, :3, 3]
    gaze_point, weight = sequence.track(base.times, shift_starts(genome), shift_weights(base.times, genome),
                                        points, centre)
    return apply_gaze(base, gaze_point, weight, genome)


def shift_weights(times: np.ndarray, genome: Genome) -> np.ndarray:
    """`(K, T)`: each shift's own timeline weight (`timeline_weight`)."""
    return np.stack([timeline_weight(times, *s.times) for s in genome.shifts])


def shift_starts(genome: Genome) -> np.ndarray:
    return np.array([s.t_start for s in genome.shifts])


def gaze_angles(scene: Scene, genomes, fps: float, base: Motion | None = None) -> np.ndarray:
    """`(N, T, 4, 2)` applied (yaw, pitch) in degrees of chest, head, eye_l, eye_r for N genomes at
    once: `animate(scene, g, fps).angles_deg` for each genome, without the full-body motion.

    Only the gaze chain matters for the angles, so each stage's world transforms come from the
    previous stage's rotated joint times a fixed base-pose relative transform (chest -> head,
    head -> eye), instead of forward kinematics of the whole skeleton for every stage and genome.
    """
    base = base_motion(scene, fps) if base is None else base
    genomes = list(genomes)
    n, times = len(genomes), base.times
    world, rig = base.world(), base.gaze_rig
    chest, head = rig.look_frames(world, "chest"), rig.look_frames(world, "head")
    eyes = np.stack([rig.look_frames(world, eye) for eye in ("eye_l", "eye_r")], axis=1)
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
    params = {name: np.array([getattr(g, name) for g in genomes], float).reshape(n, 3)
              for name in ("blend", "threshold", "max")}
    relative = {"head": np.linalg.inv(chest) @ head, "eye": np.linalg.inv(head)[:, None] @ eyes}
    angles = np.zeros((n, len(times), len(CURVE_JOINTS), 2))
    parent = np.broadcast_to(chest, (n, len(times), 4, 4))  # the chest's own look frame (unturned)
    for group, joints in STAGES:
        g = JOINT_GROUPS.index(group)
        if group == "chest":
            frames = parent[:, :, None]                                       # (N, T, 1, 4, 4)
        elif group == "head":
            frames = (parent @ relative["head"])[:, :, None]
        else:
            frames = parent[:, :, None] @ relative["eye"][None]               # (N, T, 2, 4, 4)
        rotation, position = frames[..., :3, :3], frames[..., :3, 3]
        to_target = np.einsum("ntkji,ntkj->ntki", rotation, gaze_point[:, :, None] - position)
        yaw, pitch = geometry.yaw_pitch_of(to_target)
        yaw = steady_yaw(yaw, axis=1)
        shape = (n, 1, 1)
        threshold, limit = np.radians(params["threshold"][:, g]).reshape(shape), np.radians(params["max"][:, g]).reshape(shape)
        blend = params["blend"][:, g].reshape(shape)
        applied = weight[:, :, None, None] * np.stack(
            [joint_response(a, threshold, blend, limit) for a in (yaw, pitch)], axis=-1)  # (N, T, k, 2)
        for k, joint in enumerate(joints):
            angles[:, :, CURVE_JOINTS.index(joint)] = np.degrees(applied[:, :, k])
        if group != "eye":  # the turned joint is the next stage's parent frame
            turn = np.zeros((n, len(times), 4, 4))
            turn[..., :3, :3] = geometry.yaw_pitch_rotation(applied[:, :, 0, 0], applied[:, :, 0, 1])
            turn[..., 3, 3] = 1.0
            parent = frames[:, :, 0] @ turn
    return angles
