"""Skeleton semantics: which joints of any skeleton are the chest, neck, head and eyes, where its left
and right are, and the character's axes, found the way look-at tools do it (Head Look Controller,
Final IK): from the animated motion, never from rest offsets alone (some data sets' rest poses lie on
their side). Pure numpy.

Only bones take a role (`Skeleton.bones`: a glTF's nodes but the mesh nodes that are no skin joint nor an
ancestor of one, which a rig may name `Robot_Head` or `Robot_ArmLeft` beside its bones; a mesh node that
is a joint is one); the scene's `joints` may name any node. Names (docs/motion.md has the table): a name is cut into lower-case words at separators and case
changes, after dropping a namespace (`mixamorig:`, `Armature|`) and a `DEF-`/`ORG-` prefix:
`mixamorig:LeftEye` -> (left, eye), `spine_03` -> (spine, 03), `Bip01 L Clavicle` -> (bip01, l, clavicle).
- head: the joint whose last word is "head" (not `HeadTop_End`); nearest the root if several.
- neck: the joint above the chest with a word starting "neck" nearest the head (`Neck1`, `upperneck`).
- chest: the spine-like joint (a word starting spine, chest, thorax, torso, back, abdomen) nearest below
  the neck or head (`Spine2`, `spine_03`, `spine3`, `Chest2`, `thorax`, `chest`, `Bip01 Spine2`).
- eyes: a left/right pair below the head with the word "eye" (`LeftEye`, `eye.L`, `lEye`, `FACIAL_L_Eye`).
Structure, when names do not decide: the chest is the nearest common ancestor of the shoulders (the
highest left/right pair whose common ancestor is on the way to the head, of the pairs that hang limbs:
not a head's hair buns), the head the first joint up the chain above it with a left/right pair among its
children (eyes, ears, hair), else the chain's end (Rigify's `DEF-spine.006`, not a bang's tip below it). Left/right pairs: two joints whose names differ only by
left/right, a separate L/R, a leading l/r (`lfemur`/`rfemur`) or a capital L/R glued at the end
(`ShoulderL`).

Humanoid roles, for retargeting (`map_humanoid`): chest, neck and head as above; each hand and foot the
side joint nearest the root with a word containing hand/wrist (below the chest) or foot/ankle (not below
it); up each limb by structure, passing twist/roll joints: forearm, upper arm and a shoulder (clavicle)
when the upper arm's parent is a side joint; shin and thigh; the hips the common ancestor of the thighs
and the chest, the spine the hips' child on the way to the chest.
"""

from __future__ import annotations

import re

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import GAZE_ROLES, GazeRig, Skeleton
from gazeiga.errors import MotionError

SPINE_WORDS = ("spine", "chest", "thorax", "torso", "back", "upperchest", "abdomen")
_PREFIX = re.compile(r"^(def|org|mch)[-_.]", re.IGNORECASE)
_WORDS = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+")
_SIDE_TOKEN = re.compile(r"(?<![A-Za-z])([LlRr])(?![a-z])")
_SIDE_WORD = re.compile(r"(left|right)", re.IGNORECASE)
_SIDE_GLUED = re.compile(r"(?<=[a-z])([LR])$")     # a capital side letter glued at the end: ShoulderL, UpperArmR


def words(name: str) -> tuple:
    """Lower-case words of a joint name, without namespace and DEF-/ORG-/MCH- prefix."""
    base = _PREFIX.sub("", re.split(r"[:|]", name)[-1])
    return tuple(w.lower() for w in _WORDS.findall(base))


def _swapped(name: str) -> list:
    """(other side's name, this side: +1 left, -1 right) for every way `name` could name a side."""
    out = []
    flip = {"l": "r", "r": "l", "L": "R", "R": "L"}
    for m in _SIDE_WORD.finditer(name):
        word = m.group(1)
        other = {"left": "right", "right": "left"}[word.lower()]
        other = other.upper() if word.isupper() else other.capitalize() if word[0].isupper() else other
        out.append((name[:m.start()] + other + name[m.end():], 1 if word.lower() == "left" else -1))
    for m in (*_SIDE_TOKEN.finditer(name), *_SIDE_GLUED.finditer(name)):
        c = m.group(1)
        out.append((name[:m.start()] + flip[c] + name[m.end():], 1 if c in "lL" else -1))
    if name[:1] in flip:   # a leading l/r glued to the word: CMU's ASF names (lfemur), Daz (lThigh)
        out.append((flip[name[0]] + name[1:], 1 if name[0] in "lL" else -1))
    return out


def side_pairs(skeleton: Skeleton) -> list:
    """[(left index, right index)] of every left/right pair of joints, in skeleton order."""
    index = {n: i for i, n in enumerate(skeleton.names) if skeleton.is_bone(i)}
    pairs = set()
    for name, i in index.items():
        for other, side in _swapped(name):
            j = index.get(other)
            if j is not None and j != i:
                pairs.add((i, j) if side > 0 else (j, i))
    return sorted(pairs)


def _common_ancestor(skeleton: Skeleton, a: int, b: int) -> int:
    above = set(skeleton.ancestors(a))
    return next(j for j in skeleton.ancestors(b) if j in above)


def _depth(skeleton: Skeleton, j: int) -> int:
    return len(skeleton.ancestors(j))


def _head_by_name(skeleton: Skeleton) -> int | None:
    found = [j for j, n in enumerate(skeleton.names) if words(n)[-1:] == ("head",) and skeleton.is_bone(j)]
    return min(found, key=lambda j: _depth(skeleton, j)) if found else None


def _chest_by_structure(skeleton: Skeleton, pairs: list, head: int | None) -> int | None:
    """The nearest common ancestor of the shoulders: of the pairs whose common ancestor lies on the way to
    the head (or has a non-side child going on up) and that hang limbs (a joint with at least half the
    joints below it of the largest such pair: arms, not a head's hair buns or ears), the one highest up."""
    sided = {j for p in pairs for j in p}
    kids = skeleton.children()
    found = []
    for left, right in pairs:
        c = _common_ancestor(skeleton, left, right)
        if head is not None:
            if c not in skeleton.ancestors(head) or c == head:
                continue
        elif not any(k not in sided and kids[k] for k in kids[c]):
            continue
        found.append((c, _subtree(kids, left)))
    largest = max((n for _, n in found), default=0)
    limbs = [c for c, n in found if 2 * n >= largest]
    return max(limbs, key=lambda c: _depth(skeleton, c)) if limbs else None


def _subtree(kids: list, j: int) -> int:
    """How many joints hang below j, itself included."""
    return 1 + sum(_subtree(kids, k) for k in kids[j])


def _chain_end(skeleton: Skeleton, chest: int, pairs: list) -> int | None:
    """The head: up the chain above the chest, each step to the child that is no side joint (of several,
    the one with the most joints below it: the neck, not a scarf), ending at the first joint with a
    left/right pair among its children (eyes, ears, hair) or at the chain's end; a last joint named like an
    end marker (`HeadTop_End`, `head_nub`) gives way to its parent."""
    sided = {j for p in pairs for j in p}
    kids = skeleton.children()
    j, path = chest, []
    while up := [k for k in kids[j] if k not in sided and skeleton.is_bone(k)]:
        sizes = sorted((_subtree(kids, k) for k in up), reverse=True)
        if len(sizes) > 1 and sizes[0] == sizes[1]:
            break
        j = max(up, key=lambda k: _subtree(kids, k))
        path.append(j)
        if any(a in kids[j] and b in kids[j] for a, b in pairs):
            return j
    if len(path) > 1 and {"end", "top", "nub", "tip"} & set(words(skeleton.names[path[-1]])):
        path.pop()
    return path[-1] if path else None


def map_joints(skeleton: Skeleton, given: dict | None = None) -> tuple[dict, dict]:
    """({role: joint index or None (eyes)}, {role: how it was decided}) for chest, neck, head, eye_l,
    eye_r. `given`: role -> joint name, from the scene (it wins). MotionError when it cannot decide."""
    given = dict(given or {})
    index = {n: i for i, n in enumerate(skeleton.names)}
    joints, how = {}, {}
    for role, name in given.items():
        if role not in GAZE_ROLES:
            raise MotionError(f"joints: unknown role {role!r}; the roles are {', '.join(GAZE_ROLES)}")
        if name not in index:
            raise MotionError(f"joints: {role} = {name!r} is not a joint of this skeleton; its joints are "
                           f"{_listing(skeleton)}")
        joints[role], how[role] = index[name], "given in the scene"
    twice = [n for n in set(given.values()) if list(given.values()).count(n) > 1]
    if twice:
        raise MotionError(f"joints: {twice[0]!r} is given for two roles; each role needs a joint of its own")
    pairs = side_pairs(skeleton)
    if "head" not in joints:
        head = _head_by_name(skeleton)
        if head is not None:
            joints["head"], how["head"] = head, "by name"
    if "chest" not in joints:
        chest = _chest_by_name(skeleton, joints.get("head"))
        if chest is not None:
            joints["chest"], how["chest"] = chest, "by name: the spine joint nearest the neck"
        elif (chest := _chest_by_structure(skeleton, pairs, joints.get("head"))) is not None:
            joints["chest"], how["chest"] = chest, "by structure: the common ancestor of the shoulders"
    if "head" not in joints and "chest" in joints:
        head = _chain_end(skeleton, joints["chest"], pairs)
        if head is not None:
            joints["head"], how["head"] = head, "by structure: the end of the chain above the chest"
    for role in ("head", "chest"):
        if role not in joints:
            raise MotionError(f"cannot tell which joint is the {role}; name it in the scene's [character] joints = "
                           f"{{ {role} = \"...\" }}; this skeleton's joints are {_listing(skeleton)}")
    if joints["chest"] not in skeleton.ancestors(joints["head"]) or joints["chest"] == joints["head"]:
        raise MotionError(f"the chest {skeleton.names[joints['chest']]!r} is not above the head "
                       f"{skeleton.names[joints['head']]!r}; name both in the scene's [character] joints")
    if "neck" not in joints:
        joints["neck"], how["neck"] = _neck(skeleton, joints["chest"], joints["head"])
    if "eye_l" not in joints and "eye_r" not in joints:
        eyes = _eyes(skeleton, joints["head"], pairs)
        if eyes is not None:
            joints["eye_l"], joints["eye_r"] = eyes
            how["eye_l"] = how["eye_r"] = "by name"
    if ("eye_l" in joints) != ("eye_r" in joints):
        raise MotionError("joints: give both eye_l and eye_r, or neither (then gazeiga adds virtual eyes)")
    return joints, how


def _chest_by_name(skeleton: Skeleton, head: int | None) -> int | None:
    if head is None:
        return None
    for j in skeleton.ancestors(head)[1:]:
        if any(w.startswith(s) for w in words(skeleton.names[j]) for s in SPINE_WORDS):
            return j
    return None


def _neck(skeleton: Skeleton, chest: int, head: int) -> tuple:
    between = skeleton.ancestors(head)[1:]
    between = between[:between.index(chest)]            # head's parent ... chest's child
    for j in between:
        if any(w.startswith("neck") or w.endswith("neck") for w in words(skeleton.names[j])):
            return j, "by name"
    if between:
        return between[-1], "by structure: the chest's child on the way to the head"
    return None, "none: the head hangs from the chest"


def _eyes(skeleton: Skeleton, head: int, pairs: list):
    for left, right in pairs:
        if "eye" in words(skeleton.names[left]) and head in skeleton.ancestors(left)[1:]:
            return left, right
    return None


def _listing(skeleton: Skeleton, most: int = 40) -> str:
    bones = [n for j, n in enumerate(skeleton.names) if skeleton.is_bone(j)]
    names = bones[:most] + ([f"... ({len(bones)} in all)"] if len(bones) > most else [])
    return ", ".join(names)


def trunk_pairs(world: np.ndarray, skeleton: Skeleton, pairs: list) -> list:
    """The left/right pairs where the limbs leave the trunk (hips, shoulders): of the pairs whose two
    joints lie apart, those with no such pair above them. A hand or foot swings across the body as
    he walks; the top of a limb hardly does."""
    positions = world[:, :, :3, 3]
    apart = np.linalg.norm(positions[:, [p[0] for p in pairs]] - positions[:, [p[1] for p in pairs]], axis=2)
    apart = np.median(apart, axis=0)
    wide = {p for p, d in zip(pairs, apart) if d > 0.1 * apart.max()}
    sided = {j: p for p in wide for j in p}
    return [p for p in wide if not any(a in sided for a in skeleton.ancestors(p[0])[1:])]


def character_axes(world: np.ndarray, skeleton: Skeleton, joints: dict, pairs: list) -> np.ndarray:
    """(T, 3, 3) the character's axes at each frame, columns (left, up, forward), from world transforms
    (T, J, 4, 4) of the animated take: up from the hips to the head, left from the left/right pairs where
    the limbs leave the trunk, forward = left x up."""
    positions = world[:, :, :3, 3]
    below = [p for p in pairs if joints["chest"] not in skeleton.ancestors(p[0])]
    hips = (positions[:, [p[0] for p in below[:1]]] + positions[:, [p[1] for p in below[:1]]]).mean(axis=1) / 2 \
        if below else positions[:, 0]
    up = geometry.unit(positions[:, joints["head"]] - hips)
    # Not the head's own pairs (eyes, ears): they turn with the head, and the body's left must not.
    body = [p for p in pairs if joints["head"] not in skeleton.ancestors(p[0])]
    if not body:
        raise MotionError("the skeleton has no left/right pairs of joints (LeftArm/RightArm, thigh_l/thigh_r, ...), "
                       "so its left cannot be told; name its joints with Left/Right")
    across = sum(geometry.unit(positions[:, left] - positions[:, right]) for left, right in trunk_pairs(world, skeleton, body))
    left = across - np.sum(across * up, axis=1, keepdims=True) * up
    if np.any(np.linalg.norm(left, axis=1) < 1e-6):
        raise MotionError("the skeleton's left/right pairs do not point across its body; check their names")
    left = geometry.unit(left)
    return np.stack([left, up, np.cross(left, up)], axis=-1)


def look_axes(world: np.ndarray, axes: np.ndarray, j: int) -> np.ndarray:
    """(3, 3) joint j's look frame in its own frame: inverse(R_j) x the character's axes, averaged over
    the frames (world (T, J, 4, 4), axes (T, 3, 3)), so no single frame's pose decides it."""
    per_frame = np.swapaxes(world[:, j, :3, :3], 1, 2) @ axes
    return geometry.nearest_rotation(per_frame.mean(axis=0))


SNAP_UP_DEG = 45.0              # see file_up


def file_up(ups: np.ndarray) -> np.ndarray:
    """His up in the file's axes from the hips-to-head directions of every frame (T, 3): their mean,
    snapped to the nearest of the file's six axis directions when within SNAP_UP_DEG of it. A take that
    bends over for half its length (picking something up) tilts the mean; files are written with an
    axis up (y, or z from Blender and Unreal), whatever the rest pose."""
    mean = geometry.unit(ups.mean(axis=0))
    axis = np.zeros(3)
    axis[np.argmax(np.abs(mean))] = np.sign(mean[np.argmax(np.abs(mean))])
    return axis if np.degrees(np.arccos(np.clip(mean @ axis, -1.0, 1.0))) <= SNAP_UP_DEG else mean


def build_rig(world: np.ndarray, skeleton: Skeleton, joints: dict, how: dict,
              rest: np.ndarray | None = None, path: np.ndarray | None = None,
              dt: float | None = None) -> tuple[GazeRig, np.ndarray]:
    """The rig (every joint's look axes from the animated take; the controller uses the mapped ones, the
    renderer all) and the character's axes (T, 3, 3). rest: (J, 4, 4) world transforms of the rest pose
    (a BVH's: every rotation zero; a character's: its rest rotations), for where the face points. path:
    (T, 3) the positions of the joint that carries him (the pelvis), frames dt s apart: his direction of
    travel, for a face that neither the rest pose nor the chest's frame tells."""
    axes = character_axes(world, skeleton, joints, side_pairs(skeleton))
    look = np.stack([look_axes(world, axes, j) for j in range(skeleton.n_joints)])   # every joint: the body draws
    face = _face_axes(rest, skeleton, joints, look[joints["chest"]])
    chest, head = joints["chest"], joints["head"]
    if face is None and not _frames_agree(world, chest, head):
        # The chest's axes mean nothing in the head's frame, and the head's own average against his
        # trunk carries the trunk's twist and lean (9 deg on CMU's 131_01): his travel and the head's bone.
        travel = None if path is None or dt is None else straight_travel(path, axes, world[:, head, :3, 3], dt)
        look[head] = motion_face(world[:, head, :3, :3], *_head_landmarks(skeleton, head), axes, travel)
    for role in ("head", "eye_l", "eye_r"):
        if joints.get(role) is not None:
            j = joints[role]
            if face is not None:
                look[j] = geometry.nearest_rotation(rest[j, :3, :3].T @ face)
            elif _frames_agree(world, chest, j):
                look[j] = look[chest]
            elif j != head:                           # an eye's frame: from the head's face, through the
                look[j] = _carried(world, head, j) @ look[head]      # eye's average turn in the head
    return GazeRig({r: j for r, j in joints.items() if j is not None}, look, how=how), axes


# His travel counts as where he faces where it turns slower than this, at a walk (this many trunk lengths,
# pelvis to head, per second: 0.5 is about 0.4 m/s) and within STRAIGHT_FACING_DEG of his trunk's
# forward (not a side step nor walking backwards); velocities over TRAVEL_WINDOW_S, a stride, so the
# gait's sway averages out.
STRAIGHT_TURN_DEG_S = 15.0
WALKING_TRUNKS_S = 0.5
STRAIGHT_FACING_DEG = 45.0
TRAVEL_WINDOW_S = 1.0


def straight_travel(path: np.ndarray, axes: np.ndarray, head: np.ndarray, dt: float) -> np.ndarray:
    """(T, 3) his horizontal direction of travel (unit) at the frames where he walks straight ahead,
    zero elsewhere: from the pelvis's positions path (T, 3), his axes (T, 3, 3) (up: their mean) and the
    head's positions head (T, 3), frames dt s apart."""
    n, half = len(path), max(1, int(round(TRAVEL_WINDOW_S / dt / 2)))
    out = np.zeros((n, 3))
    if n <= 4 * half:
        return out
    up = file_up(axes[:, :, 1])
    velocity = (path[2 * half:] - path[:-2 * half]) / (2 * half * dt)          # frames half .. n - half - 1
    velocity -= np.outer(velocity @ up, up)
    speed = np.linalg.norm(velocity, axis=1)
    direction = geometry.unit(velocity)
    turn = np.zeros(len(velocity))                                             # deg/s, over the window
    turn[half:-half] = np.degrees(np.arccos(np.clip(np.sum(direction[2 * half:] * direction[:-2 * half], axis=1),
                                                    -1.0, 1.0))) / (2 * half * dt)
    turn[:half] = turn[-half:] = np.inf
    trunk = np.median(np.linalg.norm(head - path, axis=1))
    facing = np.sum(direction * geometry.unit(axes[half:n - half, :, 2]), axis=1)
    straight = (turn < STRAIGHT_TURN_DEG_S) & (speed > WALKING_TRUNKS_S * trunk) \
        & (facing > np.cos(np.radians(STRAIGHT_FACING_DEG)))
    out[half:n - half][straight] = direction[straight]
    return out


def motion_face(head: np.ndarray, bone: np.ndarray | None, across: np.ndarray | None, axes: np.ndarray,
                travel: np.ndarray | None) -> np.ndarray:
    """(3, 3) the face's look axes in the head's frame from the head's world rotations head (T, 3, 3).
    The head's own landmarks first (anatomy, whatever the joints' frames): up along its bone (bone (3,):
    from the head joint to the top of the head), left across its eyes (across (3,): right eye to left).
    What they leave open from the motion: up so the head is level on average (not the actor's pitch when
    the bone tells: he may look down the whole take, 45 deg on CMU's 131_02); forward so it faces his
    straight travel (T, 3) on average (none: his trunk's forward, axes (T, 3, 3))."""
    inverse = np.swapaxes(head, 1, 2)
    level = geometry.unit((inverse @ file_up(axes[:, :, 1])).mean(axis=0))
    up = geometry.unit(bone) if bone is not None else level
    if across is not None:
        left = geometry.unit(across)
        if bone is None:
            up = _across(level, left)
        return np.stack([_across(left, up), up, np.cross(_across(left, up), up)], axis=1)
    ahead = travel if travel is not None and np.any(travel) else axes[:, :, 2]
    forward = _across((inverse @ ahead[..., None])[..., 0].sum(axis=0), up)  # zero rows add nothing
    return np.stack([np.cross(up, forward), up, forward], axis=1)


def _across(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(3,) v's unit part across the unit axis (any direction across it when v lies along it)."""
    out = v - (v @ axis) * axis
    if np.linalg.norm(out) < 1e-6 * max(1.0, np.linalg.norm(v)):
        out = np.cross(np.eye(3)[np.argmin(np.abs(axis))], axis)
    return geometry.unit(out)


def _head_landmarks(skeleton: Skeleton, head: int) -> tuple:
    """(bone, across) in the head's own frame, each (3,) or None: its bone (its End Site, or its one
    child that is no side joint: `HeadTop_End`), and from its right to its left child of a left/right
    pair (the eyes)."""
    pairs = side_pairs(skeleton)
    kids = skeleton.children()[head]
    sided = {j for p in pairs for j in p}
    ends = [k for k in kids if k not in sided]
    bone = skeleton.offsets[ends[0]] if len(ends) == 1 else skeleton.ends[head] \
        if not ends and skeleton.ends is not None else None
    eyes = [p for p in pairs if p[0] in kids and p[1] in kids]
    across = skeleton.offsets[eyes[0][0]] - skeleton.offsets[eyes[0][1]] if eyes else None
    return tuple(None if v is None or np.linalg.norm(v) < 1e-9 else np.asarray(v, float) for v in (bone, across))


def _carried(world: np.ndarray, a: int, b: int) -> np.ndarray:
    """(3, 3) joint a's frame in joint b's, averaged over the take (world (T, J, 4, 4))."""
    return geometry.nearest_rotation((np.swapaxes(world[:, b, :3, :3], 1, 2) @ world[:, a, :3, :3]).mean(axis=0))


def _frames_agree(world: np.ndarray, a: int, b: int, most_deg: float = 45.0) -> bool:
    """Whether joints a's and b's frames are within most_deg of each other on average over the take
    (world (T, J, 4, 4)): a BVH whose joints' frames are the world's at rest (CMU's: chest to head
    about 12 deg on 131_01), not one whose every bone lies along its own local x (168 deg)."""
    relative = geometry.nearest_rotation((np.swapaxes(world[:, a, :3, :3], 1, 2) @ world[:, b, :3, :3]).mean(axis=0))
    return bool(np.trace(relative) > 1.0 + 2.0 * np.cos(np.radians(most_deg)))


def _face_axes(rest: np.ndarray | None, skeleton: Skeleton, joints: dict, chest: np.ndarray) -> np.ndarray | None:
    """(3, 3) the face's left, up and forward in the world of the rest pose, or None: use the chest's
    look axes. A BVH joint's frame is the world's in the rest pose (it has no joint orient), and a
    character's rest pose stands as its file's axes say; there the face points where the body faces:
    so the rest pose's axes (up from the hips to the head, left from the hips and shoulders), whichever
    way it lies. Not the head's own average over the take, which carries the actor's habit (an actor
    who keeps looking down: 20-30 degrees on CMU's 131_02 and 131_03) into where the face is. When the
    rest pose tells nothing (zero offsets, position channels) or is no standing pose (over 45 degrees from
    the animated trunk's, `chest`: the chest's look axes in its own frame), None."""
    if rest is None:
        return None
    try:
        axes = character_axes(rest[None], skeleton, joints, side_pairs(skeleton))[0]
    except (MotionError, ValueError, FloatingPointError):
        return None
    in_chest = rest[joints["chest"], :3, :3].T @ axes
    if not np.all(np.isfinite(axes)) or np.trace(in_chest.T @ chest) < 1.0 + 2.0 * np.cos(np.radians(45.0)):
        return None
    return axes


LIMB_ROLES = ("shoulder", "upper_arm", "forearm", "hand", "thigh", "shin", "foot", "hand_ik", "foot_ik")
HUMANOID_ROLES = ("hips", "spine", "chest", "neck", "head") + tuple(f"{r}_{s}" for s in "lr" for r in LIMB_ROLES)
OPTIONAL_ROLES = ("spine", "neck") + tuple(f"{r}_{s}" for s in "lr" for r in ("shoulder", "hand", "foot", "hand_ik",
                                                                               "foot_ik"))
_LIMB_ENDS = {"hand": (("hand", "wrist"), True), "foot": (("foot", "ankle"), False)}   # words, below the chest
_LIMB_CHAINS = {"hand": ("forearm", "upper_arm", "shoulder"), "foot": ("shin", "thigh")}
_PASSED = ("twist", "roll")


def map_humanoid(skeleton: Skeleton, given: dict | None = None) -> tuple[dict, dict]:
    """({role: joint index}, {role: how it was decided}) for the HUMANOID_ROLES this skeleton has (see
    the module's docstring). `given`: role -> joint name (any humanoid or gaze role; it wins). MotionError
    naming the role, the roles found and the joints when a role outside OPTIONAL_ROLES is missing."""
    given = dict(given or {})
    index = {n: i for i, n in enumerate(skeleton.names)}
    for role, name in given.items():
        if role not in HUMANOID_ROLES and role not in GAZE_ROLES:
            raise MotionError(f"joints: unknown role {role!r}; the roles are {', '.join(HUMANOID_ROLES)}")
        if name not in index:
            raise MotionError(f"joints: {role} = {name!r} is not a joint of this skeleton; its joints are "
                              f"{_listing(skeleton)}")
    gaze, gaze_how = map_joints(skeleton, {r: n for r, n in given.items() if r in GAZE_ROLES})
    joints = {r: gaze[r] for r in ("chest", "neck", "head") if gaze.get(r) is not None}
    how = {r: gaze_how[r] for r in joints}
    for role, name in given.items():
        if role in HUMANOID_ROLES:
            joints[role], how[role] = index[name], "given in the scene"
    pairs = side_pairs(skeleton)
    for end in _LIMB_ENDS:
        for k, side in enumerate("lr"):
            _map_limb(skeleton, joints, how, given, pairs, end, k, side)
    if "hips" not in joints and "thigh_l" in joints and "thigh_r" in joints:
        legs = _common_ancestor(skeleton, joints["thigh_l"], joints["thigh_r"])
        joints["hips"] = _common_ancestor(skeleton, legs, joints["chest"])
        how["hips"] = "by structure: the common ancestor of the thighs and the chest"
    if "spine" not in joints and "hips" in joints and joints["hips"] in skeleton.ancestors(joints["chest"])[1:]:
        path = skeleton.ancestors(joints["chest"])
        spine = path[path.index(joints["hips"]) - 1]
        if spine != joints["chest"]:
            joints["spine"], how["spine"] = spine, "by structure: the hips' child on the way to the chest"
    missing = [r for r in HUMANOID_ROLES if r not in joints and r not in OPTIONAL_ROLES]
    if missing:
        found = ", ".join(f"{r} {skeleton.names[j]!r}" for r, j in joints.items())
        more = f" (nor {', '.join(missing[1:])})" if missing[1:] else ""
        raise MotionError(f"cannot tell which joint is the {missing[0]}{more}; found: {found}; name it in "
                          f"joints = {{ {missing[0]} = \"...\" }}; this skeleton's joints are {_listing(skeleton)}")
    return joints, how


def _map_limb(skeleton: Skeleton, joints: dict, how: dict, given: dict, pairs: list, end: str, k: int,
              side: str) -> None:
    """Map one arm (end "hand") or leg ("foot") of side k (0 left, 1 right) into joints/how: from the
    side joint named like its end nearest the root, up by structure; a joint so named that is not at
    the end of a limb (its parent and grandparent not side joints: an IK target hanging from the root)
    is the `{end}_ik` role; without a named end, the longest chain of side joints down from the trunk."""
    names, below_chest = _LIMB_ENDS[end]
    sided = {j for p in pairs for j in p}
    found = [p[k] for p in pairs if any(w in "".join(words(skeleton.names[p[k]])) for w in names)
             and (joints["chest"] in skeleton.ancestors(p[k])[1:]) == below_chest
             and joints["head"] not in skeleton.ancestors(p[k])]
    in_limb = [j for j in found if _limb_parent(skeleton, j) in sided
               and _limb_parent(skeleton, _limb_parent(skeleton, j)) in sided]
    role, ik = f"{end}_{side}", f"{end}_ik_{side}"
    if role not in joints and in_limb:
        joints[role], how[role] = min(in_limb, key=lambda j: _depth(skeleton, j)), "by name"
    if ik not in joints and (outside := [j for j in found if j not in in_limb]):
        joints[ik], how[ik] = min(outside, key=lambda j: _depth(skeleton, j)), "by name: an IK target off the limb"
    if role not in joints and f"{_LIMB_CHAINS[end][0]}_{side}" not in joints:
        _limb_by_structure(skeleton, joints, how, sided, end, k, side, below_chest)
        return
    j = joints.get(role)
    for up in _LIMB_CHAINS[end]:
        if j is None:
            break
        parent = _limb_parent(skeleton, j)
        if up == "shoulder" and (parent not in sided or f"{up}_{side}" in given):
            break
        if f"{up}_{side}" not in joints and parent >= 0:
            joints[f"{up}_{side}"], how[f"{up}_{side}"] = parent, "by structure: up the limb"
        j = joints.get(f"{up}_{side}")


def _limb_by_structure(skeleton, joints, how, sided, end, k, side, below_chest) -> None:
    """The limb as the longest chain down from a side joint hanging from the trunk, following the one
    child that has children of its own (or a lone side joint): an arm is (shoulder when its first bone
    is under half the next,) upper arm, forearm, hand; a leg thigh, shin, foot."""
    kids = skeleton.children()
    side_of = {j: i for left, right in side_pairs(skeleton) for i, j in enumerate((left, right))}
    tops = [j for j in sided if side_of[j] == k and skeleton.parents[j] not in sided
            and (joints["chest"] in skeleton.ancestors(j)[1:]) == below_chest
            and joints["head"] not in skeleton.ancestors(j)]
    chains = []
    for j in tops:
        chain = [j]
        while True:
            real = [c for c in kids[chain[-1]] if kids[c] and skeleton.is_bone(c)] or \
                [c for c in kids[chain[-1]] if c in sided]
            if len(real) != 1:
                break
            chain.append(real[0])
        chains.append(chain)
    if not chains:
        return
    chain = max(chains, key=len)
    parts = ("thigh", "shin", "foot")
    if end == "hand":
        bones = [np.linalg.norm(skeleton.offsets[j]) for j in chain[1:3]]
        clavicle = len(chain) >= 3 and bones[0] < 0.5 * bones[1]
        parts = ("shoulder", "upper_arm", "forearm", "hand") if clavicle else ("upper_arm", "forearm", "hand")
    for part, j in zip(parts, chain):
        joints.setdefault(f"{part}_{side}", j)
        how.setdefault(f"{part}_{side}", "by structure: the chain of side joints from the trunk")


def _limb_parent(skeleton: Skeleton, j: int) -> int:
    """j's parent, passing twist and roll joints (`UpperArmTwist`, `LeftForeArmRoll`)."""
    j = skeleton.parents[j]
    while j >= 0 and any(p in "".join(words(skeleton.names[j])) for p in _PASSED):
        j = skeleton.parents[j]
    return j
