"""The gaze back into the shot: ONE GLB of the set file (every node, mesh, camera, material, image and
animation kept) with the character appended where the scene puts him, as the user's editor can open it.

The character is the result `gltf_writer.scene_gltf` writes (his own file plus the "gazeiga gaze" clip: only
the gaze joints differ from his base clip); his nodes, meshes, skins, materials, textures, images, samplers,
accessors and bufferViews are appended with every index moved past the set's, his buffer joined to the set's
one BIN chunk. His scene roots hang under one new root node, "gazeiga character", whose TRS is his placement
(the scene's position and heading, his file's axes, his scale; animated when a [[character.path]] carries
him). Of his clips only the gaze clip comes along (his others are in `best-gNNN-idI.glb`).

Animations: the first is "gazeiga shot": every channel of every set animation (all played together from
t = 0, as gazeiga plays them, a later one keying the same node and path winning) and the gaze clip's, sharing
their accessors, because importers show one animation at a time (Blender's restores the first); then the
set's own animations as they were, then "gazeiga gaze" (his channels alone).

A character inside the set ([character] node = "Hero") is not appended: the set file gets his gaze clip on
his own nodes (`node_shot_glb`), the animations ordered as above.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gazeiga.anim import geometry
from gazeiga.errors import GazeigaError
from gazeiga.formats.gltf_data import load_document
from gazeiga.formats.gltf_set import _digest
from gazeiga.formats.gltf_writer import ANIMATION_NAME, append_accessor, glb_bytes, one_buffer, pad, scene_gltf

SHOT_ANIMATION = "gazeiga shot"
CHARACTER_ROOT = "gazeiga character"
# The character's root extensions (VRM's humanoid and look-at maps, spring bones) index his own file's nodes
# and describe one avatar, not a shot: they are left out.
AVATAR_EXTENSIONS = {"VRM", "VRMC_vrm", "VRMC_springBone", "VRMC_node_constraint"}
_LISTS = ("nodes", "meshes", "skins", "accessors", "bufferViews", "materials", "textures", "images", "samplers",
          "cameras")


def shot_glb(set_path, character: tuple, root_times, root_poses, scale: float) -> tuple[bytes, list]:
    """(GLB bytes, notes): the set file at `set_path` with `character` (`scene_gltf`'s (JSON, buffer)) placed
    under a root node posed by `root_poses` (T, 4, 4) rigid at `root_times` (T,) s (one distinct pose: a
    static node), scaled by `scale` (his file's units -> metres)."""
    set_path = Path(set_path)
    doc, _, buffers = load_document(set_path, "set (glTF)")
    data = json.loads(json.dumps(doc.raw))
    blob = one_buffer(data, doc, buffers, set_path)
    own, own_blob = character
    own = json.loads(json.dumps(own))
    roots, gaze = _append(data, blob, own, bytes(own_blob))
    moves = _root(data, blob, roots, np.asarray(root_times, float), np.asarray(root_poses, float), scale)
    n = len(gaze["samplers"])
    gaze["samplers"] += moves["samplers"]
    gaze["channels"] += [{"sampler": c["sampler"] + n, "target": c["target"]} for c in moves["channels"]]
    set_animations = data.get("animations") or []
    data["animations"] = [_together(set_animations + [gaze]), *set_animations, gaze]
    pad(blob)
    data["buffers"][0]["byteLength"] = len(blob)
    notes = ["the shot GLB's first animation, \"gazeiga shot\", plays the set's animations and the gaze together"]
    if any(k in AVATAR_EXTENSIONS for k in own.get("extensions") or {}):
        notes.append("the shot GLB leaves out the character's VRM maps (they are in the character's own GLB)")
    return glb_bytes(data, bytes(blob)), notes


def _append(data: dict, blob: bytearray, own: dict, own_blob: bytes) -> tuple[list, dict]:
    """Append the character's objects to `data` (his buffer after `blob`), every index moved; (his scene's
    root nodes as indices of `data`, his gaze animation with moved indices)."""
    at = {name: len(data.get(name) or []) for name in _LISTS}
    pad(blob)
    start = len(blob)
    blob += own_blob
    for view in own.get("bufferViews") or []:
        view["buffer"], view["byteOffset"] = 0, view.get("byteOffset", 0) + start
    for a in own.get("accessors") or []:
        _move(a, "bufferView", at["bufferViews"])
        for part in ("indices", "values"):
            _move((a.get("sparse") or {}).get(part) or {}, "bufferView", at["bufferViews"])
    for image in own.get("images") or []:
        _move(image, "bufferView", at["bufferViews"])
    for texture in own.get("textures") or []:
        _move(texture, "sampler", at["samplers"])
        for holder in (texture, *(texture.get("extensions") or {}).values()):   # EXT_texture_webp and kin
            _move(holder, "source", at["images"])
    for material in own.get("materials") or []:
        _move_textures(material, at["textures"])
    for mesh in own.get("meshes") or []:
        for prim in mesh.get("primitives") or []:
            for attrs in (prim.get("attributes") or {}, *(prim.get("targets") or [])):
                for key in attrs:
                    attrs[key] += at["accessors"]
            _move(prim, "indices", at["accessors"])
            _move(prim, "material", at["materials"])
    for skin in own.get("skins") or []:
        skin["joints"] = [j + at["nodes"] for j in skin.get("joints") or []]
        _move(skin, "skeleton", at["nodes"])
        _move(skin, "inverseBindMatrices", at["accessors"])
    for node in own.get("nodes") or []:
        node["children"] = [c + at["nodes"] for c in node.get("children") or []] or None
        node.pop("extensions", None)       # a light or a VRM constraint of his own file
        for key, name in (("mesh", "meshes"), ("skin", "skins"), ("camera", "cameras")):
            _move(node, key, at[name])
        if node["children"] is None:
            del node["children"]
    for name in _LISTS:
        if own.get(name):
            data.setdefault(name, []).extend(own[name])
    used = set(data.get("extensionsUsed") or []) | (set(own.get("extensionsUsed") or []) - AVATAR_EXTENSIONS)
    if used:
        data["extensionsUsed"] = sorted(used)
    gaze = next(a for a in own["animations"] if a.get("name") == ANIMATION_NAME)
    for s in gaze["samplers"]:
        s["input"], s["output"] = s["input"] + at["accessors"], s["output"] + at["accessors"]
    for c in gaze["channels"]:
        c["target"]["node"] += at["nodes"]
    return [r + at["nodes"] for r in _scene_roots(own)], gaze


def _move(holder: dict, key: str, by: int) -> None:
    if holder.get(key) is not None:
        holder[key] += by


def _move_textures(value, by: int) -> None:
    """Every textureInfo under a material (baseColorTexture, normalTexture, an extension's ...Texture)."""
    if isinstance(value, dict):
        for key, v in value.items():
            if key.endswith("Texture") and isinstance(v, dict) and isinstance(v.get("index"), int):
                v["index"] += by
            _move_textures(v, by)
    elif isinstance(value, list):
        for v in value:
            _move_textures(v, by)


def _scene_roots(data: dict) -> list:
    """The root nodes of the document's scene (without scenes: every node no node has as a child)."""
    if data.get("scenes"):
        return list(data["scenes"][data.get("scene", 0)].get("nodes") or [])
    children = {c for n in data.get("nodes") or [] for c in n.get("children") or []}
    return [k for k in range(len(data.get("nodes") or [])) if k not in children]


def _root(data: dict, blob: bytearray, roots: list, times: np.ndarray, poses: np.ndarray, scale: float) -> dict:
    """Add the character's root node under the set's scene; {"channels", "samplers"} that move it (none when
    it stands still), samplers numbered from 0."""
    node = {"name": CHARACTER_ROOT, "children": roots, **_trs(poses[0], scale)}
    set_roots = _scene_roots(data)
    data.setdefault("nodes", []).append(node)
    k = len(data["nodes"]) - 1
    if not data.get("scenes"):
        data["scenes"], data["scene"] = [{"nodes": set_roots}], 0
    data["scenes"][data.get("scene", 0)].setdefault("nodes", []).append(k)
    if np.abs(poses - poses[0]).max() < 1e-9:
        return {"channels": [], "samplers": []}
    keys = append_accessor(data, blob, times[:, None], "SCALAR")
    quats = geometry.quaternions(poses[:, :3, :3])[:, [1, 2, 3, 0]]
    values = (("translation", poses[:, :3, 3], "VEC3"), ("rotation", quats, "VEC4"))
    samplers = [{"input": keys, "output": append_accessor(data, blob, v, kind), "interpolation": "LINEAR"}
                for _, v, kind in values]
    return {"samplers": samplers, "channels": [{"sampler": i, "target": {"node": k, "path": p}}
                                                for i, (p, _, _) in enumerate(values)]}


def _trs(pose: np.ndarray, scale: float) -> dict:
    x, y, z, w = geometry.quaternions(pose[:3, :3])[[1, 2, 3, 0]]
    return {"translation": pose[:3, 3].tolist(), "rotation": [x, y, z, w], "scale": [float(scale)] * 3}


def _together(animations: list) -> dict:
    """One animation of every channel of `animations`, in order (a later one keying a node's path wins)."""
    by_target = {}
    for a in animations:
        for c in a.get("channels") or []:
            target = c.get("target") or {}
            if target.get("node") is not None:
                by_target[(target["node"], target.get("path"))] = (a["samplers"][c["sampler"]], target)
    return {"name": SHOT_ANIMATION, "samplers": [dict(s) for s, _ in by_target.values()],
            "channels": [{"sampler": i, "target": dict(t)} for i, (_, t) in enumerate(by_target.values())]}


def scene_shot_glb(scene, base, gazed, fps: float) -> tuple[bytes, list]:
    """(GLB bytes, notes): the shot of the placed scene: its [set] file with his `scene_gltf` result of the
    gazed motion `gazed` (made from `base`, at `glb_motion`'s times), placed as his motion's root says."""
    path = Path(scene.set.path)
    doc, raw, _ = load_document(path, "set (glTF)")
    if _digest(doc, raw, path) != scene.set.file.digest:
        raise GazeigaError(f"{path}: the set file changed since the scene was read; run the command again")
    data, blob, notes = scene_gltf(scene, base, gazed, fps)
    if getattr(scene.character, "set_nodes", ()):    # a character inside the set: his clip is on his own nodes
        return node_shot_glb(data, blob), notes + [NODE_NOTE]
    raw, said = shot_glb(path, (data, blob), base.times, gazed.root, scene.motion_source.scale)
    return raw, [n for n in notes if "[[character.path]]" not in n] + said


NODE_NOTE = ("the shot GLB's first animation, \"gazeiga shot\", plays the set's animations and the gaze together "
             "(his gaze clip keys his own nodes in the set)")


def node_shot_glb(data: dict, blob: bytearray) -> bytes:
    """The GLB of `scene_gltf`'s result for a character inside the set (the set file with "gazeiga gaze" last,
    keying his nodes): "gazeiga shot" first (the set's animations and the gaze together, the gaze winning on
    his nodes), then the set's own, then the gaze alone."""
    *set_animations, gaze = data["animations"]
    data["animations"] = [_together(set_animations + [gaze]), *set_animations, gaze]
    return glb_bytes(data, bytes(blob))
