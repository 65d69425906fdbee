"""Skeleton, baked motion and the procedural walk: pure numpy, no GL, no files.

A `Skeleton` is data (names, parents, rest offsets), so a BVH could drive it later. A `Motion` is the
base animation sampled at frame times: root transforms (T, 4, 4) and joint-local rotations
(T, J, 3, 3). World transforms come from `forward_kinematics`. Frames: see `gazeiga.anim.geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.trajectory import Trajectory

REFERENCE_HEIGHT_M = 1.75
HIPS_SHARE = 0.52          # his hips' height over his standing height: where a camera aims without a pelvis

# (name, parent, rest offset in the parent's frame, metres for a 1.75 m man). +x is the LEFT.
_HUMANOID = (
    ("pelvis", None, (0.0, 0.95, 0.0)),
    ("spine", "pelvis", (0.0, 0.12, 0.0)),
    ("chest", "spine", (0.0, 0.20, 0.0)),
    ("neck", "chest", (0.0, 0.20, 0.0)),
    ("head", "neck", (0.0, 0.10, 0.0)),
    ("eye_l", "head", (0.0319, 0.0968, 0.072)),   # eyeball centres, deep enough that the (larger than
    ("eye_r", "head", (-0.0319, 0.0968, 0.072)),  # life) eyeballs of gazeiga.render.meshes fit in its head
    ("shoulder_l", "chest", (0.19, 0.15, 0.0)),
    ("elbow_l", "shoulder_l", (0.0, -0.29, 0.0)),
    ("wrist_l", "elbow_l", (0.0, -0.26, 0.0)),
    ("shoulder_r", "chest", (-0.19, 0.15, 0.0)),
    ("elbow_r", "shoulder_r", (0.0, -0.29, 0.0)),
    ("wrist_r", "elbow_r", (0.0, -0.26, 0.0)),
    ("hip_l", "pelvis", (0.09, -0.05, 0.0)),
    ("knee_l", "hip_l", (0.0, -0.43, 0.0)),
    ("ankle_l", "knee_l", (0.0, -0.42, 0.0)),
    ("toe_l", "ankle_l", (0.0, -0.05, 0.14)),
    ("hip_r", "pelvis", (-0.09, -0.05, 0.0)),
    ("knee_r", "hip_r", (0.0, -0.43, 0.0)),
    ("ankle_r", "knee_r", (0.0, -0.42, 0.0)),
    ("toe_r", "ankle_r", (0.0, -0.05, 0.14)),
)
# Where the bone of each leaf joint ends (its own frame, metres for a 1.75 m man): BVH's `End Site`,
# so eyes, hands and toes have a length in Blender or MotionBuilder.
_HUMANOID_ENDS = {"eye_l": (0.0, 0.0, 0.02), "eye_r": (0.0, 0.0, 0.02), "wrist_l": (0.0, -0.08, 0.0),
                  "wrist_r": (0.0, -0.08, 0.0), "toe_l": (0.0, 0.0, 0.06), "toe_r": (0.0, 0.0, 0.06)}


@dataclass(frozen=True)
class Skeleton:
    """Joint tree in topological order (a parent always comes before its children)."""

    names: tuple
    parents: tuple            # index of the parent, -1 for the root
    offsets: np.ndarray       # (J, 3) rest translation in the parent's frame (root: from the path origin)
    ends: np.ndarray | None = None  # (J, 3) end of each joint's bone in its own frame (leaves: BVH End Site)
    bones: frozenset | None = None  # the joints a role may map to (a glTF's: not its mesh nodes that are no
                                    # skin joint); None: every joint

    def is_bone(self, j: int) -> bool:
        return self.bones is None or j in self.bones

    def index(self, name: str) -> int:
        return self.names.index(name)

    def indices(self, *names: str) -> list:
        return [self.names.index(n) for n in names]

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def ancestors(self, j: int) -> list:
        """[j, its parent, grandparent, ..., the root]."""
        out = []
        while j >= 0:
            out.append(j)
            j = self.parents[j]
        return out

    def children(self) -> list:
        """[the children of joint j, for each j]."""
        kids = [[] for _ in self.names]
        for j, p in enumerate(self.parents):
            if p >= 0:
                kids[p].append(j)
        return kids


def humanoid(height_m: float = REFERENCE_HEIGHT_M) -> Skeleton:
    """The default character: pelvis root, spine, chest, neck, head, two eyes, arms, legs."""
    names = tuple(n for n, _, _ in _HUMANOID)
    parents = tuple(-1 if p is None else names.index(p) for _, p, _ in _HUMANOID)
    scale = height_m / REFERENCE_HEIGHT_M
    offsets = np.array([o for _, _, o in _HUMANOID]) * scale
    ends = np.array([_HUMANOID_ENDS.get(n, (0.0, 0.0, 0.0)) for n in names]) * scale
    return Skeleton(names, parents, offsets, ends)


GAZE_ROLES = ("chest", "neck", "head", "eye_l", "eye_r")


@dataclass(frozen=True)
class GazeRig:
    """Which joints of a skeleton the gaze controller turns, and how each one looks.

    joints: role (GAZE_ROLES) -> joint index. look (J, 3, 3): each joint's look frame in its own frame,
    columns (left, up, forward) = inverse(R_ref) x the character's axes at a reference pose, so a joint
    whose rest orientation is anything at all still turns about the character's up and left. Identity
    for the procedural man (his joints' +z is his forward). virtual_eyes: the eye joints were added
    (the skeleton had none). how: role -> how it was decided (for `gazeiga motion`). eye_ranges: a VRM's
    range maps, which turn the eyes' look (eq. 1) into their bones' turn (None: the bones turn by the look)."""

    joints: dict
    look: np.ndarray
    virtual_eyes: bool = False
    how: dict | None = None
    eye_ranges: object = None   # `gazeiga.anim.lookat.EyeRanges`: how far a VRM's eye bones turn for a look

    def index(self, role: str) -> int:
        return self.joints[role]

    def look_frames(self, world: np.ndarray, role: str) -> np.ndarray:
        """(T, 4, 4) world look frames of `role` (x left, y up, z forward) from world transforms (T, J, 4, 4)."""
        j = self.joints[role]
        out = world[:, j].copy()
        out[:, :3, :3] = world[:, j, :3, :3] @ self.look[j]
        return out


def named_rig(skeleton: Skeleton) -> GazeRig:
    """The rig of a skeleton whose gaze joints are named as the roles (the procedural man's)."""
    joints = {role: skeleton.index(role) for role in GAZE_ROLES if role in skeleton.names}
    look = np.broadcast_to(np.eye(3), (skeleton.n_joints, 3, 3)).copy()
    return GazeRig(joints, look, how={role: "by name" for role in joints})


@dataclass(frozen=True)
class Motion:
    """times (T,) s, root (T, 4, 4) world pose of the skeleton origin (it carries the character's
    ground position and heading), local (T, J, 3, 3) rotations, translation (T, J, 3) per-frame local
    translations (None: the skeleton's rest offsets), rig: the gaze joints (None: by name)."""

    skeleton: Skeleton
    times: np.ndarray
    root: np.ndarray
    local: np.ndarray
    translation: np.ndarray | None = None
    rig: GazeRig | None = None

    def with_local(self, local: np.ndarray) -> "Motion":
        return replace(self, local=local)

    def frames(self, k) -> "Motion":
        """The frames `k` (a slice or index array) of this motion."""
        translation = None if self.translation is None else self.translation[k]
        return replace(self, times=self.times[k], root=self.root[k], local=self.local[k], translation=translation)

    @property
    def gaze_rig(self) -> GazeRig:
        return named_rig(self.skeleton) if self.rig is None else self.rig

    def world(self) -> np.ndarray:
        """(T, J, 4, 4) world transforms of every joint."""
        return forward_kinematics(self.skeleton, self.root, self.local, self.translation)


def forward_kinematics(skeleton: Skeleton, root: np.ndarray, local: np.ndarray,
                       translation: np.ndarray | None = None) -> np.ndarray:
    """(T, J, 4, 4) world transforms: world[j] = world[parent] @ T(offset_j) @ R(local_j), with offset_j
    the per-frame translation (T, J, 3) when given."""
    n_frames = local.shape[0]
    world = np.empty((n_frames, skeleton.n_joints, 4, 4))
    for j, parent in enumerate(skeleton.parents):
        offset = skeleton.offsets[j] if translation is None else translation[:, j]
        joint = geometry.rigid(local[:, j], np.broadcast_to(offset, (n_frames, 3)))
        world[:, j] = (root if parent < 0 else world[:, parent]) @ joint
    return world


def _gait(path: Trajectory, times: np.ndarray, stride_m: float):
    """Walk phase (rad) and amplitude in [0, 1.2] (1 = normal walking speed) at each time."""
    phase = 2.0 * np.pi * path.distance(times) / stride_m
    amplitude = np.clip(path.speed(times) / 1.4, 0.0, 1.2)
    return phase, amplitude


def _thigh_swing(phase: np.ndarray, leg_m: float, stride_m: float) -> np.ndarray:
    """Thigh angle (rad, + = forward) over the cycle. In stance (first half) the foot moves back
    linearly at exactly the body's speed, so a planted foot does not slide; in swing it returns with a
    cosine ease. The foot's forward reach is a quarter stride."""
    p = np.mod(phase, 2.0 * np.pi)
    reach = stride_m / 4.0
    x = np.where(p < np.pi, reach * (1.0 - 2.0 * p / np.pi), -reach * np.cos(p - np.pi))
    return np.arcsin(np.clip(x / leg_m, -1.0, 1.0))


def procedural_walk(skeleton: Skeleton, path: Trajectory, times, *, height_m: float = REFERENCE_HEIGHT_M,
                    idle_seed: float = 0.0) -> Motion:
    """A simple walk that follows `path`: leg swing with knee flex, opposite arm swing, pelvis bob and
    twist with chest counter-twist. The cycle is driven by distance travelled, so feet do not slide and
    the body comes to rest when the path pauses; a slow breathing sway keeps the idle pose alive.

    times: (T,) seconds. Returns a Motion with T frames.
    """
    times = np.asarray(times, dtype=float)
    scale = height_m / REFERENCE_HEIGHT_M
    phase, amp = _gait(path, times, stride_m=1.45 * scale)
    angles = {name: np.zeros((len(times), 3)) for name in skeleton.names}  # rx, ry, rz in rad

    def set_x(name, value):
        angles[name][:, 0] = value

    # Legs. A forward swing is a negative rotation about +x (the foot goes to +z). Each leg's cycle:
    # stance on [0, pi), swing on [pi, 2 pi); the right leg runs half a cycle behind the left.
    leg = -skeleton.offsets[skeleton.indices("knee_l", "ankle_l", "toe_l"), 1].sum()
    stride = 1.45 * scale
    for side, leg_phase in (("l", phase), ("r", phase + np.pi)):
        p = np.mod(leg_phase, 2.0 * np.pi)
        swing = np.clip(-np.sin(p), 0.0, None)          # 0 in stance, peaks mid-swing
        thigh = amp * _thigh_swing(p, leg, stride)
        set_x(f"hip_{side}", -thigh - 0.35 * amp * swing)  # lift the knee while the shin folds back
        set_x(f"knee_{side}", amp * (0.06 + 0.9 * swing))
        # Keep the foot level with the ground (undo thigh + knee), toes up a little in swing.
        set_x(f"ankle_{side}", -angles[f"hip_{side}"][:, 0] - angles[f"knee_{side}"][:, 0] - 0.25 * amp * swing)
        # The arm on this side swings with the OTHER leg; the elbow bends more when it is forward.
        other = amp * _thigh_swing(np.mod(leg_phase + np.pi, 2.0 * np.pi), leg, stride)
        set_x(f"shoulder_{side}", -0.8 * other)
        set_x(f"elbow_{side}", -0.2 - 0.4 * np.clip(other, 0.0, None))
    angles["shoulder_l"][:, 2] = 0.06
    angles["shoulder_r"][:, 2] = -0.06
    # Pelvis twists toward the leading leg, the chest counter-twists; slight lean; breathing at rest.
    lead = angles["hip_r"][:, 0] - angles["hip_l"][:, 0]
    breath = np.sin(2.0 * np.pi * (times / 4.2) + idle_seed)
    angles["pelvis"][:, 1] = 0.12 * lead
    angles["chest"][:, 1] = -0.18 * lead
    set_x("spine", 0.05 * amp + 0.006 * breath)
    set_x("chest", 0.004 * breath)

    local = np.stack([geometry.rot_z(angles[n][:, 2]) @ geometry.rot_y(angles[n][:, 1])
                      @ geometry.rot_x(angles[n][:, 0]) for n in skeleton.names], axis=1)
    # The pelvis rides on the stance leg: lowest when the legs are spread, highest over the foot.
    stance = np.where(np.mod(phase, 2.0 * np.pi) < np.pi, angles["hip_l"][:, 0], angles["hip_r"][:, 0])
    root = path.transforms(times)
    root[:, 1, 3] += leg * (np.cos(stance) - 1.0)
    return Motion(skeleton, times, root, local)


def pedestrian_motion(target, times, k: int) -> Motion:
    """The walk of a person target (body "person") along its path at `times` (T,): a humanoid of the
    target's height. k (0, 1, ...): its place among the scene's people, which sets its breathing phase,
    so people standing still do not breathe in step."""
    height_m = float(target.size[1])
    return procedural_walk(humanoid(height_m), target.path, times, height_m=height_m, idle_seed=1.7 * (k + 1))


def standing_hips(ground: Trajectory, height_m: float, times) -> np.ndarray:
    """(T, 3) the hips of a body `height_m` tall standing on his ground point at times (T,) s."""
    return ground.position(times) + HIPS_SHARE * height_m * np.array([0.0, 1.0, 0.0])
