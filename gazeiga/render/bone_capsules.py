"""A body for any skeleton (a BVH take's): every bone a capsule sized by its length, a torso volume
along the spine, and gazeiga's own head and eyes on the mapped head joint, so the face close-up works
whatever the rig. Parts are plain arrays in their joint's frame (see `gazeiga.render.meshes`).

Colours follow the body's regions: the spine and the upper arms wear the shirt, the legs the
trousers, forearms, hands and neck are skin, the feet shoes.
"""

from __future__ import annotations

import numpy as np

from gazeiga.anim.motion import GazeRig, Skeleton
from gazeiga.render.meshes import ellipsoid_part, limb_part, merge_parts

MIN_BONE_M = 0.01            # shorter bones (CMU's zero-length joints, a hand's tiny ends) draw nothing


def regions(skeleton: Skeleton, rig: GazeRig) -> list:
    """Per joint: "spine" (root to chest), "neck" (chest to head), "head" (the head and below it),
    "arm" (hanging from the chest), "leg" (the rest: hanging from below the chest)."""
    chest, head = rig.index("chest"), rig.index("head")
    spine = set(skeleton.ancestors(chest))
    neck = set(skeleton.ancestors(head)) - spine - {head}
    out = []
    for j in range(skeleton.n_joints):
        up = skeleton.ancestors(j)
        if j in spine:
            out.append("spine")
        elif j in neck:
            out.append("neck")
        elif head in up:
            out.append("head")
        elif chest in up:
            out.append("arm")
        else:
            out.append("leg")
    return out


def _reach(skeleton: Skeleton, region: list) -> np.ndarray:
    """(J,) each joint's distance (rest, along the bones) from where its limb leaves the body, as a
    share of the limb's length: 0 at the shoulder or hip, 1 at the fingertips or toes."""
    distance = np.zeros(skeleton.n_joints)
    start = np.zeros(skeleton.n_joints, int)
    for j, p in enumerate(skeleton.parents):
        if p >= 0 and region[j] == region[p] and region[j] in ("arm", "leg"):
            distance[j] = distance[p] + np.linalg.norm(skeleton.offsets[j])
            start[j] = start[p]
        else:
            start[j] = j
    longest = np.zeros(skeleton.n_joints)
    for j in range(skeleton.n_joints):
        longest[start[j]] = max(longest[start[j]], distance[j])
    return np.where(longest[start] > 0, distance / np.maximum(longest[start], 1e-9), 0.0)


def _colour(region: str, reach: float, colors: dict):
    if region == "arm":
        return colors["shirt"] if reach < 0.45 else colors["skin"]
    if region == "leg":
        return colors["trousers"] if reach < 0.85 else colors["shoes"]
    return {"spine": colors["shirt"], "neck": colors["skin"]}.get(region, colors["skin"])


def body_parts(skeleton: Skeleton, rig: GazeRig, s: float, colors: dict, detail: int = 1, mover: int = 0) -> dict:
    """joint name -> part (in that joint's frame) for every joint with a bone to draw; the head and
    everything below it are left to gazeiga's own head (`gazeiga.render.meshes.face_parts`).
    s = his height / 1.75 m. mover: the joint that carries him (`gazeiga.anim.take.moving_joint`): the
    static nodes above it (a reference root at the origin) are no bones of his and get nothing."""
    region, kids = regions(skeleton, rig), skeleton.children()
    above = set(skeleton.ancestors(mover)[1:])
    reach = _reach(skeleton, region)
    sections = 6 + 4 * detail
    parts = {}
    for j, name in enumerate(skeleton.names):
        if region[j] == "head" or j == rig.index("head") or j in above:
            continue
        bones = [skeleton.offsets[k] for k in kids[j] if region[k] != "head" or k == rig.index("head")]
        if not kids[j] and skeleton.ends is not None:
            bones.append(skeleton.ends[j])
        pieces = []
        for end in bones:
            length = float(np.linalg.norm(end))
            if length < MIN_BONE_M * s:
                continue
            radius = float(np.clip(0.16 * length, 0.028 * s, 0.065 * s))
            if region[j] in ("spine", "neck"):
                radius = 0.045 * s if region[j] == "neck" else radius
            pieces.append(limb_part(np.zeros(3), end, min(radius, 0.45 * length), _colour(region[j], reach[j], colors),
                                sections))
        if region[j] == "spine":
            pieces.append(_torso(skeleton, rig, j, kids[j], s, colors, j == mover))
        pieces = [p for p in pieces if p is not None]
        if pieces:
            parts[name] = merge_parts(pieces)
    return parts


def _torso(skeleton: Skeleton, rig: GazeRig, j: int, kids: list, s: float, colors: dict, pelvis: bool):
    """An ellipsoid around the bone from spine joint j to its child on the way up (or, for the chest,
    up to the shoulders), as wide as a torso, in the character's left/up/forward at that joint."""
    chain = skeleton.ancestors(rig.index("head"))
    up_child = [k for k in kids if k in chain]
    if not up_child:
        return None
    end, k = skeleton.offsets[up_child[0]].copy(), up_child[0]
    while np.linalg.norm(end) < MIN_BONE_M * s and k != rig.index("head"):   # zero-length joints (CMU's
        k = chain[chain.index(k) - 1]                                       # lowerneck): the next bone up
        end = end + skeleton.offsets[k]
    if j == rig.index("chest"):
        end = end * 0.6
    length = float(np.linalg.norm(end))
    if length < MIN_BONE_M * s:
        return None
    axes = rig.look[j]                                   # columns: left, up, forward in j's frame
    radii = np.array([0.17 * s, max(length * 0.75, 0.06 * s), 0.105 * s])
    part = ellipsoid_part(radii, np.zeros(3), colors["trousers"] if pelvis else colors["shirt"], 2)
    positions, normals, rgb, faces = part
    return positions @ axes.T + end / 2, normals @ axes.T, rgb, faces
