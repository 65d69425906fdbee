"""Where a glTF character's face points, derived from what its file shows and cross-checked against where
its body faces. Pure numpy.

Derive: a node's rest TRS need not be the pose its skin and clip show (a re-exported robot's head node
rest is turned half a turn about up, its inverse bind matrix and its clip's first key are not). So the
reference pose that the face's axes are read in is the skin's bind pose (the mesh as it was modelled,
facing the file's forward: glTF +Z, VRM 0.x -Z, or where its eye bones say, `eye_axes`), under the map
its root joint gives (`_skin_root`), and the rest TRS of a node outside every skin. Not the base
motion's first frame itself: a clip's root carries its path and heading, a take may start looking aside,
and an idle may lean the head (Kenney's torso, which holds its head, 5 deg).

Cross-check, in that pose and again at the base motion's first frame: the body's own facing (forward =
left x up from its hips and shoulders; its toes). A face more than SQUARE_DEG from it in the
reference pose (which stands square), AGREE_DEG at the first frame, is an error naming the key that
settles it ([character] face_forward or joints), never used silently; at the first frame a face turned
from the body by up to a neck's reach (NECK_REACH_DEG) is a clip or take that starts looking aside:
said, and used. A head outside every skin whose rest TRS is turned from what its clip
shows is caught there, and face_forward (the error gives it) settles it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import Skeleton, forward_kinematics
from gazeiga.anim.rig import character_axes, side_pairs, words
from gazeiga.errors import MotionError, Need

AGREE_DEG = 45.0          # the face and the body's facing agree within this
SQUARE_DEG = 5.0          # ... and within this in the pose the mesh was modelled in (a T- or A-pose, a rigid
                          # model's rest stands square): more is a file's forward that is not its model's (a
                          # mesh bound turned 9 deg), a miss of as much (the corpus bar: 5 deg)
NECK_REACH_DEG = 90.0     # a head turned further from the trunk than this is not a look aside
SAME_BIND = 1e-3          # two skin joints' mesh-to-root maps are one within this (a rotation's entries)
EYES_APART_M = 0.005      # eye bones closer than this (horizontally, metres) say nothing of the face's left


@dataclass(frozen=True)
class Facing:
    """What the cross-check found: the face's forward (3,) in the file's root frame at the reference
    pose, how it was derived, the body's cues {name: forward (3,)}, the angle (deg) between the face and
    the cues' mean (nan when there is no cue), and notes (a clip that starts looking aside)."""

    forward: np.ndarray
    how: str
    cues: dict
    angle_deg: float
    notes: tuple = ()


def reference_rotations(skeleton: Skeleton, rest: np.ndarray, parts) -> tuple:
    """((N, 3, 3) local rotations of the reference pose, {the skin joints}, {the skin joints whose rest is
    not their bind pose}). rest: (N, 3, 3) the nodes' rest local rotations; parts: skinned parts
    (`joint_index`, `inverse_bind`). A skin's mesh-to-root map (rest world @ inverse bind) is its root
    joint's (`_skin_root`), so a joint whose rest is not its bind pose is not trusted: it takes the
    rotation its inverse bind gives under that map; every other node keeps its rest."""
    n = len(skeleton.names)
    rest_world = forward_kinematics(skeleton, np.eye(4)[None], rest[None])[0][:, :3, :3]
    skin, rebound = set(), {}
    for part in parts:
        maps = _rotations(rest_world[part.joint_index] @ part.inverse_bind[:, :3, :3])        # (S, 3, 3)
        mesh_to_root = maps[_skin_root(skeleton, part.joint_index)]
        posed = np.abs(maps - mesh_to_root).max(axis=(1, 2)) >= SAME_BIND     # resting off their bind pose
        if posed.any():
            binds = _rotations(mesh_to_root @ np.linalg.inv(part.inverse_bind[posed, :3, :3]))
            for j, bind in zip(part.joint_index[posed], binds):
                if int(j) not in skin:            # a joint of several skins: the first one says
                    rebound[int(j)] = bind
        skin.update(int(j) for j in part.joint_index)
    world, local = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    for j, p in enumerate(skeleton.parents):
        above = np.eye(3) if p < 0 else world[p]
        local[j] = above.T @ rebound[j] if j in rebound else rest[j]
        world[j] = above @ local[j]
    return local, skin, rebound


def _skin_root(skeleton: Skeleton, joint_index: np.ndarray) -> int:
    """The position in joint_index of the skin's root: of its joints with no ancestor in the skin (the hips;
    a mech's feet may be roots too), the one with the most skin joints below it. Its map says where the
    mesh's frame is: a joint posed in the rest TRS moves its whole subtree's map, so the map most joints
    agree on is a subtree's, and a posed arm's hand of 21 fingers outvotes the trunk's 7 joints (a Ready
    Player Me avatar's rest pose over its T-pose bind), while the root rests where the mesh was bound."""
    inside = {int(j) for j in joint_index}
    above = [set(skeleton.ancestors(int(j))[1:]) & inside for j in joint_index]
    roots = [k for k, a in enumerate(above) if not a]
    return max(roots, key=lambda k: sum(int(joint_index[k]) in a for a in above))


def _rotations(m: np.ndarray) -> np.ndarray:
    """(S, 3, 3) the rotation nearest each of (S, 3, 3) matrices (scale taken out), by SVD."""
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    u[:, :, 2] *= d[:, None]
    return u @ vt


def body_cues(world: np.ndarray, skeleton: Skeleton, joints: dict, up: np.ndarray) -> dict:
    """{cue: unit horizontal forward (3,)} of the body in a pose (world (J, 4, 4)): "hips and shoulders"
    (left x up, left from its left/right pairs where the limbs leave the trunk) and "toes" (from each
    foot to its toes), each where the skeleton has it."""
    cues = {}
    try:
        axes = character_axes(world[None], skeleton, joints, side_pairs(skeleton))[0]
        cues["hips and shoulders"] = axes[:, 2]
    except (MotionError, KeyError, ValueError):
        pass
    toes = [j for j, name in enumerate(skeleton.names) if {"toe", "toes", "toebase"} & set(words(name))
            and skeleton.parents[j] >= 0]
    if toes:
        cues["toes"] = sum(world[j, :3, 3] - world[skeleton.parents[j], :3, 3] for j in toes)
    out = {}
    for name, v in cues.items():
        flat = v - (v @ up) * up
        if np.linalg.norm(flat) > 1e-6:
            out[name] = geometry.unit(flat)
    return out


def eye_axes(world: np.ndarray, joints: dict, axes: np.ndarray) -> np.ndarray | None:
    """(3, 3) the character's axes (left, up, forward) with left from its right eye bone to its left one
    (world (J, 4, 4) the reference pose, metres; axes: the file's, whose up is kept), or None: no eye
    bones, bones under EYES_APART_M apart, or their left not within AGREE_DEG of the file's (eyes mapped
    the wrong way round: the file's forward and the body's cross-check decide then). The eyes are the
    face's own cue: a mesh bound turned a few degrees from the file's forward (a Ready Player Me avatar's
    bind pose faces 9 deg off +Z, its eyes and hips with it) faces with them."""
    if "eye_l" not in joints or "eye_r" not in joints:
        return None
    up = axes[:, 1]
    left = world[joints["eye_l"], :3, 3] - world[joints["eye_r"], :3, 3]
    left = left - (left @ up) * up
    if np.linalg.norm(left) < EYES_APART_M or geometry.unit(left) @ axes[:, 0] < np.cos(np.radians(AGREE_DEG)):
        return None
    left = geometry.unit(left)
    return np.stack([left, up, np.cross(left, up)], axis=1)


def angle_to_body(face: np.ndarray, cues: dict, up: np.ndarray) -> float:
    """Degrees between the face's horizontal forward and the mean of the body's cues (nan: no cue)."""
    if not cues:
        return float("nan")
    body = geometry.unit(sum(cues.values()))
    flat = geometry.unit(face - (face @ up) * up)
    return float(np.degrees(np.arccos(np.clip(flat @ body, -1.0, 1.0))))


def given_face_axes(face_forward, head_reference: np.ndarray, up: np.ndarray) -> tuple:
    """((3, 3) the character's axes (left, up, forward) in the root frame, (3, 3) the head's look axes in
    its own frame) from [character] face_forward (3,): the face's forward in the head's frame at the
    reference pose (head_reference (3, 3)); the body faces its horizontal part."""
    f = geometry.unit(np.asarray(face_forward, float))
    in_root = head_reference @ f
    flat = in_root - (in_root @ up) * up
    if np.linalg.norm(flat) < 1e-6:
        raise MotionError(f"face_forward = {vector(face_forward)} points straight up or down in the head's frame; "
                          "give the direction the face looks, in the head's frame")
    forward = geometry.unit(flat)
    axes = np.stack([np.cross(up, forward), up, forward], axis=1)
    head_up = geometry.unit(head_reference.T @ up - (head_reference.T @ up @ f) * f)
    return axes, np.stack([np.cross(head_up, f), head_up, f], axis=1)


def refusal(lead: str, cues: dict, head_frame_face: np.ndarray, miss: str = "turn it the wrong way") -> MotionError:
    """The one-line error of a face that disagrees with the body: what was found (lead), the body's cues,
    what a gaze would do (miss), and the keys that settle it (face_forward: the body's forward in the
    head's frame)."""
    value = tuple(round(float(x), 2) + 0.0 for x in head_frame_face)
    return MotionError(f"{lead} ({', '.join(cues)}), so a gaze would {miss}; give ",
                       Need("character.face_forward", f"[character] face_forward = {vector(value)}", value=value),
                       " (the face's forward in the head's frame: here the body's) if the head is right, or name the "
                       "head in ", Need("character.joints", 'joints = { head = "..." }'), " if it is not")


def vector(v) -> str:
    """[x, y, z] rounded to 2 decimals, as a scene file would give it (no -0)."""
    return "[" + ", ".join(f"{round(float(x), 2) + 0.0:g}" for x in v) + "]"
