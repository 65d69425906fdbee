"""The synthetic character (synthetic_gltf.make_character) laid out again as real exporters lay out their
buffers: index accessors of several primitives sharing one bufferView at different byteOffsets, with the
vertex accessors reused by those primitives (a Ready Player Me avatar); vertex attributes interleaved in one
strided bufferView with padding, NORMAL as normalised BYTE and COLOR_0 as normalised UNSIGNED_SHORT
(KHR_mesh_quantization); POSITION as a sparse accessor. Each returns (doc, data) as make_character does,
its values decoded here from the plain file's tightly packed views (not by the reader under test)."""

from __future__ import annotations

import json

import numpy as np
from synthetic_gltf import make_character

DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
CODES = {np.dtype(v): k for k, v in DTYPES.items()}
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
KINDS = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
PAD = 0xAB               # padding bytes: a reader that ignores byteStride or byteOffset reads these


def plain_values(doc: dict, data: bytes, k: int) -> np.ndarray:
    """(count, width) values of accessors[k] of a make_character file (one tight view per accessor)."""
    a = doc["accessors"][k]
    view = doc["bufferViews"][a["bufferView"]]
    width = WIDTHS[a["type"]]
    return np.frombuffer(data, DTYPES[a["componentType"]], a["count"] * width, view["byteOffset"]).reshape(-1, width)


class Packer:
    """A new buffer: bufferViews holding several accessors each, at byteOffsets, optionally strided."""

    def __init__(self):
        self.data, self.views = bytearray(), []

    def view(self, chunks: list, stride: int | None = None) -> tuple[int, list]:
        """(view index, byteOffset of each chunk) for byte strings laid one after another, 4-aligned."""
        self.data += bytes([PAD]) * (-len(self.data) % 4)
        start, body, offsets = len(self.data), bytearray(), []
        for chunk in chunks:
            body += bytes([PAD]) * (-len(body) % 4)
            offsets.append(len(body))
            body += chunk
        self.data += body
        self.views.append({"buffer": 0, "byteOffset": start, "byteLength": len(body)})
        if stride:
            self.views[-1]["byteStride"] = stride
        return len(self.views) - 1, offsets

    def interleaved(self, arrays: list) -> tuple[int, list]:
        """One strided view of (V, w) arrays, each element 4-aligned, padding bytes PAD."""
        sizes = [a.dtype.itemsize * a.shape[1] for a in arrays]
        offsets = [sum(-(-s // 4) * 4 for s in sizes[:k]) for k in range(len(sizes))]
        stride = offsets[-1] + -(-sizes[-1] // 4) * 4
        rows = np.full((len(arrays[0]), stride), PAD, np.uint8)
        for a, o, s in zip(arrays, offsets, sizes):
            rows[:, o:o + s] = np.ascontiguousarray(a).view(np.uint8).reshape(len(a), s)
        v, _ = self.view([rows.tobytes()], stride=stride)
        return v, offsets

    def done(self, doc: dict) -> tuple[dict, bytes]:
        doc["bufferViews"] = self.views
        data = bytes(self.data) + bytes([PAD]) * (-len(self.data) % 4)
        doc["buffers"] = [{"byteLength": len(data)}]
        return doc, data


def _accessor(view: int, offset: int, values: np.ndarray, **extra) -> dict:
    return {"bufferView": view, "byteOffset": offset, "componentType": CODES[values.dtype], "count": len(values),
            "type": KINDS[values.shape[1]], **extra}


def shared_views(**kwargs) -> tuple[dict, bytes]:
    """The body split in two primitives (body box, head box) that reuse one POSITION, JOINTS_0 and WEIGHTS_0
    accessor; every index accessor in one bufferView, the skin's and the clip's accessors in another, each
    at its own byteOffset (a Ready Player Me avatar's layout)."""
    doc, data = make_character(**kwargs)
    doc = json.loads(json.dumps(doc))
    old = [plain_values(doc, data, k) for k in range(len(doc["accessors"]))]
    body, hat = doc["meshes"][0]["primitives"][0], doc["meshes"][1]["primitives"][0]
    faces = old[body["indices"]]
    index_arrays = [faces[:36], faces[36:], old[hat["indices"]]]   # the body box, the head box, the hat
    p = Packer()
    vertex = {k: old[k] for k in set(body["attributes"].values()) | set(hat["attributes"].values())}
    accessors, new = [], {}
    for k, values in sorted(vertex.items()):           # vertex data: a view of its own each (no stride needed)
        v, _ = p.view([values.tobytes()])
        new[k] = len(accessors)
        accessors.append({**doc["accessors"][k], "bufferView": v, "byteOffset": 0})
    v, offsets = p.view([a.tobytes() for a in index_arrays])
    index_ids = []
    for a, o in zip(index_arrays, offsets):
        index_ids.append(len(accessors))
        accessors.append(_accessor(v, o, a))
    rest = [k for k in range(len(old)) if k not in vertex and k not in (body["indices"], hat["indices"])]
    v, offsets = p.view([old[k].tobytes() for k in rest])
    for k, o in zip(rest, offsets):
        new[k] = len(accessors)
        accessors.append({**doc["accessors"][k], "bufferView": v, "byteOffset": o})
    attrs = {name: new[k] for name, k in body["attributes"].items()}
    doc["meshes"][0]["primitives"] = [{**body, "attributes": attrs, "indices": index_ids[0]},
                                      {**body, "attributes": dict(attrs), "indices": index_ids[1]}]
    hat.update(attributes={n: new[k] for n, k in hat["attributes"].items()}, indices=index_ids[2])
    _renumber(doc, new)
    doc["accessors"] = accessors
    return p.done(doc)


def normals_of(positions: np.ndarray) -> np.ndarray:
    """(V, 3) int8 normalised normals: away from the boxes' centres, x of vertex 0 at -128 (also -1.0)."""
    n = np.sign(positions - positions.mean(0)) * 127
    n = n.astype(np.int8)
    n[0, 0] = -128
    return n


def colours_of(v: int) -> np.ndarray:
    """(V, 3) uint16 normalised vertex colours from 0.2 to 1.0."""
    return (np.linspace(0.2, 1.0, v * 3).reshape(-1, 3) * 65535).astype(np.uint16)


def interleaved(**kwargs) -> tuple[dict, bytes]:
    """Each primitive's vertex attributes in one strided bufferView (POSITION, NORMAL as normalised BYTE,
    COLOR_0 as normalised UNSIGNED_SHORT, then JOINTS_0 and WEIGHTS_0), padding bytes between them; the last
    primitive's view ends the buffer (its last element's NORMAL ends 4 bytes before it)."""
    doc, data = make_character(**kwargs)
    doc = json.loads(json.dumps(doc))
    old = [plain_values(doc, data, k) for k in range(len(doc["accessors"]))]
    rest, p, accessors, new = _others(doc), Packer(), [], {}
    for k in rest:                                     # the skin's and the clip's first: the vertices end the buffer
        v, _ = p.view([old[k].tobytes()])
        new[k] = len(accessors)
        accessors.append({**doc["accessors"][k], "bufferView": v, "byteOffset": 0})
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            iv, _ = p.view([old[prim["indices"]].tobytes()])
            accessors.append(_accessor(iv, 0, old[prim["indices"]]))
            prim["indices"] = len(accessors) - 1
            names = list(prim["attributes"])
            arrays = [old[prim["attributes"][n]] for n in names]
            pos = old[prim["attributes"]["POSITION"]]
            names[1:1] = ["NORMAL", "COLOR_0"]
            arrays[1:1] = [normals_of(pos), colours_of(len(pos))]
            v, offsets = p.interleaved(arrays)
            attrs = {}
            for name, a, o in zip(names, arrays, offsets):
                k = prim["attributes"].get(name)
                meta = {key: doc["accessors"][k][key] for key in ("min", "max", "normalized") if k is not None
                        and key in doc["accessors"][k]}
                if name in ("NORMAL", "COLOR_0"):
                    meta["normalized"] = True
                attrs[name] = len(accessors)
                accessors.append(_accessor(v, o, a, **meta))
            prim["attributes"] = attrs
    _renumber(doc, new)
    doc["accessors"] = accessors
    return p.done(doc)


def sparse_positions(index_type: int = 5123, base: bool = True, **kwargs) -> tuple[dict, bytes]:
    """The body's POSITION as a sparse accessor: a base with the head box's 8 vertices at 0 (or, with
    base=False, no bufferView: all zeros) and sparse indices (of `index_type`) and values putting them back,
    the base, indices and values in one bufferView at byteOffsets."""
    doc, data = make_character(**kwargs)
    doc = json.loads(json.dumps(doc))
    k = doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    pos = plain_values(doc, data, k)
    rows = np.arange(8, 16) if base else np.arange(len(pos))
    zeroed = pos.copy()
    zeroed[rows] = 0.0
    p = Packer()
    for view in doc["bufferViews"]:                   # keep the other accessors where they are
        p.view([data[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]])
    chunks = [rows.astype(DTYPES[index_type]).tobytes(), pos[rows].tobytes()] + ([zeroed.tobytes()] if base else [])
    v, offsets = p.view(chunks)
    sparse = {"count": len(rows), "indices": {"bufferView": v, "byteOffset": offsets[0], "componentType": index_type},
              "values": {"bufferView": v, "byteOffset": offsets[1]}}
    acc = {key: doc["accessors"][k][key] for key in ("componentType", "count", "type", "min", "max")}
    if base:
        acc.update(bufferView=v, byteOffset=offsets[2])
    doc["accessors"][k] = {**acc, "sparse": sparse}
    return p.done(doc)


def _others(doc: dict) -> list:
    """Accessors of the skin and the clip (not of a mesh), in order."""
    used = {k for m in doc["meshes"] for pr in m["primitives"] for k in [*pr["attributes"].values(), pr["indices"]]}
    return [k for k in range(len(doc["accessors"])) if k not in used]


def _renumber(doc: dict, new: dict) -> None:
    """The skin's and the clip's accessor indices after a re-layout (`new`: old index -> new)."""
    for skin in doc["skins"]:
        skin["inverseBindMatrices"] = new[skin["inverseBindMatrices"]]
    for anim in doc["animations"]:
        for s in anim["samplers"]:
            s["input"], s["output"] = new[s["input"]], new[s["output"]]
