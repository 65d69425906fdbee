"""Retargeting: a take's motion onto another skeleton (a user's character), role by role. Pure numpy.

Both skeletons are mapped to the humanoid roles (`gazeiga.anim.rig.map_humanoid`: hips, spine, chest,
neck, head, shoulders, upper arms, forearms, hands, thighs, shins, feet). Each role mapped on both sides
turns the target's joint in the world as the source's joint turns from the source's rest pose. With
R(t) = W_src(t) W_src_rest^T the source joint's world rotation change (3, 3):

    W_tgt(t) = B_tgt A_src^T R(t) B_src S B_tgt^T W_tgt_rest

- A_src: the take's character frame in its file, columns (left, up, forward): up the file's axis nearest
  his hips-to-head (`take.file_up`), forward the file axis nearest his facing at the first animated frame.
- B_src, B_tgt: each rest pose's own character frame (snapped to the nearest axes), so a take whose
  rest pose lies on its side still stands the target up, and the target faces its rest pose's forward
  (a glTF character's +Z, up +Y) where the take faces A_src's forward.
- S: for the limbs, the smallest turn of the target's rest bone onto the source's rest bone (in the
  rest character frames), so an arms-down character follows a T-pose take with its arms where the
  take's are; identity for the trunk and head (both rest poses stand upright and face forward).
Unmapped target joints (fingers, twist bones, hair, a root above the hips) keep their rest local
rotation and translation. The hips' path is the source hips' (in A_src, about the file's origin) scaled
by the ratio of leg lengths (hip to ankle, at rest), then lifted along the target's up so that its
lowest joint over the take is where its rest pose's lowest joint is (the floor kept).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import GAZE_ROLES, Skeleton, forward_kinematics
from gazeiga.anim.rig import HUMANOID_ROLES, character_axes, map_humanoid, side_pairs
from gazeiga.anim.take import Take, TakeSource, file_up, place_take, take_world
from gazeiga.errors import MotionError

# Each limb role's bone runs from its joint to the next role down the limb; a hand and a foot to their
# first child (or bone end). A role whose bone cannot be measured takes the turn of the role before it.
LIMBS = (("shoulder", "upper_arm", "forearm", "hand"), ("thigh", "shin", "foot"))


def retarget(take: Take, skeleton: Skeleton, rest_rotations: np.ndarray, *, joints: dict | None = None,
             take_joints: dict | None = None, floor: float | None = None, name: str = "the character") -> Take:
    """The take's motion on `skeleton`, as a Take at the take's own frame times (its frame time, first
    frame, source and digest kept), which `gazeiga.anim.take.place_take` places like any take.

    skeleton: the target; its offsets (J, 3) are the joints' rest translations in their parents'
    frames, in the target's units and axes (a glTF character: metres, +Y up, +Z forward), rigid (no
    scale). rest_rotations: (J, 3, 3) the joints' rest local rotations (not the identity, unlike a BVH's).
    joints / take_joints: role -> joint name overrides for the target / the take (`map_humanoid`).
    floor: the height along the target's up of its lowest joint (None: its rest pose's lowest joint).
    Returns rotations (N, J, 3, 3) and translations (N, J, 3) local to each joint's parent, in the
    target's frame; see the module's docstring for the method. MotionError (naming the side, the role
    and the joints found) when a required role is missing on either side."""
    rest_rotations = np.asarray(rest_rotations, float)
    if rest_rotations.shape != (skeleton.n_joints, 3, 3):
        raise ValueError(f"rest_rotations must be ({skeleton.n_joints}, 3, 3), not {rest_rotations.shape}")
    src_sk = take.skeleton
    src_roles = _roles(src_sk, take_joints, f"the take {take.source}".strip())
    tgt_roles = _roles(skeleton, joints, name)
    src_rest = rest_world(src_sk, np.broadcast_to(np.eye(3), (src_sk.n_joints, 3, 3)),
                          np.median(take.translations, axis=0))
    tgt_rest = rest_world(skeleton, rest_rotations, skeleton.offsets)
    world = take_world(take)
    b_src, b_tgt = rest_frame(src_rest, src_sk, src_roles), rest_frame(tgt_rest, skeleton, tgt_roles)
    to_target = b_tgt @ take_frame(world[take.first_frame:], src_sk, src_roles).T   # source world -> target's
    align = _alignments(src_rest, src_sk, src_roles, b_src, tgt_rest, skeleton, tgt_roles, b_tgt)
    turns = {}
    for role in HUMANOID_ROLES:
        source_role = role.replace("_ik", "")          # an IK foot or hand turns as the take's foot or hand
        if source_role not in src_roles or role not in tgt_roles:
            continue
        s, j = src_roles[source_role], tgt_roles[role]
        change = world[:, s, :3, :3] @ src_rest[s, :3, :3].T
        turns[j] = to_target @ change @ b_src @ align.get(role, np.eye(3)) @ b_tgt.T @ tgt_rest[j, :3, :3]
    ratio = leg_length(tgt_rest, skeleton, tgt_roles) / leg_length(src_rest, src_sk, src_roles)
    hips = tgt_roles["hips"]
    paths = {hips: ratio * world[:, src_roles["hips"], :3, 3] @ to_target.T}
    up = b_tgt[:, 1]
    below = [j for j in range(skeleton.n_joints) if hips in skeleton.ancestors(j)]
    wanted = _lowest(tgt_rest[None], skeleton, below, up) if floor is None else float(floor)
    rotations, translations, posed = _locals(skeleton, rest_rotations, turns, paths)
    lift = (wanted - _lowest(posed, skeleton, below, up)) * up
    paths = {j: path + lift for j, path in paths.items()}
    for end, limb in (("foot", "shin"), ("hand", "forearm")):   # IK targets stay where their limb's end is
        for side in "lr":
            if f"{end}_ik_{side}" in tgt_roles:
                ik, at = tgt_roles[f"{end}_ik_{side}"], tgt_roles[f"{limb}_{side}"]
                offset = (np.linalg.inv(tgt_rest[at]) @ tgt_rest[ik, :, 3])[:3]      # in the limb's end joint
                paths[ik] = geometry.apply(posed[:, at], np.broadcast_to(offset, (len(posed), 3))) + lift
    rotations, translations, _ = _locals(skeleton, rest_rotations, turns, paths)
    return Take(skeleton, take.frame_time_s, rotations, translations, take.source, take.first_frame,
                take.source_digest)


def place_retargeted(take: Take, skeleton: Skeleton, rest_rotations: np.ndarray, *, sole_m: float,
                     joints: dict | None = None, take_joints: dict | None = None, **placement) -> TakeSource:
    """The take retargeted onto a character (skeleton in metres, +Y up, +Z forward; `retarget`) and placed
    in the scene by `place_take` (its keys in `placement`: duration_s, start_s, position, heading_deg),
    with the character's soles on the ground: place_take grounds the lowest joint over the take, which
    `retarget` keeps at the rest pose's lowest joint, so the placement is lifted by that joint's height
    above the character's lowest rest vertex, `sole_m` (along its up, metres). joints: role -> joint
    name for the character (gaze roles also go to the rig). No virtual eyes are appended when it has
    eye joints; else place_take's (the caller may put its own in their place)."""
    out = retarget(take, skeleton, rest_rotations, joints=joints, take_joints=take_joints)
    gaze = {r: n for r, n in (joints or {}).items() if r in GAZE_ROLES}
    source = place_take(out, scale=1.0, rest_rotations=rest_rotations, joints=gaze or None, **placement)
    rest = rest_world(skeleton, rest_rotations, skeleton.offsets)
    roles = map_humanoid(skeleton, joints)[0]
    hips, up = roles["hips"], rest_frame(rest, skeleton, roles)[:, 1]
    below = [j for j in range(skeleton.n_joints) if hips in skeleton.ancestors(j)]
    lift = geometry.rigid(np.eye(3), np.array([0.0, _lowest(rest[None], skeleton, below, up) - sole_m, 0.0]))
    return dataclasses.replace(source, placement=lift @ source.placement)


def _roles(skeleton: Skeleton, given: dict | None, whose: str) -> dict:
    try:
        return map_humanoid(skeleton, given)[0]
    except MotionError as e:
        raise MotionError(f"retargeting: {whose}: {e}") from None


def rest_world(skeleton: Skeleton, rotations: np.ndarray, translations: np.ndarray) -> np.ndarray:
    """(J, 4, 4) world transforms of a rest pose: local rotations (J, 3, 3), translations (J, 3)."""
    return forward_kinematics(skeleton, np.eye(4)[None], np.asarray(rotations)[None], np.asarray(translations)[None])[0]


def leg_length(rest: np.ndarray, skeleton: Skeleton, roles: dict) -> float:
    """Hip to ankle (thigh + shin bones) at rest, the mean of the two legs, in the skeleton's units (the
    ankle the foot joint, else the shin's farthest child or bone end)."""
    p = rest[:, :3, 3]

    def leg(s):
        shin = roles[f"shin_{s}"]
        ankle = p[roles[f"foot_{s}"]] if f"foot_{s}" in roles else p[shin] + _bone(rest, skeleton, shin, None)
        return np.linalg.norm(p[shin] - p[roles[f"thigh_{s}"]]) + np.linalg.norm(ankle - p[shin])
    return float(np.mean([leg(s) for s in "lr"]))


def rest_frame(rest: np.ndarray, skeleton: Skeleton, roles: dict) -> np.ndarray:
    """(3, 3) the rest pose's character frame, columns (left, up, forward), snapped to the nearest axes."""
    axes = character_axes(rest[None], skeleton, roles, side_pairs(skeleton))[0]
    if not np.all(np.isfinite(axes)) or np.linalg.norm(axes[:, 1]) < 0.5:
        raise MotionError(f"retargeting: the rest pose has its head {skeleton.names[roles['head']]!r} on its hips "
                          f"{skeleton.names[roles['hips']]!r}, so its up cannot be told")
    return _snapped(_snap(axes[:, 1]), axes[:, 2])


def take_frame(world: np.ndarray, skeleton: Skeleton, roles: dict) -> np.ndarray:
    """(3, 3) the take's character frame in its file: the file's up, his facing at the first frame."""
    axes = character_axes(world, skeleton, roles, side_pairs(skeleton))
    return _snapped(file_up(axes[:, :, 1]), axes[0, :, 2])


def _snap(v: np.ndarray) -> np.ndarray:
    """The file axis direction nearest v (3,) when within 45 degrees, else v (unit)."""
    v = geometry.unit(v)
    axis = np.sign(v) * (np.abs(v) == np.abs(v).max())
    return axis if v @ axis > np.cos(np.radians(45.0)) else v


def _snapped(up: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """(3, 3) columns (left, up, forward) from an up and a forward (made square to up, then snapped)."""
    forward = _snap(forward - (forward @ up) * up)
    forward = geometry.unit(forward - (forward @ up) * up)
    return np.stack([np.cross(up, forward), up, forward], axis=1)


def _bone(rest: np.ndarray, skeleton: Skeleton, j: int, tip: int | None) -> np.ndarray | None:
    """(3,) joint j's rest bone (to `tip`, else its farthest child, else its bone end), None if too short."""
    kids = skeleton.children()[j]
    p = rest[j, :3, 3]
    if tip is None and kids:
        tip = max(kids, key=lambda k: np.linalg.norm(rest[k, :3, 3] - p))
    if tip is not None:
        bone = rest[tip, :3, 3] - p
    elif skeleton.ends is not None:
        bone = rest[j, :3, :3] @ skeleton.ends[j]
    else:
        return None
    scale = max(np.linalg.norm(rest[:, :3, 3] - rest[:1, :3, 3], axis=1).max(), 1e-12)
    return bone if np.linalg.norm(bone) > 1e-3 * scale else None


def _alignments(src_rest, src_sk, src_roles, b_src, tgt_rest, tgt_sk, tgt_roles, b_tgt) -> dict:
    """{limb role: (3, 3) the turn, in the rest character frames, of the target's rest bone onto the source's}."""
    out = {}
    for limb in LIMBS:
        for side in "lr":
            turn = np.eye(3)
            for k, part in enumerate(limb):
                role = f"{part}_{side}"
                if role not in src_roles or role not in tgt_roles:
                    continue
                tip = f"{limb[k + 1]}_{side}" if k + 1 < len(limb) else None
                bones = [_bone(rest, sk, roles[role], roles.get(tip))
                         for rest, sk, roles in ((src_rest, src_sk, src_roles), (tgt_rest, tgt_sk, tgt_roles))]
                if bones[0] is not None and bones[1] is not None:
                    turn = geometry.rotation_between(b_tgt.T @ bones[1], b_src.T @ bones[0])
                out[role] = turn
    return out


def _locals(skeleton: Skeleton, rest_rotations: np.ndarray, turns: dict, paths: dict):
    """(rotations (N, J, 3, 3), translations (N, J, 3), world (N, J, 4, 4)): joints in `turns` take those
    world rotations (N, 3, 3), the others their rest local rotation; joints in `paths` (the hips, IK
    targets) those world positions (N, 3), every other joint its rest translation."""
    n, count = len(next(iter(paths.values()))), skeleton.n_joints
    rotations = np.empty((n, count, 3, 3))
    translations = np.broadcast_to(skeleton.offsets, (n, count, 3)).copy()
    world = np.broadcast_to(np.eye(4), (n, count, 4, 4)).copy()
    for j, parent in enumerate(skeleton.parents):
        above = world[:, parent] if parent >= 0 else np.broadcast_to(np.eye(4), (n, 4, 4))
        if j in turns:
            rotations[:, j] = np.swapaxes(above[:, :3, :3], 1, 2) @ turns[j]
        else:
            rotations[:, j] = rest_rotations[j]
        if j in paths:
            translations[:, j] = np.einsum("nki,nk->ni", above[:, :3, :3], paths[j] - above[:, :3, 3])
        world[:, j] = above @ geometry.rigid(rotations[:, j], translations[:, j])
    return rotations, translations, world


def _lowest(world: np.ndarray, skeleton: Skeleton, joints: list, up: np.ndarray) -> float:
    """The lowest height along `up` of `joints` (and their bone ends) over the frames of world (N, J, 4, 4)."""
    world = world[:, joints]
    heights = world[:, :, :3, 3] @ up
    if skeleton.ends is not None:
        ends = geometry.apply(world, np.broadcast_to(skeleton.ends[joints], heights.shape + (3,)))
        heights = np.minimum(heights, ends @ up)
    return float(heights.min())
