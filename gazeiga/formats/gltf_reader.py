"""glTF 2.0 reader: a character's node tree, skins, meshes, materials and clips as plain arrays, handed
to `gazeiga.anim.character` as a `CharacterFile`. The JSON is read by the glTF schema's field names; accessors
are decoded with numpy (trimesh's loader keeps no skins, weights or animations).

Reads .gltf (JSON + .bin and images beside it, or data URIs), .glb and .vrm (a GLB with VRM 0.x or 1.0's
humanoid map); nodes with TRS or a matrix; JOINTS_0/WEIGHTS_0 in every allowed component type
(weights renormalised); meshes with a skin, and meshes hanging rigidly off a node; LINEAR, STEP and
CUBICSPLINE samplers. Base colour textures (`gltf_images`) reach the renderer with their UVs and sampler. Every error
is one line naming the file (and the JSON's line or the glTF object) and what to do; nothing outside
the file's folder is ever read.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.character import CharacterFile, Clip, Node
from gazeiga.anim.lookat import LINEAR_CURVE, EyeRanges, RangeMap
from gazeiga.anim.skin import CharacterMesh, RigidPart, SkinnedPart
from gazeiga.errors import MotionError
from gazeiga.formats.gltf_data import Buffers, accessor, load_document, resolve_uri
from gazeiga.formats.gltf_images import base_color

# VRM bone names of the gaze roles, in preference order.
VRM_ROLES = {"chest": ("upperChest", "chest", "spine"), "neck": ("neck",), "head": ("head",),
             "eye_l": ("leftEye",), "eye_r": ("rightEye",)}


def load_gltf(path: str | Path) -> CharacterFile:
    """Read a .glb, .gltf or .vrm character. MotionError (one line) when it cannot be used."""
    path = Path(path)
    doc, raw, buffers = load_document(path)
    try:
        return _character(doc, raw, buffers, path)
    except (TypeError, ValueError, AttributeError, KeyError, IndexError) as e:   # a field of the wrong type
        raise MotionError(f"{path}: its JSON does not follow the glTF schema ({type(e).__name__}: {str(e)[:80]}); "
                          "export it again") from None


def load_set_character(path: str | Path, name: str) -> tuple[CharacterFile, tuple, int]:
    """([character] node = name: the skinned character inside a set file, his nodes' positions in the set's
    depth-first order, his parent's position there (-1: a root)). He is the node's subtree and, when a skin
    under it has joints outside it (the node is an armature's mesh), the subtree of each top joint, which
    must hang from the same parent (Blender: the armature's mesh beside its bones). His clips: the set's
    animations that key his nodes (their other channels dropped); several are merged into one first clip,
    "A + B", as the set plays them together. MotionError (one line) when the node holds no skin."""
    path = Path(path)
    doc, raw, buffers = load_document(path, "set (glTF)")
    try:
        order, parents = _tree(doc, _scene_roots(doc, path), path)
        at = _unique([doc.nodes[n].name or f"node{n}" for n in order]).index(name)
        mine = _his_nodes(doc, order, parents, at, name, path)
        char = _character(doc, raw, buffers, path, [order[k] for k in mine if parents[k] not in mine])
        return replace(char, frame_node=char.node_index.index(order[at])), tuple(mine), parents[at]
    except (TypeError, ValueError, AttributeError, KeyError, IndexError) as e:   # a field of the wrong type
        raise MotionError(f"{path}: its JSON does not follow the glTF schema ({type(e).__name__}: {str(e)[:80]}); "
                          "export it again") from None


def _his_nodes(doc, order: list, parents: list, at: int, name: str, path: Path) -> list:
    """Set positions of the character at position `at`: its subtree, plus its skins' joints' subtrees."""
    position = {n: i for i, n in enumerate(order)}
    mine = set(_subtree(parents, at))
    skins = {doc.nodes[order[k]].skin for k in mine if doc.nodes[order[k]].mesh is not None} - {None}
    if not skins:
        holders = [doc.nodes[n].name or f"node{n}" for n in order
                   if doc.nodes[n].mesh is not None and doc.nodes[n].skin is not None]
        node = doc.nodes[order[at]]
        kind = "a mesh" if node.mesh is not None else "a camera" if node.camera is not None else "an empty"
        raise MotionError(f"{path}: node {name!r} is {kind} with no skinned mesh on or under it, so no character; "
                          "give node = " + (f"one of the nodes that hold skins: {', '.join(holders[:10])}" if holders
                                            else "a skinned character's node (this set holds no skin)"))
    for s in sorted(skins):
        joints = {position[j] for j in doc.skins[s].joints or [] if j in position}
        for top in sorted(j for j in joints - mine if parents[j] not in joints):
            if parents[top] != parents[at]:
                raise MotionError(f"{path}: node {name!r}'s skin has joints under {_name(doc, order, parents[top])}, "
                                  "not beside it; give node = the node that holds both (the armature)")
            mine |= set(_subtree(parents, top))
    return sorted(mine)


def _subtree(parents: list, at: int) -> list:
    """[at, then every position under it] (depth-first order: its descendants follow it)."""
    out = {at}
    for k in range(at + 1, len(parents)):
        if parents[k] not in out:
            break
        out.add(k)
    return sorted(out)


def _name(doc, order: list, k: int) -> str:
    return "the scene's root" if k < 0 else repr(doc.nodes[order[k]].name or f"node{order[k]}")


def _character(doc, raw: bytes, buffers: Buffers, path: Path, roots: list | None = None) -> CharacterFile:
    """The character of the scene's node trees, or of the trees under `roots` (node indices; a character in a
    set: his clips only the animations that key his nodes, several merged)."""
    order, parents = _tree(doc, _scene_roots(doc, path) if roots is None else roots, path)
    position = {n: i for i, n in enumerate(order)}
    nodes = tuple(_node(doc.nodes[n], n, path) for n in order)
    warnings = []
    mesh = _mesh(doc, buffers, order, position, nodes, path, warnings)
    clips = tuple(_clip(doc, a, k, buffers, position, path, warnings) for k, a in enumerate(doc.animations or []))
    if roots is not None:
        clips = tuple(c for c in clips if c.channels)
        if len(clips) > 1:
            clips = (Clip(" + ".join(c.name for c in clips), tuple(ch for c in clips for ch in c.channels)), *clips)
    names = _unique([n.name for n in nodes])
    return CharacterFile(path=str(path), names=names, parents=tuple(parents), nodes=nodes, mesh=mesh, clips=clips,
                         vrm=_vrm(doc, position, names), warnings=tuple(warnings),
                         digest=hashlib.sha256(raw).hexdigest(), n_materials=len(doc.materials or []),
                         n_skins=len(doc.skins or []), node_index=tuple(order), vrm_version=_vrm_version(doc),
                         mesh_nodes=tuple(position[n] for n in order if doc.nodes[n].mesh is not None),
                         look_at=_look_at(doc, path), look_expressions=_look_expressions(doc))


def gltf_files(path: Path) -> list:
    """[the file, then every .bin and image it names beside it] (what a run copies with its scene)."""
    doc, _, _ = load_document(path)
    uris = [b.uri for b in doc.buffers or []] + [i.uri for i in doc.images or []]
    files = [path]
    for uri in uris:
        if uri and not uri.startswith("data:"):
            files.append(resolve_uri(path, uri))
    return list(dict.fromkeys(files))


def _scene_roots(doc, path: Path) -> list:
    if not doc.nodes:
        raise MotionError(f"{path}: the glTF has no nodes, so no character; export the character with its armature")
    if doc.scenes:
        k = doc.scene if doc.scene is not None else 0
        if not 0 <= k < len(doc.scenes):
            raise MotionError(f"{path}: scene {k} does not exist (the file has {len(doc.scenes)}); export it again")
        return list(doc.scenes[k].nodes or [])
    children = {c for n in doc.nodes for c in (n.children or [])}
    return [i for i in range(len(doc.nodes)) if i not in children]


def _tree(doc, roots: list, path: Path) -> tuple[list, list]:
    """Node indices in depth-first order from the scene's roots, and each one's parent position (-1)."""
    order, parents, seen = [], [], set()
    stack = [(r, -1) for r in reversed(roots)]
    while stack:
        n, parent = stack.pop()
        if not isinstance(n, int) or not 0 <= n < len(doc.nodes) or n in seen:
            raise MotionError(f"{path}: node {n} is missing or has two parents (nodes[] is not a tree); export it again")
        seen.add(n)
        order.append(n)
        parents.append(parent)
        me = len(order) - 1
        stack.extend((c, me) for c in reversed(doc.nodes[n].children or []))
    return order, parents


def _node(node, n: int, path: Path) -> Node:
    """A node's rest TRS (a matrix node decomposed: translation, rotation, scale per axis)."""
    name = node.name or f"node{n}"
    if node.matrix is not None:
        m = np.asarray(node.matrix, float)
        if m.shape != (16,) or not np.all(np.isfinite(m)):
            raise MotionError(f"{path}: nodes[{n}] ({name}): matrix must be 16 finite numbers; export it again")
        m = m.reshape(4, 4).T                    # column-major
        scale = np.linalg.norm(m[:3, :3], axis=0)
        if np.any(scale < 1e-12):
            raise MotionError(f"{path}: nodes[{n}] ({name}): its matrix has a zero scale; export it again")
        rotation = geometry.nearest_rotation(m[:3, :3] / scale)
        return Node(name, m[:3, 3].copy(), geometry.quaternions(rotation), scale)
    t = np.asarray(node.translation if node.translation is not None else (0, 0, 0), float)
    q = np.asarray(node.rotation if node.rotation is not None else (0, 0, 0, 1), float)
    s = np.asarray(node.scale if node.scale is not None else (1, 1, 1), float)
    if t.shape != (3,) or q.shape != (4,) or s.shape != (3,) or not all(np.all(np.isfinite(v)) for v in (t, q, s)):
        raise MotionError(f"{path}: nodes[{n}] ({name}): translation, rotation or scale is not finite numbers of the "
                          "right length; export it again")
    if np.linalg.norm(q) < 1e-9:
        raise MotionError(f"{path}: nodes[{n}] ({name}): rotation is a zero quaternion; export it again")
    return Node(name, t, np.array([q[3], q[0], q[1], q[2]]) / np.linalg.norm(q), s)


def _unique(names: list) -> tuple:
    """Node names made unique (a mesh node is often named as its bone): the later ones get `#k`."""
    seen, out = {}, []
    for k, n in enumerate(names):
        out.append(n if n not in seen else f"{n}#{k}")
        seen[n] = True
    return tuple(out)


def _mesh(doc, buffers: Buffers, order, position, nodes, path: Path, warnings: list) -> CharacterMesh:
    skinned, rigid = [], []
    morphs = False
    for n in order:
        node = doc.nodes[n]
        if node.mesh is None:
            continue
        if not 0 <= node.mesh < len(doc.meshes or []):
            raise MotionError(f"{path}: nodes[{n}] names mesh {node.mesh}, which does not exist; export it again")
        skin = None
        if node.skin is not None:
            skin = _skin(doc, node.skin, buffers, position, path)
        for k, prim in enumerate(doc.meshes[node.mesh].primitives):
            where = f"meshes[{node.mesh}].primitives[{k}]"
            if prim.mode not in (None, 4):
                warnings.append(f"{where}: mode {prim.mode} (points or lines) is not drawn")
                continue
            arrays = primitive_arrays(doc, prim, buffers, path, where)
            morphs |= bool(prim.targets)
            if skin is not None and "joints" in arrays:
                joint_index, inverse_bind = skin
                if arrays["joints"].max(initial=0) >= len(joint_index):
                    raise MotionError(f"{path}: {where}: JOINTS_0 names joint {int(arrays['joints'].max())} but the "
                                      f"skin has {len(joint_index)}; export it again")
                skinned.append(SkinnedPart(arrays["positions"], arrays["normals"], arrays["colors"], arrays["faces"],
                                           arrays["joints"], arrays["weights"], joint_index, inverse_bind,
                                           name=doc.meshes[node.mesh].name or where,
                                           morph=_morph(doc, prim, buffers, len(arrays["positions"]), path, where),
                                           mesh=node.mesh, node=n, target_names=_target_names(doc.meshes[node.mesh]),
                                           uv=arrays["uv"], texture=arrays["texture"]))
            else:
                rigid.append(RigidPart(arrays["positions"], arrays["normals"], arrays["colors"], arrays["faces"],
                                       position[n], name=doc.meshes[node.mesh].name or where, uv=arrays["uv"],
                                       texture=arrays["texture"]))
    if morphs:
        warnings.append("morph targets (blend shapes) are ignored but for eyes by expressions on a skinned mesh: the "
                        "face keeps its base shape")
    return CharacterMesh(tuple(skinned), tuple(rigid))


def _morph(doc, prim, buffers: Buffers, v: int, path: Path, where: str) -> np.ndarray | None:
    """(M, V, 3) float32 the primitive's morph targets' POSITION offsets (a target without one: zeros)."""
    if not prim.targets:
        return None
    out = np.zeros((len(prim.targets), v, 3), np.float32)
    for k, target in enumerate(prim.targets):
        if target.POSITION is not None:
            d = accessor(doc, buffers, target.POSITION, path, f"{where}.targets[{k}].POSITION")
            if d.shape != (v, 3):
                raise MotionError(f"{path}: {where}.targets[{k}].POSITION must be VEC3 for each of {v} vertices; "
                                  "export the mesh again")
            out[k] = d
    return out


def _target_names(mesh) -> tuple:
    """The mesh's morph target names (extras.targetNames, as Blender and three.js write them), or ()."""
    names = mesh.extras.targetNames if mesh.extras is not None else None
    return tuple(str(n) for n in names) if isinstance(names, list) else ()


def _skin(doc, k: int, buffers: Buffers, position: dict, path: Path):
    """(joint_index (S,) skeleton positions, inverse_bind (S, 4, 4)) of skins[k]."""
    if not 0 <= k < len(doc.skins or []):
        raise MotionError(f"{path}: skin {k} does not exist; export it again")
    skin = doc.skins[k]
    joints = list(skin.joints or [])
    missing = [j for j in joints if j not in position]
    if not joints or missing:
        raise MotionError(f"{path}: skins[{k}] has joints outside the scene's node tree ({missing[:3]}); export it again")
    if skin.inverseBindMatrices is None:
        ibm = np.broadcast_to(np.eye(4), (len(joints), 4, 4)).copy()
    else:
        ibm = accessor(doc, buffers, skin.inverseBindMatrices, path, f"skins[{k}].inverseBindMatrices")
        if ibm.shape != (len(joints), 16):
            raise MotionError(f"{path}: skins[{k}].inverseBindMatrices holds {len(ibm)} matrices for {len(joints)} "
                              "joints; export it again")
        ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1)
    return np.array([position[j] for j in joints]), ibm.astype(float)


def primitive_arrays(doc, prim, buffers: Buffers, path: Path, where: str) -> dict:
    """One triangle primitive as plain arrays: positions, normals (V, 3) float32, colors (V, 4) uint8
    (base colour factor x COLOR_0), faces (F, 3) uint32, uv (V, 2) float32 and texture (its base colour
    texture, `gazeiga.anim.skin.Texture`) or None, and joints, weights (V, 4) when it has them. The set
    reader reads its primitives here too, so both draw the same materials."""
    attrs = prim.attributes
    if attrs.POSITION is None:
        raise MotionError(f"{path}: {where} has no POSITION; export the mesh again")
    pos = accessor(doc, buffers, attrs.POSITION, path, f"{where}.POSITION").astype(np.float32)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise MotionError(f"{path}: {where}.POSITION must be VEC3; export the mesh again")
    v = len(pos)
    if prim.indices is not None:
        idx = accessor(doc, buffers, prim.indices, path, f"{where}.indices").astype(np.int64).ravel()
    else:
        idx = np.arange(v)
    if len(idx) % 3 or (len(idx) and (idx.min() < 0 or idx.max() >= v)):
        raise MotionError(f"{path}: {where}.indices must be triangles of vertices 0-{v - 1}; export the mesh again")
    faces = idx.reshape(-1, 3).astype(np.uint32)
    normals = _normals(doc, buffers, attrs, pos, faces, path, where)
    colors, uv, texture = base_color(doc, buffers, prim, v, path, where)
    out = {"positions": pos, "normals": normals, "colors": colors, "faces": faces, "uv": uv, "texture": texture}
    if attrs.JOINTS_0 is not None and attrs.WEIGHTS_0 is not None:
        joints = accessor(doc, buffers, attrs.JOINTS_0, path, f"{where}.JOINTS_0", normalize=False)
        weights = accessor(doc, buffers, attrs.WEIGHTS_0, path, f"{where}.WEIGHTS_0")
        if joints.shape != (v, 4) or weights.shape != (v, 4):
            raise MotionError(f"{path}: {where}: JOINTS_0 and WEIGHTS_0 must be VEC4 for each of {v} vertices")
        out["joints"], out["weights"] = joints.astype(np.int64), _renormalised(weights)
    return out


def _normals(doc, buffers, attrs, pos, faces, path, where) -> np.ndarray:
    if attrs.NORMAL is not None:
        n = accessor(doc, buffers, attrs.NORMAL, path, f"{where}.NORMAL").astype(np.float32)
        if n.shape == pos.shape:
            return n
    n = np.zeros_like(pos)
    tri = pos[faces.astype(np.int64)]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    for k in range(3):
        np.add.at(n, faces[:, k].astype(np.int64), fn)
    return (n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)).astype(np.float32)


def _renormalised(weights: np.ndarray) -> np.ndarray:
    """(V, 4) float32 weights summing to 1 (a vertex with none follows its first joint fully)."""
    w = np.clip(weights.astype(np.float64), 0.0, None)
    total = w.sum(axis=1, keepdims=True)
    none = total[:, 0] <= 1e-12
    w[none] = (1.0, 0.0, 0.0, 0.0)
    total[none] = 1.0
    return (w / total).astype(np.float32)


_PATHS = {"translation": 3, "rotation": 4, "scale": 3}


def _clip(doc, anim, k: int, buffers: Buffers, position: dict, path: Path, warnings: list) -> Clip:
    """One animation: per channel (node position, "translation" | "rotation" | "scale", interpolation,
    key times (K,), values (K, 3 | 4) or (K, 3, 3 | 4) for CUBICSPLINE's in-tangent, value, out-tangent)."""
    name = anim.name or f"animation{k}"
    channels = []
    for c, ch in enumerate(anim.channels or []):
        target = ch.target
        if target.path not in _PATHS or target.node is None or target.node not in position:
            continue                              # morph weights, pointers, nodes outside the scene
        if not 0 <= ch.sampler < len(anim.samplers or []):
            raise MotionError(f"{path}: animations[{k}] ({name}).channels[{c}] names sampler {ch.sampler}, which "
                              "does not exist; export it again")
        sampler = anim.samplers[ch.sampler]
        where = f"animations[{k}] ({name}).samplers[{ch.sampler}]"
        times = accessor(doc, buffers, sampler.input, path, f"{where}.input").astype(float).ravel()
        values = accessor(doc, buffers, sampler.output, path, f"{where}.output").astype(float)
        kind = sampler.interpolation or "LINEAR"
        width = _PATHS[target.path]
        per_key = 3 if kind == "CUBICSPLINE" else 1
        if kind not in ("LINEAR", "STEP", "CUBICSPLINE"):
            raise MotionError(f"{path}: {where}: interpolation {kind!r} is not glTF's LINEAR, STEP or CUBICSPLINE")
        if not len(times) or values.shape != (len(times) * per_key, width) or np.any(np.diff(times) < 0):
            raise MotionError(f"{path}: {where}: {len(times)} key times (increasing) need {len(times) * per_key} "
                              f"values of {width}; export the animation again")
        if not np.all(np.isfinite(times)) or not np.all(np.isfinite(values)):
            raise MotionError(f"{path}: {where}: key times and values must be finite; export the animation again")
        if per_key == 3:
            values = values.reshape(len(times), 3, width)
        if target.path == "rotation":             # glTF's (x, y, z, w) -> (w, x, y, z)
            values = values[..., [3, 0, 1, 2]]
        channels.append((position[target.node], target.path, kind, times, values))
    if any(c[1] == "scale" for c in channels):
        warnings.append(f"clip {name!r}: scale keys are kept in the export but not shown (the body keeps its rest "
                        "scale)")
    return Clip(name, tuple(channels))


def _vrm(doc, position: dict, names: tuple) -> dict:
    """{gaze role: node name} from VRM 0.x (`VRM`) or 1.0 (`VRMC_vrm`) humanoid bones, {} if none."""
    ext = doc.raw.get("extensions") or {}
    bones = {}
    if isinstance(ext.get("VRMC_vrm"), dict):
        human = ext["VRMC_vrm"].get("humanoid", {}).get("humanBones", {})
        if isinstance(human, dict):
            bones = {b: v.get("node") for b, v in human.items() if isinstance(v, dict)}
    elif isinstance(ext.get("VRM"), dict):
        human = ext["VRM"].get("humanoid", {}).get("humanBones", [])
        if isinstance(human, list):
            bones = {b.get("bone"): b.get("node") for b in human if isinstance(b, dict)}
    out = {}
    for role, choices in VRM_ROLES.items():
        node = next((bones[c] for c in choices if isinstance(bones.get(c), int) and bones[c] in position), None)
        if node is not None:
            out[role] = names[position[node]]
    return out


def _vrm_version(doc) -> str:
    """"1" (VRMC_vrm), "0" (VRM 0.x) or ""."""
    ext = doc.raw.get("extensions") or {}
    return "1" if "VRMC_vrm" in ext else "0" if "VRM" in ext else ""


_RANGE_MAPS_1 = ("rangeMapHorizontalInner", "rangeMapHorizontalOuter", "rangeMapVerticalDown", "rangeMapVerticalUp")
_RANGE_MAPS_0 = ("lookAtHorizontalInner", "lookAtHorizontalOuter", "lookAtVerticalDown", "lookAtVerticalUp")


def _look_at(doc, path: Path) -> tuple:
    """(kind "bone" | "expression" | "", EyeRanges or None): a VRM's look-at type and its range maps
    (VRM 1.0 `VRMC_vrm.lookAt`, VRM 0.x `VRM.firstPerson`; a map left out: 90 deg -> 10 deg for bones,
    -> weight 1 for expressions, as three-vrm takes it)."""
    ext = doc.raw.get("extensions") or {}
    if isinstance(ext.get("VRMC_vrm"), dict):
        look, where, names = ext["VRMC_vrm"].get("lookAt"), "VRMC_vrm.lookAt", _RANGE_MAPS_1
        kind = look.get("type", "bone") if isinstance(look, dict) else "bone"
        source = "VRM 1.0"
    elif isinstance(ext.get("VRM"), dict):
        look, where, names = ext["VRM"].get("firstPerson"), "VRM.firstPerson", _RANGE_MAPS_0
        kind = {"BlendShape": "expression"}.get(look.get("lookAtTypeName"), "bone") if isinstance(look, dict) else "bone"
        source = "VRM 0.x"
    else:
        return "", None
    look = look if isinstance(look, dict) else {}
    kind = "bone" if kind == "bone" else "expression"
    maps = [_range_map(look.get(n), f"{where}.{n}", path, source == "VRM 0.x", 10.0 if kind == "bone" else 1.0)
            for n in names]
    return kind, EyeRanges(*maps, source=source)


def _range_map(raw, where: str, path: Path, vrm0: bool, output: float) -> RangeMap:
    """One range map: VRM 1.0's {inputMaxValue, outputScale}; VRM 0.x's {curve, xRange, yRange}
    (left out: 90 deg in, `output` out: degrees for bones, a weight for expressions)."""
    raw = raw if isinstance(raw, dict) else {}
    names = ("xRange", "yRange") if vrm0 else ("inputMaxValue", "outputScale")
    into, out = (raw.get(n, d) for n, d in zip(names, (90.0, output)))
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in (into, out)) \
            or into <= 0:
        raise MotionError(f"{path}: {where}: {names[0]} must be a positive number of degrees and {names[1]} a number "
                          f"(got {into!r}, {out!r}); export the VRM again")
    curve = LINEAR_CURVE
    if vrm0 and raw.get("curve") is not None:
        flat = np.asarray(raw["curve"], float) if isinstance(raw["curve"], list) else np.zeros(0)
        if flat.size == 0 or flat.size % 4 or not np.all(np.isfinite(flat)) or np.any(np.diff(flat[::4]) < 0):
            raise MotionError(f"{path}: {where}.curve must be keys of 4 numbers (time, value, in, out tangents) in "
                              "time order; export the VRM again")
        curve = tuple(tuple(k) for k in flat.reshape(-1, 4).tolist())
    return RangeMap(float(into), float(out), curve)


LOOK_EXPRESSIONS = ("lookLeft", "lookRight", "lookUp", "lookDown")


def _look_expressions(doc) -> tuple:
    """((expression, ((mesh, morph target, weight 0-1), ...)), ...) of a VRM's look-at expressions: VRM
    1.0 `VRMC_vrm.expressions.preset` lookLeft/Right/Up/Down's morphTargetBinds (by node), VRM 0.x
    `blendShapeMaster.blendShapeGroups` presets lookleft/... (binds by mesh, weights 0-100)."""
    ext = doc.raw.get("extensions") or {}
    out = {}
    if isinstance(ext.get("VRMC_vrm"), dict):
        preset = ((ext["VRMC_vrm"].get("expressions") or {}).get("preset") or {})
        for name in LOOK_EXPRESSIONS:
            for b in (preset.get(name) or {}).get("morphTargetBinds") or []:
                node = b.get("node") if isinstance(b, dict) else None
                if isinstance(node, int) and 0 <= node < len(doc.nodes) and doc.nodes[node].mesh is not None:
                    out.setdefault(name, []).append((doc.nodes[node].mesh, int(b.get("index", 0)),
                                                     float(b.get("weight", 1.0))))
    elif isinstance(ext.get("VRM"), dict):
        groups = (ext["VRM"].get("blendShapeMaster") or {}).get("blendShapeGroups") or []
        by_preset = {n.lower(): n for n in LOOK_EXPRESSIONS}
        for g in groups:
            name = by_preset.get(str(g.get("presetName", "")).lower()) if isinstance(g, dict) else None
            for b in (g.get("binds") or []) if name else []:
                if isinstance(b, dict) and isinstance(b.get("mesh"), int):
                    out.setdefault(name, []).append((b["mesh"], int(b.get("index", 0)), float(b.get("weight", 100)) / 100))
    return tuple((n, tuple(out[n])) for n in LOOK_EXPRESSIONS if n in out)
