"""A textured set for the render benchmark, generated (no file is committed): a paved ground of 20k
triangles under one tiled texture, blocks of buildings along both sides of the crossing's road (each
block one mesh of subdivided boxes sharing a facade texture of windows), and textured crates on the
sidewalks; 114,080 triangles in 81 meshes, written as a GLB (`write_set`) and read back through gazeiga's
own glTF code (`gltf_reader.primitive_arrays`: the materials, textures and samplers the renderer draws).

    .venv/bin/python benchmarks/textured_set.py renders/textured-set.glb

Until the set reader lands (issue 36 item 1, branch `set`), `SetBody` draws the set through the
character path: the scene's own body plus the set's meshes, static, in the main view only (as the
ground and props are), each culled by its bounding sphere like every other mesh.
"""

from __future__ import annotations

import io
import json
import struct
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from gazeiga.render.bodies import Body, BodyMesh, BodyPose, local_sphere, rigid_spheres

GRID = 100                    # the ground: GRID x GRID quads over GROUND_M x GROUND_M metres
GROUND_M = 200.0
SUBDIVISIONS = 6              # a building's side: SUBDIVISIONS x SUBDIVISIONS quads
BLOCKS, PER_BLOCK = 32, 8     # blocks of buildings, buildings a block
CRATES = 48


def _png(rgb: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(np.asarray(rgb, np.uint8)).save(out, format="PNG")
    return out.getvalue()


def paving(n: int = 256) -> np.ndarray:
    """(n, n, 3) square paving stones with dark joints and a little seeded noise."""
    rng = np.random.default_rng(7)
    y, x = np.mgrid[0:n, 0:n]
    stone = 150 + rng.integers(-25, 25, (8, 8))[(y // (n // 8)), (x // (n // 8))]
    joint = ((x % (n // 8)) < 3) | ((y % (n // 8)) < 3)
    grey = np.where(joint, 70, stone) + rng.integers(-8, 8, (n, n))
    return np.stack([grey, grey * 0.97, grey * 0.92], axis=-1).clip(0, 255)


def facade(n: int = 512) -> np.ndarray:
    """(n, n, 3) a wall with a grid of lit and dark windows."""
    rng = np.random.default_rng(11)
    y, x = np.mgrid[0:n, 0:n]
    cell = n // 8
    window = ((x % cell) > cell // 5) & ((x % cell) < cell - cell // 5) & ((y % cell) > cell // 4) & \
             ((y % cell) < cell - cell // 6)
    lit = rng.random((8, 8))[(y // cell), (x // cell)] > 0.6
    wall = np.array([180, 150, 120])
    glass = np.where(lit[..., None], [240, 220, 150], [50, 60, 80])
    return np.where(window[..., None], glass, wall)


def crate(n: int = 128) -> np.ndarray:
    y, x = np.mgrid[0:n, 0:n]
    edge = (np.minimum(np.minimum(x, n - 1 - x), np.minimum(y, n - 1 - y)) < n // 10) | (np.abs(x - y) < n // 16)
    plank = 140 + 20 * ((y // (n // 6)) % 2)
    wood = np.stack([plank, plank * 0.75, plank * 0.45], axis=-1)
    return np.where(edge[..., None], [90, 60, 30], wood)


def _grid(origin, du, dv, n: int, uv_scale) -> tuple:
    """A quad grid from origin along du, dv (3,) in n x n quads: positions, normals, uv, faces (front: du x dv)."""
    s = np.linspace(0.0, 1.0, n + 1)
    a, b = np.meshgrid(s, s, indexing="ij")
    positions = origin + a.reshape(-1, 1) * du + b.reshape(-1, 1) * dv
    normal = np.cross(du, dv)
    normals = np.tile(normal / np.linalg.norm(normal), (len(positions), 1))
    uv = np.stack([a.ravel() * uv_scale[0], (1.0 - b.ravel()) * uv_scale[1]], axis=1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    k = i * (n + 1) + j
    faces = np.concatenate([np.stack([k, k + n + 1, k + 1], -1), np.stack([k + 1, k + n + 1, k + n + 2], -1)])
    return positions, normals, uv, faces.reshape(-1, 3)


def _box(centre, size, n: int, texels_per_m: float) -> tuple:
    """Four walls and a roof of a box on the ground (its base centre `centre`), n x n quads a side."""
    (x, y, z), (w, h, d) = centre, size
    lo = np.array([x - w / 2, y, z - d / 2])
    ex, ey, ez = np.array([w, 0, 0.0]), np.array([0, h, 0.0]), np.array([0, 0, d])
    sides = [(lo + ez, ex, ey, (w, h)), (lo + ex + ez, -ez, ey, (d, h)), (lo + ex, -ex, ey, (w, h)),
             (lo, ez, ey, (d, h)), (lo + ey + ez, ex, -ez, (w, d))]
    return _merge([_grid(o, du, dv, n, np.asarray(m) * texels_per_m) for o, du, dv, m in sides])


def _merge(parts: list) -> tuple:
    start = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    return (*(np.concatenate([p[i] for p in parts]) for i in range(3)),
            np.concatenate([p[3] + s for p, s in zip(parts, start)]))


def meshes() -> list:
    """[(name, texture index, (positions, normals, uv, faces))]: the ground, the blocks, the crates."""
    rng = np.random.default_rng(3)
    half = GROUND_M / 2
    out = [("ground", 0, _grid(np.array([-half, -0.03, half]), np.array([GROUND_M, 0, 0.0]),
                                np.array([0, 0, -GROUND_M]), GRID, (GROUND_M / 2, GROUND_M / 2)))]
    for b in range(BLOCKS):                      # along the road (x), behind both sidewalks
        side = 1 if b % 2 else -1
        x0 = -56.0 + 7.0 * (b // 2)
        buildings = []
        for k in range(PER_BLOCK):
            w, d, h = rng.uniform(3, 6), rng.uniform(4, 8), rng.uniform(6, 24)
            z = (14.0 if side > 0 else -9.0) + side * (k // 4) * 9.0 + side * d / 2
            buildings.append(_box((x0 + rng.uniform(-1, 1), 0.0, z + rng.uniform(-0.5, 0.5)), (w, h, d),
                                  SUBDIVISIONS, 0.25))
        out.append((f"block{b}", 1, _merge(buildings)))
    for c in range(CRATES):
        s = rng.uniform(0.4, 0.9)
        x, z = rng.uniform(-30, 30), rng.choice([rng.uniform(-7, -3), rng.uniform(9.5, 12)])
        out.append((f"crate{c}", 2, _box((x, 0.0, z), (s, s, s), 2, 1 / s)))
    return out


def write_set(path: Path) -> int:
    """Write the set as a GLB at `path` (its meshes at the origin, one node each); returns its triangles."""
    data, views, accessors = bytearray(), [], []

    def add(array, kind, component, target=None) -> int:
        data.extend(b"\0" * (-len(data) % 4))
        raw = np.ascontiguousarray(array).tobytes()
        views.append({"buffer": 0, "byteOffset": len(data), "byteLength": len(raw), **({"target": target} if target else {})})
        data.extend(raw)
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": len(array), "type": kind}
        if kind == "VEC3" and component == 5126:
            acc["min"], acc["max"] = np.min(array, 0).tolist(), np.max(array, 0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    images = []
    for rgb in (paving(), facade(), crate()):
        raw = _png(rgb)
        data.extend(b"\0" * (-len(data) % 4))
        views.append({"buffer": 0, "byteOffset": len(data), "byteLength": len(raw)})
        data.extend(raw)
        images.append({"bufferView": len(views) - 1, "mimeType": "image/png"})
    nodes, gl_meshes, triangles = [], [], 0
    for name, texture, (positions, normals, uv, faces) in meshes():
        attrs = {"POSITION": add(positions.astype(np.float32), "VEC3", 5126, 34962),
                 "NORMAL": add(normals.astype(np.float32), "VEC3", 5126, 34962),
                 "TEXCOORD_0": add(uv.astype(np.float32), "VEC2", 5126, 34962)}
        prim = {"attributes": attrs, "indices": add(faces.astype(np.uint32).ravel(), "SCALAR", 5125, 34963),
                "material": texture}
        gl_meshes.append({"name": name, "primitives": [prim]})
        nodes.append({"name": name, "mesh": len(gl_meshes) - 1})
        triangles += len(faces)
    materials = [{"name": n, "pbrMetallicRoughness": {"baseColorTexture": {"index": k}, "metallicFactor": 0.0}}
                 for k, n in enumerate(("paving", "facade", "crate"))]
    doc = {"asset": {"version": "2.0", "generator": "gazeiga benchmarks/textured_set.py"}, "scene": 0,
           "scenes": [{"nodes": list(range(len(nodes)))}], "nodes": nodes, "meshes": gl_meshes,
           "materials": materials, "textures": [{"source": k, "sampler": 0} for k in range(3)],
           "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}], "images": images,
           "accessors": accessors, "bufferViews": views}
    data.extend(b"\0" * (-len(data) % 4))
    doc["buffers"] = [{"byteLength": len(data)}]
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(data), 0x004E4942) + bytes(data)
    Path(path).write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)
    return triangles


def read_set(path: Path) -> list:
    """[BodyMesh] of every mesh node of the set (nodes at the root, no transform: as write_set writes them),
    read by gazeiga's glTF code: its colours, UVs and textures as a set reader would hand them over."""
    from gazeiga.formats.gltf_data import load_document
    from gazeiga.formats.gltf_reader import primitive_arrays

    doc, _, buffers = load_document(Path(path))
    out = []
    for node in doc.nodes:
        for k, prim in enumerate(doc.meshes[node.mesh].primitives):
            a = primitive_arrays(doc, prim, buffers, Path(path), f"meshes[{node.mesh}].primitives[{k}]")
            part = (a["positions"], a["normals"], a["colors"] / 255.0, a["faces"])
            out.append(BodyMesh(part, lod="main", name=node.name, uv=a["uv"], texture=a["texture"]))
    return out


class SetBody(Body):
    """The scene's body plus the set's static meshes (BodyMesh, lod "main", pose the identity)."""

    def __init__(self, body: Body, set_meshes: list):
        self.body, self.meshes = body, tuple(body.meshes) + tuple(set_meshes)
        self.head_radius_m = body.head_radius_m
        self._spheres = [local_sphere(m.part) for m in set_meshes]

    def check(self, motion) -> None:
        self.body.check(motion)

    def pose(self, motion, world) -> BodyPose:
        p = self.body.pose(motion, world)
        T, n = len(world), len(self._spheres)
        eye = np.broadcast_to(np.eye(4), (T, n, 4, 4))
        spheres = np.concatenate([p.spheres, rigid_spheres(self._spheres, eye)], axis=1)
        return BodyPose(np.concatenate([p.poses, eye], axis=1), spheres, p.whole, p.head, p.vertices)


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "renders/textured-set.glb")
    print(f"{out}: {write_set(out)} triangles, {out.stat().st_size / 1e6:.1f} MB")
