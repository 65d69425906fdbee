"""A shot's set from a .glb or .gltf (with its .bin and images beside it) into a `gazeiga.anim.shot_set.SetFile`.

The character reader's rules hold (`gltf_data`: the size cap, URIs never outside the file's folder, the
required extensions, the accessor spec), and its code reads the parts they share: node rest poses (TRS or a
matrix), meshes and materials (`gltf_reader._mesh`, whose colours come from `gltf_images`), animations
(`gltf_reader._clip`: LINEAR, STEP, CUBICSPLINE). Cameras are read (perspective only); lights are listed and
ignored (the renderer's sun and ambient light the set). Every error is one line naming the file and the fix.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from gazeiga.anim.shot_set import SetCamera, SetFile
from gazeiga.errors import MotionError
from gazeiga.formats.gltf_data import load_document, uri_bytes
from gazeiga.formats.gltf_reader import _clip, _mesh, _node, _scene_roots, _tree, _unique

MORPHS = "morph targets (blend shapes) are ignored: each mesh keeps its base shape"


def load_set(path: str | Path) -> SetFile:
    """Read a set file. MotionError (one line) when it cannot be used."""
    path = Path(path)
    doc, raw, buffers = load_document(path, "set (glTF)")
    if not doc.nodes:
        raise MotionError(f"{path}: the glTF has no nodes, so no set; export the scene with its objects")
    try:
        return _set(doc, raw, buffers, path)
    except (TypeError, ValueError, AttributeError, KeyError, IndexError) as e:   # a field of the wrong type
        raise MotionError(f"{path}: its JSON does not follow the glTF schema ({type(e).__name__}: {str(e)[:80]}); "
                          "export it again") from None


def _set(doc, raw: bytes, buffers, path: Path) -> SetFile:
    order, parents = _tree(doc, _scene_roots(doc, path), path)
    position = {n: i for i, n in enumerate(order)}
    nodes = tuple(_node(doc.nodes[n], n, path) for n in order)
    warnings: list = []
    mesh = _mesh(doc, buffers, order, position, nodes, path, warnings)
    warnings = [MORPHS if w.startswith("morph targets") else w for w in warnings]   # no eyes by expressions here
    clip_notes: list = []               # the character reader's notes on scale keys: a set shows them
    clips = tuple(_clip(doc, a, k, buffers, position, path, clip_notes) for k, a in enumerate(doc.animations or []))
    kinds = tuple(_kind(doc, n) for n in order)
    lights = [k for k, kind in enumerate(kinds) if kind == "light"]
    if lights:
        warnings.append(f"{len(lights)} light(s) ignored: gazeiga lights the set with its own sun and ambient light")
    names = _unique([n.name for n in nodes])
    if mesh.skinned:
        holders = [names[k] for k, n in enumerate(order) if doc.nodes[n].skin is not None and doc.nodes[n].mesh is not None]
        warnings.append("skinned meshes are drawn in the pose their skin has at t = 0 (one is the gazing character "
                        f"with [character] node = \"{holders[0]}\")")
    unplaced = tuple(doc.nodes[n].name or f"node{n}" for n in range(len(doc.nodes)) if n not in position)
    cameras = [_camera(doc, n, position[n], names[position[n]], path) for n in order if doc.nodes[n].camera is not None]
    flat = [names[position[n]] for n, c in zip((n for n in order if doc.nodes[n].camera is not None), cameras)
            if c is None]
    if flat:
        warnings.append(f"orthographic camera(s) ignored: {', '.join(flat)} (gazeiga draws a perspective camera only)")
    return SetFile(path=str(path), digest=_digest(doc, raw, path), names=names, parents=tuple(parents),
                   nodes=nodes, kinds=kinds, mesh=mesh, clips=clips, cameras=tuple(c for c in cameras if c),
                   warnings=tuple(warnings), unplaced=unplaced, node_index=tuple(order))


def _kind(doc, n: int) -> str:
    node = doc.nodes[n]
    lights = (doc.raw["nodes"][n].get("extensions") or {}).get("KHR_lights_punctual")
    return "mesh" if node.mesh is not None else "camera" if node.camera is not None else \
        "light" if lights is not None else "empty"


def _camera(doc, n: int, at: int, name: str, path: Path) -> SetCamera | None:
    """The perspective camera on nodes[n] (set position `at`), None for an orthographic one (a set may hold
    one beside the shot's: it is listed as ignored, and refused only when a scene looks through it)."""
    k = doc.nodes[n].camera
    if not isinstance(k, int) or not 0 <= k < len(doc.cameras or []):
        raise MotionError(f"{path}: nodes[{n}] ({name}) names camera {k}, which does not exist; export it again")
    cam = doc.cameras[k]
    where = f"{path}: cameras[{k}] ({cam.name or name}, on node {name})"
    if cam.type == "orthographic" and cam.orthographic is not None:
        return None
    if cam.type != "perspective" or cam.perspective is None:
        raise MotionError(f"{where} is {cam.type or 'of no type'}, and a glTF camera is perspective or orthographic; "
                          "export it again")
    p = cam.perspective
    yfov, znear = p.yfov, p.znear
    fine = (_positive(yfov) and yfov < np.pi and _positive(znear) and (p.aspectRatio is None or _positive(p.aspectRatio))
            and (p.zfar is None or (_positive(p.zfar) and p.zfar > znear)))
    if not fine:
        raise MotionError(f"{where}: yfov must be in (0, pi) rad, znear, aspectRatio and zfar positive, zfar > znear "
                          f"(got yfov {yfov!r}, znear {znear!r}, aspectRatio {p.aspectRatio!r}, zfar {p.zfar!r}); "
                          "export it again")
    return SetCamera(name=name, node=at, yfov_deg=float(np.degrees(yfov)),
                     aspect=None if p.aspectRatio is None else float(p.aspectRatio), znear=float(znear),
                     zfar=None if p.zfar is None else float(p.zfar))


def _positive(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v)) and v > 0


def _digest(doc, raw: bytes, path: Path) -> str:
    """sha256 over the file and every file beside it that it names (a .gltf's .bin and images)."""
    h = hashlib.sha256(raw)
    for item in [*(doc.buffers or []), *(doc.images or [])]:
        if item.uri and not item.uri.startswith("data:"):
            h.update(hashlib.sha256(uri_bytes(path, item.uri, "a file it names")).digest())
    return h.hexdigest()
