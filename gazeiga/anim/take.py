"""A motion take (a BVH's skeleton and frames) as a source of base motion: its units, its axes, its
gaze rig, where it stands in the scene, and its frames resampled to any times. Pure numpy; the
reader (`gazeiga.formats.bvh_reader`) hands this module a `Take`.

Placement: the take's up (hips to head, averaged over the take) becomes +y; its forward at the start
of the scene's window becomes the scene's `heading_deg`; the floor under its hips there becomes
`position`. The floor is the lowest any joint or bone end comes in the whole take.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import REFERENCE_HEIGHT_M, GazeRig, Motion, Skeleton, forward_kinematics, humanoid
from gazeiga.anim.rig import build_rig, file_up, map_joints
from gazeiga.anim.trajectory import Trajectory
from gazeiga.errors import MotionError

# The units a take may be in, tried in this order: the first that makes him 1.4-2.1 m tall wins.
KNOWN_UNITS = (("metres", 1.0), ("centimetres", 0.01), ("CMU's unit (0.056444 m)", 0.056444),
               ("inches", 0.0254), ("millimetres", 0.001), ("decimetres", 0.1))
STANDING_M = (1.4, 2.1)
SCALED_M = (0.5, 2.5)            # a `scale` the scene gives must leave him this tall
# The head joint's height as a share of the standing height: the procedural man's (neck top).
HEAD_SHARE = float(humanoid().offsets[:5, 1].sum() / REFERENCE_HEIGHT_M)
STANDING_QUANTILE = 0.9         # his head this high or lower 90% of the time: standing (a take may crouch)
GROUND_SMOOTHING_S = 1.0         # the ground path (follow camera, close-up) averages out the gait's sway
FRAME_SLACK = 0.01              # frames: a rounded frame time's drift over a long take stays well inside it
VIRTUAL_EYES = ("gazeiga:eye_l", "gazeiga:eye_r")


@dataclass(frozen=True)
class Take:
    """A take as read: the file's skeleton (offsets and ends in the file's units), the frame time, and
    per frame each joint's local rotation (N, J, 3, 3) and translation (N, J, 3) (its offset, or its
    position channels where it has them). first_frame: 1 when frame 0 is a reference pose."""

    skeleton: Skeleton
    frame_time_s: float
    rotations: np.ndarray
    translations: np.ndarray
    source: str = ""
    first_frame: int = 0
    source_digest: str = ""     # sha256 of the file's bytes

    @property
    def n_frames(self) -> int:
        return len(self.rotations)

    @property
    def duration_s(self) -> float:
        """From the first animated frame to the last."""
        return (self.n_frames - 1 - self.first_frame) * self.frame_time_s

    def frame_position(self, times) -> np.ndarray:
        """(T,) fractional frame index of times (T,) s from the first animated frame; exact frames stay exact."""
        f = np.asarray(times, float) / self.frame_time_s + self.first_frame
        f = np.where(np.abs(f - np.round(f)) < 1e-6, np.round(f), f)
        return np.clip(f, self.first_frame, self.n_frames - 1)

    def at(self, times) -> tuple[np.ndarray, np.ndarray]:
        """(rotations (T, J, 3, 3), translations (T, J, 3)) at times (T,) s from the first animated
        frame: rotations slerped and translations lerped between frames; on a frame, its own values."""
        f = self.frame_position(times)
        i0 = np.floor(f).astype(int)
        i1 = np.minimum(i0 + 1, self.n_frames - 1)
        frac = f - i0
        rot = self.rotations[i0].copy()
        moving = frac > 0
        if moving.any():
            rot[moving] = geometry.slerp(self.rotations[i0[moving]], self.rotations[i1[moving]],
                                         np.broadcast_to(frac[moving, None], (int(moving.sum()), self.skeleton.n_joints)))
        trans = self.translations[i0] + frac[:, None, None] * (self.translations[i1] - self.translations[i0])
        return rot, trans


def reference_pose_frame(rotations: np.ndarray, round_first: bool = True) -> int:
    """1 if frame 0 is a reference pose (a T-pose before the take, as in CMU's MotionBuilder-friendly
    release): its angles are whole degrees (`round_first`, the reader knows), and its step to frame 1
    is over 20 degrees and ten times the take's median frame-to-frame step; else 0."""
    if len(rotations) < 4 or not round_first:
        return 0
    steps = _step_deg(rotations[:-1], rotations[1:])        # (N - 1,) largest joint change per step
    return int(steps[0] > 20.0 and steps[0] > 10.0 * np.median(steps[1:]))


def _step_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    trace = np.einsum("njik,njik->nj", a, b)                 # trace(a^T b)
    return np.degrees(np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))).max(axis=1)


@dataclass(frozen=True)
class Placement:
    """Where a scene puts its take or mesh character (its [character] keys, plain data): the window's
    start in the take (s), his ground position (m) and heading (deg) there, the gaze joints the scene
    names (role -> joint name, None: found), file units -> metres (None: found from his height); for a
    mesh character its clip and eyes (None: the defaults of `gazeiga.anim.character.place_character`) and
    how far to move added eyes from where they are found."""

    start_s: float = 0.0
    position: tuple = (0.0, 0.0, 0.0)
    heading_deg: float = 0.0
    joints: dict | None = None
    scale: float | None = None
    clip: str | None = None
    eyes: str | None = None
    eyes_offset_m: tuple = (0.0, 0.0, 0.0)   # eyes = "add": each eye moved out, up, forward
    path: object = None          # a mesh character's Trajectory: its clip (a walk cycle in place) carried along it
    face_forward: tuple | None = None   # a mesh character's face forward in its head's frame (None: derived)


@dataclass(frozen=True)
class TakeSource:
    """A take placed in a scene: sample(times) gives the base Motion (metres, scene axes)."""

    take: Take
    skeleton: Skeleton         # in metres, with virtual eyes appended when the take has none
    rig: GazeRig
    scale: float               # file units -> metres
    scale_how: str
    height_m: float            # standing height
    placement: np.ndarray      # (4, 4) the take's (scaled) frame -> scene world
    start_s: float
    ground: Trajectory         # his ground position and heading, times from the window's start
    up_file: np.ndarray        # (3,) the take's up and forward at the window's start, in the file's axes
    forward_file: np.ndarray
    mover: int = 0             # the joint whose path places him (`moving_joint`): the pelvis under a static root

    def native_times(self, duration_s: float) -> np.ndarray:
        """(K,) scene times of the take's own frames within [0, duration_s]. A frame within a hundredth
        of a frame of the window's ends is in it (at its own time, so it samples as itself): a file's
        frame time is rounded (`0.0083333` for 120 fps), so the frame at start_s = 1 s falls 4 us before it."""
        dt, first = self.take.frame_time_s, self.take.first_frame
        k = np.arange(first, self.take.n_frames)
        t = (k - first) * dt - self.start_s
        slack = FRAME_SLACK * dt
        return t[(t >= -slack) & (t <= duration_s + slack)]

    def frames_of(self, times) -> np.ndarray:
        """(T,) the take's frame numbers at scene times that fall on its frames."""
        return np.round(self.take.frame_position(self.start_s + np.asarray(times, float))).astype(int)

    def sample(self, times) -> Motion:
        """The base Motion at scene times (T,): rotations slerped, translations lerped between frames."""
        times = np.asarray(times, float)
        rot, trans = self.take.at(self.start_s + times)
        trans = self.scale * trans
        n, extra = len(times), self.skeleton.n_joints - self.take.skeleton.n_joints
        if extra:   # the virtual eyes: fixed in the head, unturned
            rot = np.concatenate([rot, np.broadcast_to(np.eye(3), (n, extra, 3, 3))], axis=1)
            trans = np.concatenate([trans, np.broadcast_to(self.skeleton.offsets[-extra:], (n, extra, 3))], axis=1)
        root = self.ground.transforms(times)
        hips = np.linalg.inv(root) @ self.placement @ geometry.rigid(rot[:, 0], trans[:, 0])
        rot[:, 0], trans[:, 0] = hips[:, :3, :3], hips[:, :3, 3]
        return Motion(self.skeleton, times, root, rot, trans, self.rig)


def take_world(take: Take) -> np.ndarray:
    """(N, J, 4, 4) world transforms of every frame in the take's own units and axes."""
    n = take.n_frames
    return forward_kinematics(take.skeleton, np.broadcast_to(np.eye(4), (n, 4, 4)), take.rotations, take.translations)


def place_take(take: Take, *, duration_s: float, start_s: float = 0.0, position=(0.0, 0.0, 0.0),
               heading_deg: float = 0.0, joints: dict | None = None, scale: float | None = None,
               rest_rotations: np.ndarray | None = None) -> TakeSource:
    """Map the take's skeleton, find its units and axes, and place its window [start_s, start_s +
    duration_s] in the scene. rest_rotations: (J, 3, 3) the joints' rest local rotations when they are
    not the identity (a character's, as `gazeiga.anim.retarget` gives; a BVH's are), for where the face
    points. MotionError (one line) when the take is too short or cannot be mapped."""
    if start_s + duration_s > take.duration_s + 1e-6:
        raise MotionError(f"the take is {take.duration_s:.2f} s long ({take.n_frames - take.first_frame} frames at "
                          f"{1 / take.frame_time_s:g} fps) but the scene needs {start_s:g} + {duration_s:g} s; "
                          "shorten duration_s or start_s, or use a longer take")
    sk = take.skeleton
    world = take_world(take)[take.first_frame:]
    mapping, how = map_joints(sk, joints)
    rest_rotations = np.eye(3)[None].repeat(sk.n_joints, 0) if rest_rotations is None else rest_rotations
    rest = forward_kinematics(sk, np.eye(4)[None], np.asarray(rest_rotations, float)[None],
                              np.median(take.translations, axis=0)[None])[0]
    mover = moving_joint(take)
    rig, axes = build_rig(world, sk, mapping, how, rest, world[:, mover, :3, 3], take.frame_time_s)
    up = file_up(axes[:, :, 1])
    floor = _floor(world, sk, up)
    head_raw = float(np.quantile(world[:, rig.index("head"), :3, 3] @ up - floor, STANDING_QUANTILE))
    scale, scale_how = _scale(head_raw / HEAD_SHARE, scale)
    height = head_raw / HEAD_SHARE * scale
    k0 = int(round(start_s / take.frame_time_s))
    forward = _start_forward(axes, up, k0, take.frame_time_s)
    align = geometry.rot_y(np.radians(heading_deg)) @ np.stack([np.cross(up, forward), up, forward]).astype(float)
    hips = world[k0, mover, :3, 3]
    under = hips - (hips @ up - floor) * up
    placement = geometry.rigid(align, np.asarray(position, float) - align @ (scale * under))
    ground = _ground(world[:, mover], axes, placement, scale, take.frame_time_s, start_s)
    skeleton, rig = _in_metres(sk, rig, scale, height)
    return TakeSource(take, skeleton, rig, scale, scale_how, height, placement, float(start_s), ground, up, forward, mover)


def placed(take: Take, placement: Placement, duration_s: float) -> TakeSource:
    """`place_take` with a scene's `Placement`."""
    return place_take(take, duration_s=duration_s, start_s=placement.start_s, position=placement.position,
                      heading_deg=placement.heading_deg, joints=placement.joints, scale=placement.scale)


def _floor(world: np.ndarray, skeleton: Skeleton, up: np.ndarray) -> float:
    """The lowest height along `up` of any joint or bone end over the take (its feet's lowest)."""
    heights = world[:, :, :3, 3] @ up
    if skeleton.ends is not None:
        ends = geometry.apply(world, np.broadcast_to(skeleton.ends, world.shape[:2] + (3,)))
        heights = np.minimum(heights, ends @ up)
    return float(heights.min())


def _scale(raw_height: float, given: float | None) -> tuple[float, str]:
    """(metres per file unit, how it was decided) for a take raw_height units tall."""
    if given is not None:
        metres = raw_height * given
        if not SCALED_M[0] <= metres <= SCALED_M[1]:
            raise MotionError(f"scale = {given:g} makes him {metres:.2f} m tall (the take is {raw_height:.4g} units); "
                              f"give a scale that makes him {SCALED_M[0]}-{SCALED_M[1]} m tall, about "
                              f"{1.75 / raw_height:.4g}, or leave scale out")
        return given, "given in the scene"
    for name, metres in KNOWN_UNITS:
        if STANDING_M[0] <= raw_height * metres <= STANDING_M[1]:
            return metres, f"{name}: that makes him {raw_height * metres:.2f} m tall"
    return 1.75 / raw_height, f"no known unit makes him {STANDING_M[0]}-{STANDING_M[1]} m tall: scaled to 1.75 m"


def _start_forward(axes: np.ndarray, up: np.ndarray, k0: int, dt: float) -> np.ndarray:
    """His horizontal forward (3,) at frame k0, averaged over the half second around it."""
    half = max(1, int(round(0.25 / dt)))
    f = axes[max(0, k0 - half):k0 + half + 1, :, 2].mean(axis=0)
    f = f - (f @ up) * up
    if np.linalg.norm(f) < 1e-6:
        raise MotionError("the take's forward is straight up or down at the scene's start; check start_s")
    return geometry.unit(f)


def moving_joint(take: Take) -> int:
    """The joint whose path places and follows him: the root (joint 0), unless its translation never
    changes while a joint below it moves (a static node above the hips: a glTF character's armature,
    some exporters' `root`); then the moving joint nearest the root."""
    moves = np.ptp(take.translations, axis=0).max(axis=1) > 0.0
    if moves[0] or not moves.any():
        return 0
    return min(np.flatnonzero(moves), key=lambda j: len(take.skeleton.ancestors(int(j))))


def _ground(mover, axes, placement, scale, dt, start_s) -> Trajectory:
    """His ground position (under the moving joint, world transforms (N, 4, 4)) and heading at every
    frame, in the scene, smoothed over GROUND_SMOOTHING_S so the gait's sway and twist do not shake the
    camera."""
    hips = geometry.apply(placement, scale * mover[:, :3, 3])
    hips[:, 1] = 0.0
    forward = axes[:, :, 2] @ placement[:3, :3].T
    heading = np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))
    width = max(1, int(round(GROUND_SMOOTHING_S / dt)) | 1)
    times = np.arange(len(hips)) * dt - start_s
    return Trajectory.build(times, _box(hips, width), np.degrees(_box(heading[:, None], width)[:, 0]))


def _box(values: np.ndarray, width: int) -> np.ndarray:
    """Moving average over `width` frames (odd), the ends padded with the end values."""
    pad = width // 2
    padded = np.concatenate([np.repeat(values[:1], pad, 0), values, np.repeat(values[-1:], pad, 0)])
    cumulative = np.concatenate([np.zeros((1, values.shape[1])), np.cumsum(padded, axis=0)])
    return (cumulative[width:] - cumulative[:-width]) / width


def _in_metres(sk: Skeleton, rig: GazeRig, scale: float, height_m: float) -> tuple[Skeleton, GazeRig]:
    """The skeleton in metres; when it has no eye joints, virtual ones in the head where the procedural
    man's eyes are (in the head's look frame, for his height), looking where the head looks."""
    ends = None if sk.ends is None else sk.ends * scale
    skeleton = Skeleton(sk.names, sk.parents, sk.offsets * scale, ends)
    if "eye_l" in rig.joints:
        return skeleton, rig
    man = humanoid(height_m)
    head = rig.index("head")
    eyes = man.offsets[man.indices("eye_l", "eye_r")] @ rig.look[head].T
    ends = np.concatenate([skeleton.ends if skeleton.ends is not None else np.zeros_like(skeleton.offsets),
                           np.zeros((2, 3))])
    skeleton = Skeleton(sk.names + VIRTUAL_EYES, sk.parents + (head, head), np.concatenate([skeleton.offsets, eyes]),
                        ends)
    look = np.concatenate([rig.look, rig.look[[head, head]]])
    joints = {**rig.joints, "eye_l": sk.n_joints, "eye_r": sk.n_joints + 1}
    how = {**(rig.how or {}), "eye_l": "none: virtual eyes", "eye_r": "none: virtual eyes"}
    return skeleton, GazeRig(joints, look, virtual_eyes=True, how=how)
