"""Synthetic glTF characters for the tests, written byte by byte (no exporter): a few bones (hips, spine,
chest, neck, head, shoulders, legs), a skinned box body, a rigid hat on the head, an optional matrix node,
an armature with odd axes and units (rotated -90 degrees about x, scaled 0.01 over centimetre bones),
joints/weights in every accessor component type glTF allows, the whole character turned about in its file
(facing -z, as VRM 0.x), and a head node whose rest rotation is not the pose its skin and clip show."""

from __future__ import annotations

import base64
import json
import re
import struct

import numpy as np

from gazeiga.anim import geometry

# (name, parent, translation in metres in the parent's frame, +x the character's left)
BONES = (("Hips", None, (0.0, 0.95, 0.0)), ("Spine", "Hips", (0.0, 0.15, 0.0)), ("Chest", "Spine", (0.0, 0.2, 0.0)),
         ("Neck", "Chest", (0.0, 0.2, 0.0)), ("Head", "Neck", (0.0, 0.1, 0.0)),
         ("ShoulderL", "Chest", (0.18, 0.15, 0.0)), ("ShoulderR", "Chest", (-0.18, 0.15, 0.0)),
         ("UpperLegL", "Hips", (0.1, -0.05, 0.0)), ("UpperLegR", "Hips", (-0.1, -0.05, 0.0)))
# limbs=True: arms hanging from the shoulders and legs down to the toes, for a BVH take retargeted onto it.
LIMB_BONES = (("UpperArmL", "ShoulderL", (0.12, 0.0, 0.0)), ("LowerArmL", "UpperArmL", (0.0, -0.28, 0.0)),
              ("HandL", "LowerArmL", (0.0, -0.25, 0.0)), ("UpperArmR", "ShoulderR", (-0.12, 0.0, 0.0)),
              ("LowerArmR", "UpperArmR", (0.0, -0.28, 0.0)), ("HandR", "LowerArmR", (0.0, -0.25, 0.0)),
              ("LowerLegL", "UpperLegL", (0.0, -0.43, 0.0)), ("FootL", "LowerLegL", (0.0, -0.42, 0.0)),
              ("ToesL", "FootL", (0.0, -0.05, 0.12)), ("LowerLegR", "UpperLegR", (0.0, -0.43, 0.0)),
              ("FootR", "LowerLegR", (0.0, -0.42, 0.0)), ("ToesR", "FootR", (0.0, -0.05, 0.12)))
# eye_bones=True: VRM-style eye bones in the head (no mesh on them), for a VRM's look-at range maps.
EYE_BONES = (("LeftEye", "Head", (0.035, 0.07, 0.09)), ("RightEye", "Head", (-0.035, 0.07, 0.09)))
WEIGHTS = {"float": (5126, np.float32, False), "u8": (5121, np.uint8, True), "u16": (5123, np.uint16, True)}
JOINTS = {"u8": (5121, np.uint8), "u16": (5123, np.uint16)}


class _Blob:
    def __init__(self):
        self.data, self.views, self.accessors = bytearray(), [], []

    def add(self, array: np.ndarray, kind: str, component: int, normalized: bool = False, minmax: bool = False) -> int:
        self.data += b"\0" * (-len(self.data) % 4)
        raw = np.ascontiguousarray(array).tobytes()
        self.views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)})
        self.data += raw
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "count": len(array), "type": kind}
        if normalized:
            acc["normalized"] = True
        if minmax:
            flat = np.asarray(array, float).reshape(len(array), -1)
            acc["min"], acc["max"] = flat.min(0).tolist(), flat.max(0).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _box(lo, hi):
    """(8, 3) corners and (12, 3) triangles of an axis box."""
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], np.float32)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                  [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.uint16)
    return c, f


def make_character(*, odd_axes: bool = False, weights: str = "float", joints: str = "u8", matrix_node: bool = False,
                   interpolation: str = "LINEAR", nose_z: float = 1.0, clip_s: float = 1.0, data_uri: bool = False,
                   extra: dict | None = None, limbs: bool = False, skin_all: bool = False, turned: bool = False,
                   head_rest_deg: float = 0.0, idle_yaw_deg: float = 0.0, eye_bones: bool = False,
                   eye_shapes: str = "", bound_yaw_deg: float = 0.0,
                   panel: dict | None = None) -> tuple[dict, bytes]:
    """(the glTF JSON, its one buffer) of a 1.75 m character facing +z (nose_z = -1: its head's nose
    at -z; turned: the whole character half a turn about up, facing -z with its left at -x, as VRM 0.x),
    standing at the origin, with an idle clip "Idle" turning the head +-20 degrees about y (about
    idle_yaw_deg). head_rest_deg: the head node's rest rotation turned so far about up from the pose its
    skin (inverse bind matrices) and clip show (a re-exported robot's). eye_shapes: two blue irises on
    the head's front, moved by morph targets: "vrm1" / "vrm0" (a VRM's look-at expressions, its
    extensions written here), "arkit" (eyeLook* shapes by name). skin_all: every bone is a joint of the
    skin (as exporters list the deform bones), not only five. bound_yaw_deg: the character modelled and
    bound turned so far about up from the file's +z (its mesh, its hips' rest and bind with it: a Ready
    Player Me avatar's bind pose faces 9 deg off +Z). panel: a textured quad on his chest
    (`textured_panel`'s keywords)."""
    blob = _Blob()
    bones = BONES + (LIMB_BONES if limbs else ()) + (EYE_BONES if eye_bones else ())
    names = [b[0] for b in bones]
    unit = 100.0 if odd_axes else 1.0             # bones in centimetres under an armature scaled 0.01
    nodes = []
    flip = np.array([-1.0, 1.0, -1.0]) if turned else np.ones(3)      # half a turn about up
    for name, parent, t in bones:
        nodes.append({"name": name, "translation": [float(v) * unit for v in np.asarray(t) * flip]})
    for name, parent, _ in bones:
        if parent is not None:
            nodes[names.index(parent)].setdefault("children", []).append(names.index(name))
    hips = names.index("Hips")
    if odd_axes:   # the armature turns the file's z-up bones into y-up: bones' +y is along -z ... rotated back
        q = geometry.quaternions(geometry.rot_x(np.radians(90.0)))  # the bones' frame is rotated +90 about x
        nodes[hips]["rotation"] = [float(q[1]), float(q[2]), float(q[3]), float(q[0])]
        for k, (name, parent, t) in enumerate(bones):   # children in the rotated frame: y -> -z, z -> y
            if parent is not None:
                nodes[k]["translation"] = [t[0] * unit, t[2] * unit, -t[1] * unit]
    bound = geometry.rot_y(np.radians(bound_yaw_deg))
    if bound_yaw_deg:
        q = geometry.quaternions(bound)
        nodes[hips]["rotation"] = [float(q[1]), float(q[2]), float(q[3]), float(q[0])]
        nodes[hips]["translation"] = (bound @ nodes[hips]["translation"]).tolist()
    world = _rest_world(nodes, bones, odd_axes)
    # The body: one box from the feet to the neck, its top on the chest; the head a box on the head.
    corners, faces = _box((-0.15, 0.0, -0.1), (0.15, 1.5, 0.1))
    hcorners, hfaces = _box((-0.1, 1.5, -0.1), (0.1, 1.75, 0.12 if nose_z > 0 else 0.1))
    if nose_z < 0:
        hcorners[:, 2] *= -1.0
    positions = (np.concatenate([corners, hcorners]) * flip @ bound.T).astype(np.float32)
    all_faces = np.concatenate([faces, hfaces + 8]).astype(np.uint16)
    skin_joints = [names.index(n) for n in ("Hips", "Chest", "Head", "Neck", "Spine")]
    skin_joints += [k for k in range(len(bones)) if skin_all and k not in skin_joints]
    j = np.zeros((16, 4), int)
    w = np.zeros((16, 4))
    top = positions[:, 1] > 1.05
    j[:8, 0] = np.where(top[:8], 1, 0)
    j[:8, 1] = 4
    w[:8, 0], w[:8, 1] = 0.7, 0.2                      # sums to 0.9: renormalised on reading
    j[8:, 0] = 2
    w[8:, 0] = 1.0
    attrs = {"POSITION": blob.add(positions, "VEC3", 5126, minmax=True),
             "JOINTS_0": blob.add(j.astype(JOINTS[joints][1]), "VEC4", JOINTS[joints][0])}
    comp, dtype, normalized = WEIGHTS[weights]
    wv = np.round(w * np.iinfo(dtype).max).astype(dtype) if normalized else w.astype(np.float32)
    attrs["WEIGHTS_0"] = blob.add(wv, "VEC4", comp, normalized=normalized)
    ibm = np.stack([np.linalg.inv(world[k]).T for k in skin_joints]).astype(np.float32)   # column-major
    skin = {"joints": skin_joints, "inverseBindMatrices": blob.add(ibm.reshape(-1, 16), "MAT4", 5126),
            "skeleton": hips}
    prims = [{"attributes": attrs, "indices": blob.add(all_faces.ravel(), "SCALAR", 5123), "material": 0}]
    # A hat hanging rigidly off the head: a box in the head's frame (the file's units there).
    hat, hat_faces = _box((-0.12, 0.1, -0.12), (0.12, 0.15, 0.12))
    hat = hat * unit if odd_axes else hat * flip
    if odd_axes:
        hat = hat[:, [0, 2, 1]] * np.array([1, 1, -1], np.float32)
    hat_prim = {"attributes": {"POSITION": blob.add(hat.astype(np.float32), "VEC3", 5126, minmax=True)},
                "indices": blob.add(hat_faces.astype(np.uint8).ravel(), "SCALAR", 5121), "material": 1}
    if head_rest_deg:     # after the inverse binds: they (and the clip's keys) keep the head facing forward
        q = geometry.quaternions(geometry.rot_y(np.radians(head_rest_deg)))
        nodes[names.index("Head")]["rotation"] = [float(q[1]), float(q[2]), float(q[3]), float(q[0])]
    n = len(nodes)
    nodes.append({"name": "Body", "mesh": 0, "skin": 0})
    nodes.append({"name": "Hat", "mesh": 1})
    nodes[names.index("Head")].setdefault("children", []).append(n + 1)
    roots = [hips, n]
    if odd_axes:
        nodes.append({"name": "Armature", "children": [hips], "scale": [0.01, 0.01, 0.01]})
        roots = [n + 2, n]
    if eye_shapes:
        roots.append(len(nodes))
        nodes.append({"name": "Irises", "mesh": 2, "skin": 0})
    if matrix_node:   # the whole character under a matrix node (a pure translation of 0)
        nodes.append({"name": "Root", "children": roots, "matrix": np.eye(4).ravel().tolist()})
        roots = [len(nodes) - 1]
    times = np.linspace(0.0, clip_s, 5).astype(np.float32)
    yaw = np.radians(np.array([0.0, 20.0, 0.0, -20.0, 0.0]) + idle_yaw_deg)
    turn = geometry.rot_x(np.radians(90.0)) if odd_axes else np.eye(3)   # the head's frame in the world's
    q = geometry.quaternions(turn.T @ geometry.rot_y(yaw) @ turn)[:, [1, 2, 3, 0]].astype(np.float32)
    if interpolation == "CUBICSPLINE":
        q = np.stack([np.zeros_like(q), q, np.zeros_like(q)], axis=1).reshape(-1, 4)
    sampler = {"input": blob.add(times, "SCALAR", 5126, minmax=True), "output": blob.add(q, "VEC4", 5126),
               "interpolation": interpolation}
    meshes = [{"name": "body", "primitives": prims}, {"name": "hat", "primitives": [hat_prim]}]
    if eye_shapes:
        meshes.append(_irises(blob, eye_shapes, flip))
    textures = {}
    if panel is not None:
        roots.append(len(nodes))
        nodes.append({"name": "Panel", "mesh": len(meshes), "skin": 0})
        mesh, textures = textured_panel(blob, **panel)
        meshes.append(mesh)
    doc = {"asset": {"version": "2.0", "generator": "gazeiga tests"}, "scene": 0, "scenes": [{"nodes": roots}],
           "nodes": nodes, "meshes": meshes,
           "skins": [skin], "materials": [{"name": "skin", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.5, 1]}},
                                          {"name": "hat", "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.2, 0.7, 1]}}],
           "animations": [{"name": "Idle", "samplers": [sampler],
                           "channels": [{"sampler": 0, "target": {"node": names.index("Head"), "path": "rotation"}}]}],
           "accessors": blob.accessors, "bufferViews": blob.views}
    data = bytes(blob.data) + b"\0" * (-len(blob.data) % 4)
    doc["buffers"] = [{"byteLength": len(data)}]
    if data_uri:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
    if eye_shapes.startswith("vrm"):
        doc["extensions"] = _vrm_look_expressions(eye_shapes, len(nodes) - 1 - bool(matrix_node))
    if textures:
        doc["materials"].append(textures.pop("material"))
        doc.update(textures)
    doc.update(extra or {})
    return doc, data


PANEL = (-0.15, 0.15, 1.0, 1.4, 0.102)    # the panel: x from, to; y from, to; z (just in front of his chest)
FACE_PANEL = (-0.08, 0.08, 1.52, 1.68, 0.125)   # one on his face (in front of the head box)


def checker_png(n: int = 4, texels: int = 1, colours=((40, 200, 60), (40, 80, 220)), corner=(220, 40, 40)) -> bytes:
    """A PNG of an n x n checker of `colours` (each cell texels x texels), its top-left cell `corner` (None: the
    checker's own colour there)."""
    cells = (np.add.outer(np.arange(n), np.arange(n)) % 2).astype(int)
    rgb = np.asarray(colours, np.uint8)[cells]
    if corner is not None:
        rgb[0, 0] = corner
    return png(np.repeat(np.repeat(rgb, texels, axis=0), texels, axis=1))


def png(rgb: np.ndarray) -> bytes:
    import io

    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(np.asarray(rgb, np.uint8)).save(out, format="PNG")
    return out.getvalue()


def textured_panel(blob: _Blob, image: bytes | None = None, sampler: dict | None = None, uv_max=(1.0, 1.0),
                   transform: dict | None = None, colors=None, tex_coord: int = 0, texture_index: int = 0,
                   corners=PANEL, joint: int = 1) -> tuple:
    """(a mesh, the JSON it adds: material, textures, images, samplers) of a quad at `corners` (PANEL: on his
    chest; FACE_PANEL: on his face) skinned to skin joint `joint` (1 his chest, 2 his head), facing +z, its base colour texture `image` (a PNG; default checker_png()) at UVs from (0, 0) at its
    top left to uv_max at its bottom right (glTF's v runs down the image), in TEXCOORD_`tex_coord` (the other
    set, if any, all zeros); sampler: the texture's sampler (None: none, glTF's default); transform: the
    KHR_texture_transform on the material's textureInfo; colors: (4, 3) COLOR_0 at the corners (None: none);
    texture_index: the index the material names (a wrong one for the bad-input tests)."""
    x0, x1, y0, y1, z = corners
    positions = np.array([[x0, y1, z], [x1, y1, z], [x0, y0, z], [x1, y0, z]], np.float32)   # TL, TR, BL, BR
    uv = (np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float) * np.asarray(uv_max, float)).astype(np.float32)
    attrs = {"POSITION": blob.add(positions, "VEC3", 5126, minmax=True),
             "NORMAL": blob.add(np.tile([0.0, 0.0, 1.0], (4, 1)).astype(np.float32), "VEC3", 5126),
             "JOINTS_0": blob.add(np.tile([joint, 0, 0, 0], (4, 1)).astype(np.uint8), "VEC4", 5121),
             "WEIGHTS_0": blob.add(np.tile([1.0, 0, 0, 0], (4, 1)).astype(np.float32), "VEC4", 5126)}
    for k in range(tex_coord + 1):
        attrs[f"TEXCOORD_{k}"] = blob.add(uv if k == tex_coord else np.zeros_like(uv), "VEC2", 5126)
    if colors is not None:
        attrs["COLOR_0"] = blob.add(np.asarray(colors, np.float32), "VEC3", 5126)
    faces = np.array([0, 2, 1, 1, 2, 3], np.uint16)
    data = image if image is not None else checker_png()
    blob.data += b"\0" * (-len(blob.data) % 4)
    blob.views.append({"buffer": 0, "byteOffset": len(blob.data), "byteLength": len(data)})
    blob.data += data
    info = {"index": texture_index, "texCoord": tex_coord}
    if transform is not None:
        info["extensions"] = {"KHR_texture_transform": transform}
    texture = {"source": 0} if sampler is None else {"source": 0, "sampler": 0}
    out = {"material": {"name": "panel", "pbrMetallicRoughness": {"baseColorTexture": info}},
           "textures": [texture], "images": [{"bufferView": len(blob.views) - 1, "mimeType": "image/png"}]}
    if sampler is not None:
        out["samplers"] = [sampler]
    prim = {"attributes": attrs, "indices": blob.add(faces, "SCALAR", 5123), "material": 2}
    return {"name": "panel", "primitives": [prim]}, out


def parts_rig(name: str = "Robot") -> tuple[dict, bytes]:
    """make_character(limbs=True) with lower-case Rigify-like bone names (`head`, `chest`, `upperarm.l`)
    under an `Armature` node, and beside the bones there its skinned mesh as nodes named like body parts:
    `<name>_Body`, `<name>_Head`, `<name>_ArmLeft`, `<name>_ArmRight` (each drawing the one skinned mesh)."""
    doc, data = make_character(limbs=True, skin_all=True)
    nodes = doc["nodes"]
    bones = len(BONES) + len(LIMB_BONES)
    for node in nodes[:bones]:
        node["name"] = re.sub(r"(?<=[a-z])([LR])$", lambda m: "." + m.group(1).lower(), node["name"]).lower()
    body = next(k for k, n in enumerate(nodes) if n.get("skin") == 0)
    nodes[body]["name"] = f"{name}_Body"
    parts = [len(nodes) + k for k in range(3)]
    nodes += [{"name": f"{name}_{part}", "mesh": 0, "skin": 0} for part in ("Head", "ArmLeft", "ArmRight")]
    nodes.append({"name": "Armature", "children": [0, body, *parts]})
    doc["scenes"] = [{"nodes": [len(nodes) - 1]}]
    return doc, data


def posed_rest(arm_deg: float = 30.0, **kwargs) -> tuple[dict, bytes]:
    """make_character(limbs=True, skin_all=True) whose nodes' rest TRS is a pose over its T-pose bind, as a
    Ready Player Me "pose-standing" avatar's is: the hips rest in their bind pose, every other bone is
    turned from its bind by a few degrees of its own, and the left shoulder by `arm_deg` about up, the arm
    below it resting as bound. So the joints' mesh-to-root maps (rest world x inverse bind) agree on
    nothing but the left arm's four (the shoulder's map, `arm_deg` off), while the skin's root, the hips,
    says the mesh's frame is the file's."""
    doc, data = make_character(limbs=True, skin_all=True, **kwargs)
    names = [n["name"] for n in doc["nodes"]]
    at_bind = {"Hips", "UpperArmL", "LowerArmL", "HandL"}
    for k, (name, _, _) in enumerate(BONES + LIMB_BONES):
        if name in at_bind:
            continue
        turn = (geometry.rot_y(np.radians(arm_deg)) if name == "ShoulderL" else
                geometry.rot_y(np.radians(1.0 + k % 7)) @ geometry.rot_x(np.radians(1.0 + k % 3)))
        q = geometry.quaternions(turn)
        doc["nodes"][names.index(name)]["rotation"] = [float(q[1]), float(q[2]), float(q[3]), float(q[0])]
    return doc, data


def rigid_parts(lean_deg: float = 5.0) -> tuple[dict, bytes]:
    """(JSON, buffer) of a character of rigid parts animated node by node, as Kenney's platformer one: no
    skin; boxes on `leg-left`/`leg-right` and `arm-left`/`arm-right`, its head part of the `torso` box (the
    torso joint at its bottom, at the legs' height), modelled facing +z: its front at z = +0.2, its back at
    -0.15. Its clip "idle" leans the torso forward `lean_deg` about its left (+x) at every key."""
    blob = _Blob()
    parts = {"leg-left": ((0.05, -0.2, -0.08), (0.2, 0.0, 0.08)), "leg-right": ((-0.2, -0.2, -0.08), (-0.05, 0.0, 0.08)),
             "torso": ((-0.25, 0.0, -0.15), (0.25, 0.9, 0.2)), "arm-left": ((0.0, -0.3, -0.05), (0.1, 0.0, 0.05)),
             "arm-right": ((-0.1, -0.3, -0.05), (0.0, 0.0, 0.05))}
    at = {"leg-left": (0.12, 0.2, 0.0), "leg-right": (-0.12, 0.2, 0.0), "torso": (0.0, 0.2, 0.0),
          "arm-left": (0.25, 0.5, 0.0), "arm-right": (-0.25, 0.5, 0.0)}
    nodes = [{"name": "character", "children": [1]}, {"name": "root", "translation": [0.0, 0.0, 0.0], "children": [2, 3, 4]}]
    meshes = []
    for name in ("leg-left", "leg-right", "torso", "arm-left", "arm-right"):
        corners, faces = _box(*parts[name])
        meshes.append({"name": name, "primitives": [{"attributes": {"POSITION": blob.add(corners, "VEC3", 5126, minmax=True)},
                                                     "indices": blob.add(faces.ravel(), "SCALAR", 5123)}]})
        nodes.append({"name": name, "translation": list(at[name]), "mesh": len(meshes) - 1})
    nodes[4]["children"] = [5, 6]
    q = geometry.quaternions(geometry.rot_x(np.radians(lean_deg)))
    keys = np.array([0.0, 0.5, 1.0], np.float32)
    sampler = {"input": blob.add(keys, "SCALAR", 5126, minmax=True),
               "output": blob.add(np.tile([q[1], q[2], q[3], q[0]], (3, 1)).astype(np.float32), "VEC4", 5126)}
    data = bytes(blob.data) + b"\0" * (-len(blob.data) % 4)
    doc = {"asset": {"version": "2.0", "generator": "gazeiga tests"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": nodes, "meshes": meshes, "accessors": blob.accessors, "bufferViews": blob.views,
           "animations": [{"name": "idle", "samplers": [sampler],
                           "channels": [{"sampler": 0, "target": {"node": 4, "path": "rotation"}}]}],
           "buffers": [{"byteLength": len(data)}]}
    return doc, data


IRIS_SHIFT_M = 0.02       # how far a full look-at weight moves an iris
VRM_LOOKS = {"lookLeft": (1.0, 0.0), "lookRight": (-1.0, 0.0), "lookUp": (0.0, 1.0), "lookDown": (0.0, -1.0)}
ARKIT_LOOKS = {"eyeLookOutLeft": (0, 1.0, 0.0), "eyeLookInLeft": (0, -1.0, 0.0), "eyeLookInRight": (1, 1.0, 0.0),
               "eyeLookOutRight": (1, -1.0, 0.0), "eyeLookUpLeft": (0, 0.0, 1.0), "eyeLookDownLeft": (0, 0.0, -1.0),
               "eyeLookUpRight": (1, 0.0, 1.0), "eyeLookDownRight": (1, 0.0, -1.0)}


def _irises(blob: _Blob, kind: str, flip: np.ndarray) -> dict:
    """A mesh of two 3 cm square irises just in front of the head (his left one at +x), skinned to the
    head, with morph targets moving them by IRIS_SHIFT_M: VRM's four (both eyes) or ARKit's eight."""
    quads = [np.array([[x - 0.015, 1.635, 0.1205], [x + 0.015, 1.635, 0.1205], [x + 0.015, 1.665, 0.1205],
                       [x - 0.015, 1.665, 0.1205]]) for x in (0.04, -0.04)]
    positions = (np.concatenate(quads) * flip).astype(np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], np.uint16)
    looks = VRM_LOOKS if kind.startswith("vrm") else ARKIT_LOOKS
    targets = []
    for name, look in looks.items():
        delta = np.zeros((8, 3), np.float32)
        eyes, dx, dy = ((0, 1), *look) if len(look) == 2 else ((look[0],), look[1], look[2])
        for e in eyes:
            delta[4 * e:4 * e + 4] = np.array([dx, dy, 0.0]) * IRIS_SHIFT_M * flip
        targets.append({"POSITION": blob.add(delta, "VEC3", 5126, minmax=True)})
    attrs = {"POSITION": blob.add(positions, "VEC3", 5126, minmax=True),
             "JOINTS_0": blob.add(np.tile([2, 0, 0, 0], (8, 1)).astype(np.uint8), "VEC4", 5121),
             "WEIGHTS_0": blob.add(np.tile([1.0, 0, 0, 0], (8, 1)).astype(np.float32), "VEC4", 5126)}
    prim = {"attributes": attrs, "indices": blob.add(faces.ravel(), "SCALAR", 5123), "material": 1, "targets": targets}
    return {"name": "irises", "primitives": [prim], "weights": [0.0] * len(targets),
            "extras": {"targetNames": list(looks)}}


def _vrm_look_expressions(kind: str, irises: int) -> dict:
    """A VRM 1.0 or 0.x extension: the head mapped, look-at by expressions bound to the irises' targets."""
    names = list(VRM_LOOKS)
    if kind == "vrm1":
        preset = {n: {"morphTargetBinds": [{"node": irises, "index": k, "weight": 1.0}]} for k, n in enumerate(names)}
        return {"VRMC_vrm": {"specVersion": "1.0", "humanoid": {"humanBones": {"head": {"node": 4}}},
                             "lookAt": {"type": "expression"}, "expressions": {"preset": preset}}}
    groups = [{"name": n, "presetName": n.lower(), "binds": [{"mesh": 2, "index": k, "weight": 100}]}
              for k, n in enumerate(names)]
    return {"VRM": {"humanoid": {"humanBones": [{"bone": "head", "node": 4}]},
                    "firstPerson": {"lookAtTypeName": "BlendShape"}, "blendShapeMaster": {"blendShapeGroups": groups}}}


def _rest_world(nodes, bones, odd_axes) -> list:
    """World rest transforms (in the skinned mesh's space: metres, y up) of the bones, by index."""
    names = [b[0] for b in bones]
    world = {}
    top = np.eye(4)
    if odd_axes:
        top = np.diag([0.01, 0.01, 0.01, 1.0])
    for k, (name, parent, _) in enumerate(bones):
        node = nodes[k]
        m = np.eye(4)
        if "rotation" in node:
            x, y, z, w_ = node["rotation"]
            m[:3, :3] = geometry.quaternion_matrix(np.array([w_, x, y, z]))
        m[:3, 3] = node["translation"]
        world[k] = (top if parent is None else world[names.index(parent)]) @ m
    return world


def glb(doc: dict, data: bytes) -> bytes:
    """A GLB of the JSON and its buffer."""
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if data and not doc["buffers"][0].get("uri"):
        chunks += struct.pack("<II", len(data), 0x004E4942) + data
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def write_glb(path, **kwargs) -> bytes:
    raw = glb(*make_character(**kwargs))
    path.write_bytes(raw)
    return raw


def write_gltf(folder, name: str = "hero", **kwargs):
    """hero.gltf + hero.bin beside it."""
    doc, data = make_character(**kwargs)
    doc["buffers"][0]["uri"] = f"{name}.bin"
    (folder / f"{name}.bin").write_bytes(data)
    (folder / f"{name}.gltf").write_text(json.dumps(doc, indent=1))
    return folder / f"{name}.gltf"


def sign_target(height: float = 1.4, position=(-2.0, 0.0, 2.5)) -> str:
    """A scene's [[target]] block: a 2 m post named "sign" at `position`, its gaze point `height` m up."""
    x, y, z = position
    return f"""[[target]]
name = "sign"
body = "marker"
size = [0.3, 2.0, 0.3]
color = [0.95, 0.75, 0.10]
offset_min = [0.0, {height}, 0.0]
offset_max = [0.0, {height}, 0.0]
[[target.path]]
t = 0.0
position = [{x}, {y}, {z}]
"""


WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def read_glb(raw: bytes) -> tuple:
    """(JSON, binary chunk) of a GLB, read here (not by gazeiga's reader): the tests' own view of an export."""
    length = struct.unpack("<I", raw[12:16])[0]
    return json.loads(raw[20:20 + length]), raw[20 + length + 8:]


def float_accessor(doc: dict, blob: bytes, k: int) -> np.ndarray:
    """(count, width) float32 of a tightly packed float accessor, as gazeiga's writer lays them out."""
    acc = doc["accessors"][k]
    width = WIDTHS[acc["type"]]
    start = doc["bufferViews"][acc["bufferView"]].get("byteOffset", 0) + acc.get("byteOffset", 0)
    return np.frombuffer(blob, np.float32, acc["count"] * width, start).reshape(acc["count"], width)


def gaze_clip(raw: bytes, name: str) -> tuple:
    """(JSON, blob, key times (K,), {(node, path): (count, width) output}) of the GLB's animation `name`."""
    doc, blob = read_glb(raw)
    anim = next(a for a in doc["animations"] if a["name"] == name)
    keys = float_accessor(doc, blob, anim["samplers"][0]["input"])[:, 0]
    channels = {(c["target"]["node"], c["target"]["path"]): float_accessor(doc, blob, anim["samplers"][c["sampler"]]["output"])
                for c in anim["channels"]}
    return doc, blob, keys, channels


# A shot's set (metres, y up): a ground quad, an empty "Street" 6 m back holding an animated box "Car" that drives
# along +x from x = -10 to 10 over 0-4 s (LINEAR), a static "Door" placed by a matrix (turned 30 degrees about y),
# a "Camera" (perspective) that dollies along +x over 0-3 s (CUBICSPLINE) and turns 10 degrees at 2 s (STEP), and a
# light. One animation per object, as Blender writes them.
CAR_BOX = ((-2.1, 0.0, -0.9), (2.1, 1.4, 0.9))
CAR_KEYS = ((0.0, -10.0), (4.0, 10.0))       # (t s, x m) in Street's frame
STREET_Z = -6.0
DOOR_BOX = ((-0.5, 0.0, -0.05), (0.5, 2.1, 0.05))
DOOR_AT, DOOR_YAW_DEG = (4.0, 0.0, -3.0), 30.0
CAMERA_FROM, CAMERA_TO, CAMERA_YAW_DEG = (0.0, 1.6, 8.0), (2.0, 1.6, 8.0), 10.0
SET_YFOV, SET_ASPECT = 0.8, 1.5


def _matrix(rotation: np.ndarray, translation) -> list:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rotation, translation
    return m.T.ravel().tolist()                      # column-major


# hero=True: make_character's skinned man inside the set: an empty "Kerb" (turned KERB_YAW_DEG about up, at
# KERB_AT) holding "Hero" (the armature: at HERO_AT in Kerb's frame, turned HERO_YAW_DEG) whose children are his
# hips and his skinned "Body"; his "Idle" clip is the set's "HeroAction".
# His mesh and inverse bind matrices are his file's (in the armature's frame): the skin follows Hero's transform.
KERB_AT, KERB_YAW_DEG = (1.0, 0.0, 1.0), 90.0
HERO_AT, HERO_YAW_DEG = (1.0, 0.15, 0.0), 90.0        # world: at (1, 0.15, 0), facing -z (the street)


def _trs(yaw_deg: float, at) -> dict:
    q = geometry.quaternions(geometry.rot_y(np.radians(yaw_deg)))
    return {"translation": list(map(float, at)), "rotation": [float(q[1]), float(q[2]), float(q[3]), float(q[0])]}


def _add_hero(blob: _Blob, nodes: list, meshes: list, materials: list, skins: list, animations: list,
              **kwargs) -> int:
    """Append make_character(**kwargs)'s objects to the set's lists (every index moved, his buffer after the
    set's); the index of the "Kerb" node that holds him."""
    own, data = make_character(**kwargs)
    blob.data += b"\0" * (-len(blob.data) % 4)
    start, views, accessors = len(blob.data), len(blob.views), len(blob.accessors)
    at_nodes, at_meshes, at_materials = len(nodes), len(meshes), len(materials)
    blob.data += data
    blob.views += [{**v, "byteOffset": v.get("byteOffset", 0) + start} for v in own["bufferViews"]]
    blob.accessors += [{**a, "bufferView": a["bufferView"] + views} for a in own["accessors"]]
    for mesh in own["meshes"]:
        for prim in mesh["primitives"]:
            prim["attributes"] = {k: v + accessors for k, v in prim["attributes"].items()}
            prim["indices"] += accessors
            prim["material"] += at_materials
    for node in own["nodes"]:
        if "children" in node:
            node["children"] = [c + at_nodes for c in node["children"]]
        for key, by in (("mesh", at_meshes), ("skin", len(skins))):
            if key in node:
                node[key] += by
    skin = own["skins"][0]
    skins.append({"joints": [j + at_nodes for j in skin["joints"]], "skeleton": skin["skeleton"] + at_nodes,
                  "inverseBindMatrices": skin["inverseBindMatrices"] + accessors})
    idle = own["animations"][0]
    animations.append({"name": "HeroAction",
                       "samplers": [{**s, "input": s["input"] + accessors, "output": s["output"] + accessors}
                                    for s in idle["samplers"]],
                       "channels": [{"sampler": c["sampler"], "target": {**c["target"],
                                                                         "node": c["target"]["node"] + at_nodes}}
                                    for c in idle["channels"]]})
    nodes += own["nodes"]
    meshes += own["meshes"]
    materials += own["materials"]
    roots = [r + at_nodes for r in own["scenes"][0]["nodes"]]
    nodes.append({"name": "Hero", "children": roots, **_trs(HERO_YAW_DEG, HERO_AT)})
    nodes.append({"name": "Kerb", "children": [len(nodes) - 1], **_trs(KERB_YAW_DEG, KERB_AT)})
    return len(nodes) - 1


def make_set(*, camera: str = "perspective", units: float = 1.0, orphan: bool = False,
             hero: bool | dict = False) -> tuple[dict, bytes]:
    """(glTF JSON, binary buffer) of the synthetic set; units: a root node scaling everything (100: a set
    in centimetres read as metres); orphan: a node "Lost" in nodes[] that no scene holds; hero: the skinned
    man inside it (`_add_hero`; a dict: make_character's keywords for him)."""
    blob = _Blob()

    def box_mesh(lo, hi, rgba) -> dict:
        c, f = _box(lo, hi)
        return {"primitives": [{"attributes": {"POSITION": blob.add(c, "VEC3", 5126, minmax=True)},
                                "indices": blob.add(f.ravel(), "SCALAR", 5123), "material": len(materials)}]}, \
            materials.append({"pbrMetallicRoughness": {"baseColorFactor": rgba}})

    materials: list = []
    ground = np.array([[-20, 0, -20], [20, 0, -20], [20, 0, 20], [-20, 0, 20]], np.float32)
    meshes = [{"primitives": [{"attributes": {"POSITION": blob.add(ground, "VEC3", 5126, minmax=True),
                                              "NORMAL": blob.add(np.tile([0, 1, 0], (4, 1)).astype(np.float32),
                                                                 "VEC3", 5126)},
                               "indices": blob.add(np.array([0, 2, 1, 0, 3, 2], np.uint16), "SCALAR", 5123),
                               "material": 0}]}]
    materials.append({"pbrMetallicRoughness": {"baseColorFactor": [0.45, 0.45, 0.42, 1.0]}})
    meshes.append(box_mesh(*CAR_BOX, [0.9, 0.1, 0.1, 1.0])[0])
    meshes.append(box_mesh(*DOOR_BOX, [0.2, 0.3, 0.8, 1.0])[0])
    yaw = geometry.rot_y(np.radians(DOOR_YAW_DEG))
    nodes = [{"name": "Ground", "mesh": 0}, {"name": "Street", "translation": [0, 0, STREET_Z], "children": [2]},
             {"name": "Car", "mesh": 1, "translation": [CAR_KEYS[0][1], 0, 0]},
             {"name": "Door", "mesh": 2, "matrix": _matrix(yaw, DOOR_AT)},
             {"name": "Camera", "camera": 0, "translation": list(CAMERA_FROM)},
             {"name": "Sun", "extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [3, 10, 2]}]
    roots = list(range(len(nodes)))
    roots.remove(2)
    skins, animations = [], []
    if hero:
        roots.append(_add_hero(blob, nodes, meshes, materials, skins, animations,
                               **(hero if isinstance(hero, dict) else {})))
    if units != 1.0:
        nodes.append({"name": "Root", "scale": [units] * 3, "children": roots})
        roots = [len(nodes) - 1]
    if orphan:
        nodes.append({"name": "Lost", "mesh": 2})
    cam = ({"type": "perspective", "perspective": {"yfov": SET_YFOV, "aspectRatio": SET_ASPECT, "znear": 0.1}}
           if camera == "perspective" else {"type": "orthographic",
                                           "orthographic": {"xmag": 5, "ymag": 5, "znear": 0.1, "zfar": 100}})

    def sampler(times, values, kind="LINEAR") -> dict:
        return {"input": blob.add(np.asarray(times, np.float32), "SCALAR", 5126, minmax=True),
                "output": blob.add(np.asarray(values, np.float32), "VEC3" if np.shape(values)[1] == 3 else "VEC4",
                                   5126), "interpolation": kind}

    (t0, x0), (t1, x1) = CAR_KEYS
    car = {"name": "CarAction", "samplers": [sampler([t0, t1], [[x0, 0, 0], [x1, 0, 0]])],
           "channels": [{"sampler": 0, "target": {"node": 2, "path": "translation"}}]}
    a, b = np.array(CAMERA_FROM), np.array(CAMERA_TO)
    zero = np.zeros(3)
    q = geometry.quaternions(geometry.rot_y(np.radians(CAMERA_YAW_DEG)))      # (w, x, y, z)
    camera_anim = {"name": "CameraAction", "samplers": [
        sampler([0.0, 3.0], [zero, a, zero, zero, b, zero], "CUBICSPLINE"),
        sampler([0.0, 2.0], [[0, 0, 0, 1], [q[1], q[2], q[3], q[0]]], "STEP")],
        "channels": [{"sampler": 0, "target": {"node": 4, "path": "translation"}},
                     {"sampler": 1, "target": {"node": 4, "path": "rotation"}}]}
    doc = {"asset": {"version": "2.0", "generator": "gazeiga tests"}, "scene": 0, "scenes": [{"nodes": roots}],
           "nodes": nodes, "meshes": meshes, "materials": materials, "cameras": [cam],
           "extensionsUsed": ["KHR_lights_punctual"], "extensionsRequired": ["KHR_lights_punctual"],   # as Blender
           "extensions": {"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 3.0}]}},
           "animations": [car, camera_anim, *animations], "accessors": blob.accessors, "bufferViews": blob.views,
           "buffers": [{"byteLength": len(blob.data)}]}
    if skins:
        doc["skins"] = skins
    return doc, bytes(blob.data)


def write_set(path, **kwargs) -> bytes:
    raw = glb(*make_set(**kwargs))
    path.write_bytes(raw)
    return raw


def car_position(t) -> np.ndarray:
    """(T, 3) the car node's world origin at times t, from the constants above (hold after the last key)."""
    (t0, x0), (t1, x1) = CAR_KEYS
    x = np.interp(np.asarray(t, float), [t0, t1], [x0, x1])
    return np.stack([x, np.zeros_like(x), np.full_like(x, STREET_Z)], axis=1)


SET_SCENE = """name = "shot"
duration_s = 4.0
[set]
file = "set.glb"
[camera]
mode = "static"
position = [0.0, 3.0, 10.0]
look_at = [0.0, 1.0, -4.0]
yfov_deg = 50.0
closeup = "off"
[character]
height_m = 1.75
[[character.path]]
t = 0.0
position = [0.0, 0.0, 2.0]
heading_deg = 180.0
"""
CAR_TARGET = """[[target]]
name = "car"
node = "Car"
"""


def write_set_scene(folder, targets: str = CAR_TARGET, head: str = SET_SCENE, **set_kwargs):
    """folder/set.glb (`make_set`) and folder/shot.toml: the procedural man at z = 2 facing the street (-z),
    a static camera behind him, `targets` (default: the car by its node)."""
    write_set(folder / "set.glb", **set_kwargs)
    (folder / "shot.toml").write_text(head + targets)
    return folder / "shot.toml"
