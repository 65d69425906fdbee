"""A result as the user's own character: the input glTF (every node, skin, mesh, material, image and clip
kept) as one GLB with ONE added animation, "gazeiga gaze", covering the scene's window from time 0 at
the clip's frame rate: the base motion (its own clip, resampled) with the gaze layered on the mapped
joints, so only those joints' rotations differ from the base clip (and, with eyes = "expressions", a
weights channel on each mesh node whose morph targets the eyes move).

A .gltf's buffers and images beside it are embedded: all buffers become the GLB's one BIN chunk (each
bufferView moved by its buffer's offset), each image a bufferView of it.
"""

from __future__ import annotations

import hashlib
import json
import struct
from pathlib import Path

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import Motion
from gazeiga.errors import GazeigaError
from gazeiga.formats.gltf_data import BIN_CHUNK, GLB_MAGIC, JSON_CHUNK, load_document, uri_bytes

ANIMATION_NAME = "gazeiga gaze"
ROLES = ("chest", "neck", "head", "eye_l", "eye_r")


def glb_motion(scene, fps: float) -> Motion:
    """The base motion the GLB of the (placed) scene's mesh character holds: the clip's frames."""
    return scene.sample(scene.frame_times(fps))


def scene_glb(scene, base: Motion, gazed: Motion, fps: float) -> tuple[bytes, list]:
    """(GLB bytes, notes): the placed scene's mesh character with the gazed motion `gazed` (made from `base`,
    at `glb_motion`'s times) added as one animation."""
    data, blob, notes = scene_gltf(scene, base, gazed, fps)
    return glb_bytes(data, bytes(blob)), notes


def scene_gltf(scene, base: Motion, gazed: Motion, fps: float) -> tuple[dict, bytearray, list]:
    """(glTF JSON, its one buffer, notes) of `scene_glb`'s file (the shot export adds it to a set)."""
    source = scene.motion_source
    path = scene.character.mesh_path
    doc, raw, buffers = load_document(Path(path))
    if hashlib.sha256(raw).hexdigest() != source.file.digest:
        raise GazeigaError(f"{path}: the character file changed since the scene was read; run the command again")
    times = base.times
    data = json.loads(json.dumps(doc.raw))        # a copy to add to
    blob = one_buffer(data, doc, buffers, Path(path))
    channels = _channels(source, base, gazed, times)
    _add_animation(data, blob, times, channels)
    notes = []
    if source.eyes == "expressions":
        notes.append("the eyes' gaze is in the GLB as its meshes' morph weights (a weights channel)")
    elif gazed.gaze_rig.virtual_eyes:
        notes.append("the character has no eye bones: the eyes' gaze is not in the GLB (the chest, neck and head "
                     "turns are)")
    if source.path is not None:
        notes.append("the scene's [[character.path]] carries it in the clips; the GLB keeps its clip in place, as "
                     "it came (the engine moves the character)")
    return data, blob, notes


def _channels(source, base, gazed, times) -> list:
    """[(file node index, path, (T, W) float32 values)] of the added animation: every channel of the base
    motion (its clip's, or a retargeted take's) resampled at `times`, and the rotation of every mapped
    gaze joint that is a node of the file."""
    trans, quats, scales = source.pose_arrays(times)
    rig = gazed.gaze_rig
    gaze = sorted({rig.index(r) for r in ROLES if r in rig.joints and rig.index(r) < source.n_nodes})
    quats = quats.copy()
    for j in gaze:
        quats[:, j] = geometry.quaternions(gazed.local[:, j])
    animated = source.animated() | {(j, "rotation") for j in gaze}
    arrays = {"translation": trans, "rotation": quats[..., [1, 2, 3, 0]], "scale": scales}   # -> (x, y, z, w)
    order = sorted(animated, key=lambda c: (c[0], ("translation", "rotation", "scale").index(c[1])))
    return [(source.file.node_index[n], p, arrays[p][:, n].astype(np.float32)) for n, p in order] \
        + _weights_channels(source, gazed)


def _weights_channels(source, gazed) -> list:
    """[(file node index, "weights", (T, M) float32)]: eyes = "expressions" as each mesh node's morph weights."""
    if getattr(source, "eye_shapes", None) is None:
        return []
    nodes = {}
    for part, weights in zip(source.mesh.skinned, source.morph_weights(gazed)):
        if weights is not None:
            nodes.setdefault(part.node, weights)
    return [(node, "weights", w.astype(np.float32)) for node, w in sorted(nodes.items())]


def one_buffer(data: dict, doc, buffers, path) -> bytearray:
    """Every buffer into one (buffer 0, the GLB's BIN chunk), every image into a bufferView of it."""
    blob = bytearray()
    offsets = []
    for k in range(len(data.get("buffers") or [])):
        pad(blob)
        offsets.append(len(blob))
        blob += buffers[k]
    for view in data.get("bufferViews") or []:
        view["byteOffset"] = view.get("byteOffset", 0) + offsets[view.get("buffer", 0)]
        view["buffer"] = 0
    for k, image in enumerate(data.get("images") or []):
        if "uri" in image:
            payload = uri_bytes(path, image.pop("uri"), f"images[{k}]")
            image["bufferView"] = _append_view(data, blob, payload)
            image.setdefault("mimeType", "image/png" if payload[:4] == b"\x89PNG" else "image/jpeg")
    data["buffers"] = [{"byteLength": 0}]
    return blob


def pad(blob: bytearray, fill: bytes = b"\0") -> None:
    blob += fill * (-len(blob) % 4)


def _append_view(data: dict, blob: bytearray, payload: bytes) -> int:
    pad(blob)
    data.setdefault("bufferViews", []).append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(payload)})
    blob += payload
    return len(data["bufferViews"]) - 1


def append_accessor(data: dict, blob: bytearray, values: np.ndarray, kind: str) -> int:
    values = np.ascontiguousarray(values, np.float32)
    view = _append_view(data, blob, values.tobytes())
    flat = values.reshape(len(values), -1)
    data.setdefault("accessors", []).append({"bufferView": view, "componentType": 5126, "count": len(values),
                                             "type": kind, "min": flat.min(axis=0).tolist(),
                                             "max": flat.max(axis=0).tolist()})
    return len(data["accessors"]) - 1


def _add_animation(data: dict, blob: bytearray, times: np.ndarray, channels: list) -> None:
    inputs = append_accessor(data, blob, np.asarray(times, np.float32)[:, None], "SCALAR")
    samplers, targets = [], []
    for node, path, values in channels:
        if path == "weights":          # glTF: one scalar per morph target per key
            out = append_accessor(data, blob, values.reshape(-1, 1), "SCALAR")
        else:
            out = append_accessor(data, blob, values, "VEC4" if path == "rotation" else "VEC3")
        samplers.append({"input": inputs, "output": out, "interpolation": "LINEAR"})
        targets.append({"sampler": len(samplers) - 1, "target": {"node": int(node), "path": path}})
    data.setdefault("animations", []).append({"name": ANIMATION_NAME, "samplers": samplers, "channels": targets})
    pad(blob)
    data["buffers"][0]["byteLength"] = len(blob)


def glb_bytes(data: dict, blob: bytes) -> bytes:
    """A GLB of a JSON document and its one buffer."""
    text = bytearray(json.dumps(data, separators=(",", ":")).encode())
    pad(text, b" ")
    body = bytearray(blob)
    pad(body)
    chunks = struct.pack("<II", len(text), JSON_CHUNK) + bytes(text)
    if body:
        chunks += struct.pack("<II", len(body), BIN_CHUNK) + bytes(body)
    return struct.pack("<4sII", GLB_MAGIC, 2, 12 + len(chunks)) + chunks
