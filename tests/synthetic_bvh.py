"""Synthetic BVH takes in the conventions of real data sets, for the tests: each convention's joint names,
hierarchy, rotation orders, units and up axis, with a walk-like motion, and the odd cases of real files
(a rest pose lying on its side, position channels on every joint, zero-length joints, no indentation,
CRLF, a frame-0 reference pose).

A convention's layout (metres, y up, z forward, x left) is built from roles; `Take.head_forward` is the
head's forward in its own frame (where the face points), so a test can check where the head looks
with its own forward kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# name -> the names of each part. spine: root's children up to the chest (the chest last); neck: chest's
# child up to the head's parent; arm/leg: per side, {side} is filled with the side's spelling.
CONVENTIONS = {
    "cmu-asf": dict(root=None, hips="root", spine=["lowerback", "upperback", "thorax"], neck=["lowerneck", "upperneck"],
                    head="head", eyes=None, arm=["{s}clavicle", "{s}humerus", "{s}radius", "{s}wrist"],
                    leg=["{s}hipjoint", "{s}femur", "{s}tibia", "{s}foot", "{s}toes"], sides=("l", "r"), order="ZYX",
                    unit=1 / 0.056444, expect=("thorax", "upperneck", "head", None)),
    "cmu-motionbuilder": dict(root=None, hips="Hips", spine=["LowerBack", "Spine", "Spine1"], neck=["Neck", "Neck1"],
                              head="Head", eyes=None, arm=["{S}Shoulder", "{S}Arm", "{S}ForeArm", "{S}Hand"],
                              leg=["{s}HipJoint", "{S}UpLeg", "{S}Leg", "{S}Foot", "{S}ToeBase"],
                              sides=("Left", "Right"), order="ZYX", unit=1 / 0.056444, reference_frame=True,
                              expect=("Spine1", "Neck1", "Head", None)),
    "cmu-3dsmax": dict(root=None, hips="Hips", spine=["lowerback", "Chest", "Chest2"], neck=["lowerneck", "Neck"],
                       head="Head", eyes=None, arm=["{S}Collar", "{S}Shoulder", "{S}Elbow", "{S}Wrist"],
                       leg=["{s}HipJoint", "{S}Hip", "{S}Knee", "{S}Ankle", "{S}Toe"], sides=("Left", "Right"),
                       order="ZYX", unit=1 / 0.056444, expect=("Chest2", "Neck", "Head", None)),
    "cmu-daz": dict(root=None, hips="hip", spine=["abdomen", "chest"], neck=["neck"], head="head",
                    eyes=("leftEye", "rightEye"), arm=["{s}Collar", "{s}Shldr", "{s}ForeArm", "{s}Hand"],
                    leg=["{s}Thigh", "{s}Shin", "{s}Foot", "{s}Toe"], sides=("l", "r"), order="ZXY", unit=1 / 0.056444,
                    expect=("chest", "neck", "head", ("leftEye", "rightEye"))),
    "mixamo": dict(root=None, hips="mixamorig:Hips", spine=["mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2"],
                   neck=["mixamorig:Neck"], head="mixamorig:Head", head_top="mixamorig:HeadTop_End",
                   eyes=("mixamorig:LeftEye", "mixamorig:RightEye"),
                   arm=["mixamorig:{S}Shoulder", "mixamorig:{S}Arm", "mixamorig:{S}ForeArm", "mixamorig:{S}Hand"],
                   leg=["mixamorig:{S}UpLeg", "mixamorig:{S}Leg", "mixamorig:{S}Foot", "mixamorig:{S}ToeBase"],
                   sides=("Left", "Right"), order="ZXY", unit=100.0, positions_everywhere=True,
                   expect=("mixamorig:Spine2", "mixamorig:Neck", "mixamorig:Head",
                           ("mixamorig:LeftEye", "mixamorig:RightEye"))),
    "unreal": dict(root="root", hips="pelvis", spine=["spine_01", "spine_02", "spine_03"], neck=["neck_01"],
                   head="head", eyes=None, arm=["clavicle_{s}", "upperarm_{s}", "lowerarm_{s}", "hand_{s}"],
                   leg=["thigh_{s}", "calf_{s}", "foot_{s}", "ball_{s}"], sides=("l", "r"), order="XYZ",
                   unit=100.0, up="z", expect=("spine_03", "neck_01", "head", None)),
    "3dsmax-biped": dict(root="Bip01", hips="Bip01 Pelvis", spine=["Bip01 Spine", "Bip01 Spine1", "Bip01 Spine2"],
                         neck=["Bip01 Neck"], head="Bip01 Head", eyes=None,
                         arm=["Bip01 {S} Clavicle", "Bip01 {S} UpperArm", "Bip01 {S} Forearm", "Bip01 {S} Hand"],
                         leg=["Bip01 {S} Thigh", "Bip01 {S} Calf", "Bip01 {S} Foot", "Bip01 {S} Toe0"],
                         sides=("L", "R"), order="ZXY", unit=1 / 0.0254, up="z",
                         expect=("Bip01 Spine2", "Bip01 Neck", "Bip01 Head", None)),
    "smpl": dict(root=None, hips="pelvis", spine=["spine1", "spine2", "spine3"], neck=["neck"], head="head",
                 eyes=None, arm=["{s}_collar", "{s}_shoulder", "{s}_elbow", "{s}_wrist"],
                 leg=["{s}_hip", "{s}_knee", "{s}_ankle", "{s}_foot"], sides=("left", "right"), order="XYZ",
                 unit=1.0, expect=("spine3", "neck", "head", None)),
    "rigify": dict(root=None, hips="DEF-spine", spine=["DEF-spine.001", "DEF-spine.002", "DEF-spine.003"],
                   neck=["DEF-spine.004", "DEF-spine.005"], head="DEF-spine.006", eyes=None,
                   arm=["DEF-shoulder.{S1}", "DEF-upper_arm.{S1}", "DEF-forearm.{S1}", "DEF-hand.{S1}"],
                   leg=["DEF-thigh.{S1}", "DEF-shin.{S1}", "DEF-foot.{S1}", "DEF-toe.{S1}"], sides=("L", "R"),
                   order="XYZ", unit=1.0, up="z", expect=("DEF-spine.003", "DEF-spine.004", "DEF-spine.006", None)),
}
ORDERS = ("ZXY", "ZYX", "XYZ", "YXZ", "XZY", "YZX")
HEAD_HEIGHT_M = 1.50        # where the layout puts the head joint


def rot(axis: str, deg) -> np.ndarray:
    """(..., 3, 3) rotation about one axis (written here, independently of gazeiga)."""
    a = np.radians(np.asarray(deg, float))
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    k = 3 - i - j
    out[..., k, k] = 1.0
    out[..., i, i], out[..., i, j], out[..., j, i], out[..., j, j] = c, -s, s, c
    return out


def euler(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """R = R_order[0] R_order[1] R_order[2] (BVH's convention), written here independently of gazeiga."""
    out = rot(order[0], angles_deg[..., 0])
    for k in (1, 2):
        out = out @ rot(order[k], angles_deg[..., k])
    return out


@dataclass
class Take:
    text: str
    names: list
    head_forward: np.ndarray            # (3,) the face's direction in the head joint's own frame
    expect: tuple                       # (chest, neck, head, eyes or None)
    unit: float                         # file units per metre
    fps: float
    n_frames: int
    orders: dict = field(default_factory=dict)


def _layout(c: dict) -> list:
    """[(name, parent name, offset (3,) m, end site (3,) or None)] in file order (parents first)."""
    joints = []
    if c.get("root"):
        joints.append((c["root"], None, np.zeros(3), None))
    joints.append((c["hips"], c.get("root"), np.array([0.0, 0.92, 0.0]) if c.get("root") else np.zeros(3), None))
    sides = c["sides"]

    def side(name, k):
        s = sides[k]
        return name.format(s=s, S=s, S1=s)

    for k, x in ((0, 1.0), (1, -1.0)):
        legs = c["leg"]
        offsets = [np.zeros(3)] * (len(legs) - 4) + [np.array([0.09 * x, -0.06, 0.0]), np.array([0.0, -0.43, 0.0]),
                                                     np.array([0.0, -0.42, 0.0]), np.array([0.0, -0.05, 0.14])]
        parent = c["hips"]
        for name, off in zip(legs, offsets[-len(legs):]):
            joints.append((side(name, k), parent, off, np.array([0.0, 0.0, 0.05]) if name == legs[-1] else None))
            parent = side(name, k)
    parent, spine = c["hips"], c["spine"]
    for i, name in enumerate(spine):   # a zero-length first spine joint, as CMU's lowerback
        joints.append((name, parent, np.zeros(3) if i == 0 else np.array([0.0, 0.36 / (len(spine) - 1), 0.0]), None))
        parent = name
    chest = spine[-1]
    for i, name in enumerate(c["neck"]):
        joints.append((name, parent, np.array([0.0, 0.14 if i == 0 else 0.04, 0.0]), None))
        parent = name
    head_y = HEAD_HEIGHT_M - 0.92 - 0.36 - 0.14 - 0.04 * (len(c["neck"]) - 1)
    top = c.get("head_top")
    joints.append((c["head"], parent, np.array([0.0, head_y, 0.0]), None if (top or c["eyes"]) else np.array([0, 0.2, 0])))
    if top:
        joints.append((top, c["head"], np.array([0.0, 0.2, 0.0]), np.array([0.0, 0.02, 0.0])))
    for k, x in ((0, 1.0), (1, -1.0)):
        if c["eyes"]:
            joints.append((c["eyes"][k], c["head"], np.array([0.03 * x, 0.07, 0.08]), np.array([0.0, 0.0, 0.02])))
    for k, x in ((0, 1.0), (1, -1.0)):
        offsets = [np.array([0.03 * x, 0.12, 0.0]), np.array([0.14 * x, 0.02, 0.0]), np.array([0.0, -0.28, 0.0]),
                   np.array([0.0, -0.25, 0.0])]
        parent = chest
        for name, off in zip(c["arm"], offsets):
            joints.append((side(name, k), parent, off, np.array([0.0, -0.08, 0.0]) if name == c["arm"][-1] else None))
            parent = side(name, k)
    return joints


def _animation(names: list, c: dict, n: int, fps: float, turn_deg_s: float, bend: bool = False):
    """(root positions (N, 3) m, local rotations (N, J, 3, 3)) of an upright walk forward (+z) that
    turns slowly, in the layout's canonical frame (y up)."""
    t = np.arange(n) / fps
    phase = 2 * np.pi * 0.9 * t
    local = np.broadcast_to(np.eye(3), (n, len(names), 3, 3)).copy()
    heading = turn_deg_s * t
    hips = names.index(c["hips"])
    local[:, hips] = rot("Y", heading) @ rot("Z", 3 * np.sin(phase))
    forward = np.stack([np.sin(np.radians(heading)), np.zeros(n), np.cos(np.radians(heading))], axis=1)
    position = np.cumsum(forward * 1.1 / fps, axis=0) + np.array([0.0, 0.92, 0.0]) * (c.get("root") is None)
    position[:, 1] += 0.02 * np.cos(2 * phase)
    for k, sign in ((0, 1), (1, -1)):
        thigh = names.index(c["leg"][-4].format(s=c["sides"][k], S=c["sides"][k], S1=c["sides"][k]))
        arm = names.index(c["arm"][1].format(s=c["sides"][k], S=c["sides"][k], S1=c["sides"][k]))
        local[:, thigh] = rot("X", -25 * sign * np.sin(phase))
        local[:, arm] = rot("X", 20 * sign * np.sin(phase)) @ rot("Z", 8 * sign)
    local[:, names.index(c["spine"][-1])] = rot("Y", -6 * np.sin(phase))
    local[:, names.index(c["head"])] = rot("X", 3 * np.sin(2 * phase))     # the take's own head bob
    if bend:   # he bends over (to pick something up) for the middle half of the take
        down = np.clip(np.minimum(t - 0.25 * t[-1], 0.75 * t[-1] - t) / (0.1 * t[-1]), 0.0, 1.0)
        local[:, names.index(c["spine"][0])] = rot("X", 75.0 * down)
    return position, local


def make_take(convention: str, *, n_frames: int = 240, fps: float = 120.0, unit: float | None = None,
              up: str | None = None, side_lying: bool = False, mixed_orders: bool = False,
              positions_everywhere: bool | None = None, indent: str = "\t", newline: str = "\n",
              turn_deg_s: float = 0.0, reference_frame: bool | None = None, decimals: int = 6,
              bend_over: bool = False) -> Take:
    """A BVH take of `convention` (see CONVENTIONS) with the odd cases asked for."""
    c = CONVENTIONS[convention]
    unit = c["unit"] if unit is None else unit
    up = c.get("up", "y") if up is None else up
    everywhere = c.get("positions_everywhere", False) if positions_everywhere is None else positions_everywhere
    reference = c.get("reference_frame", False) if reference_frame is None else reference_frame
    layout = _layout(c)
    names = [j[0] for j in layout]
    position, local = _animation(names, c, n_frames, fps, turn_deg_s, bend_over)
    S = rot("Z", 90.0) if side_lying else np.eye(3)       # the rest pose lies on its side
    Q = rot("X", 90.0) if up == "z" else np.eye(3)        # y up -> z up, forward -> -y (Blender, Unreal)
    root = 0
    offsets = np.array([Q @ S @ j[2] for j in layout]) * unit
    ends = [None if j[3] is None else Q @ S @ j[3] * unit for j in layout]
    # The posed body stays the canonical one (seen through Q): every joint's frame is its canonical
    # frame times S^T, so a child's rotation is conjugated by M = Q S and the root's is Q R S^T Q^T.
    M = Q @ S
    root_rotation = Q @ local[:, root] @ S.T @ Q.T
    local = M @ local @ M.T
    local[:, root] = root_rotation
    position = position @ Q.T * unit
    orders = {name: (ORDERS[i % 6] if mixed_orders else c["order"]) for i, name in enumerate(names)}
    from gazeiga.anim.geometry import euler_angles

    angles = {name: euler_angles(local[:, i], orders[name]) for i, name in enumerate(names)}
    if reference:   # a T-pose in whole degrees before the take, as CMU's MotionBuilder-friendly release
        for k, name in enumerate(names):
            first = np.zeros((1, 3))
            if name in [c["arm"][1].format(s=s, S=s, S1=s) for s in c["sides"]]:
                first[0, 0] = 80.0 if name.startswith(c["arm"][1].format(s=c["sides"][0], S=c["sides"][0], S1=c["sides"][0])[:3]) else -80.0
            angles[name] = np.concatenate([first, angles[name]])
        position = np.concatenate([position[:1], position])
    head_forward = Q @ S @ np.array([0.0, 0.0, 1.0])
    text = _write(layout, names, offsets, ends, orders, angles, position, everywhere, indent, newline, fps, decimals)
    return Take(text, names, head_forward, c["expect"], unit, fps, len(position), orders)


def _write(layout, names, offsets, ends, orders, angles, position, everywhere, indent, newline, fps, decimals) -> str:
    kids = {n: [j for j in layout if j[1] == n] for n in names}
    lines = ["HIERARCHY"]

    def joint(k, depth):
        name, parent = layout[k][0], layout[k][1]
        pad = indent * depth
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        positions = parent is None or everywhere
        shown = np.zeros(3) if (positions and parent is not None) else offsets[k]   # channels carry it instead
        lines.append(f"{pad}{indent}OFFSET {' '.join(f'{v:.6f}' for v in shown)}")
        rotations = " ".join(f"{a}rotation" for a in orders[name])
        lines.append(f"{pad}{indent}CHANNELS {6 if positions else 3} "
                     + ("Xposition Yposition Zposition " if positions else "") + rotations)
        for child in kids[name]:
            joint(names.index(child[0]), depth + 1)
        if ends[k] is not None:
            lines.extend([f"{pad}{indent}End Site", f"{pad}{indent}{{",
                          f"{pad}{indent * 2}OFFSET {' '.join(f'{v:.6f}' for v in ends[k])}", f"{pad}{indent}}}"])
        lines.append(f"{pad}}}")

    joint(0, 0)
    n = len(position)
    lines += ["MOTION", f"Frames: {n}", f"Frame Time: {1.0 / fps:.7f}"]
    for f in range(n):
        values = []
        for k, name in enumerate(names):
            if layout[k][1] is None:
                values += list(position[f])
            elif everywhere:
                values += list(offsets[k])
            values += list(angles[name][f])
        lines.append(" ".join(f"{v:.{decimals}f}" for v in values))
    return newline.join(lines) + newline
