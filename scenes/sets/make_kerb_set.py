"""Write scenes/sets/kerb-set.glb, the example set of scenes/shot.toml (CC0, made here from boxes and three
textures drawn here): paved pavements, an asphalt road along x with its centre line and a zebra crossing, a taxi (with a roof sign riding on it) driving past from his right to his left over 0-6 s, a
pedestrian walking along the far side, a bus stop sign, a shop across the road with a door (a matrix node), a camera behind his
left shoulder looking up the road to his right and dollying in, and a sun (ignored). Metres, y up, one animation per object, as Blender writes them.

    .venv/bin/python scenes/sets/make_kerb_set.py      # rewrites the file; the same bytes every time
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from gazeiga.anim import geometry
from gazeiga.formats.gltf_writer import glb_bytes

OUT = Path(__file__).with_name("kerb-set.glb")
FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                  [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.uint16)


class Doc:
    """A glTF document and its one buffer, filled as parts are added."""

    def __init__(self):
        self.data = {"asset": {"version": "2.0", "generator": "gazeiga scenes/sets/make_kerb_set.py",
                               "copyright": "CC0 1.0"}, "scene": 0, "scenes": [{"nodes": []}], "nodes": [],
                     "meshes": [], "materials": [], "accessors": [], "bufferViews": [], "buffers": [{}]}
        self.blob = bytearray()

    def view(self, raw: bytes) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.data["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(raw)})
        self.blob += raw
        return len(self.data["bufferViews"]) - 1

    def accessor(self, values: np.ndarray, kind: str, component: int = 5126) -> int:
        acc = {"bufferView": self.view(np.ascontiguousarray(values).tobytes()), "componentType": component,
               "count": len(values),
               "type": kind}
        if component == 5126:
            flat = np.asarray(values, float).reshape(len(values), -1)
            acc["min"], acc["max"] = flat.min(0).tolist(), flat.max(0).tolist()
        self.data["accessors"].append(acc)
        return len(self.data["accessors"]) - 1

    def box(self, lo, hi, rgb) -> int:
        """A mesh: the box lo-hi (its node's frame) in one colour."""
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])],
                           np.float32)
        self.data["materials"].append({"pbrMetallicRoughness": {"baseColorFactor": [*rgb, 1.0], "metallicFactor": 0.0}})
        self.data["meshes"].append({"primitives": [{"attributes": {"POSITION": self.accessor(corners, "VEC3")},
                                                    "indices": self.accessor(FACES.ravel(), "SCALAR", 5123),
                                                    "material": len(self.data["materials"]) - 1}]})
        return len(self.data["meshes"]) - 1

    def texture(self, image: np.ndarray) -> int:
        """A base colour texture of an (H, W, 3) uint8 image (top row first), repeated, mipmapped."""
        self.data.setdefault("images", []).append({"bufferView": self.view(png(image)), "mimeType": "image/png"})
        self.data.setdefault("samplers", [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}])
        self.data.setdefault("textures", []).append({"sampler": 0, "source": len(self.data["images"]) - 1})
        return len(self.data["textures"]) - 1

    def quad(self, lo, hi, y: float, texture: int, metres_per_tile: tuple) -> int:
        """A mesh: the level rectangle lo-hi (x, z) at height y, facing up, its texture repeated every
        metres_per_tile (along x, along z)."""
        (x0, z0), (x1, z1) = lo, hi
        corners = np.array([[x0, y, z0], [x1, y, z0], [x0, y, z1], [x1, y, z1]], np.float32)
        uv = np.array([[x0 / metres_per_tile[0], z0 / metres_per_tile[1]] for x0, _, z0 in corners], np.float32)
        self.data["materials"].append({"pbrMetallicRoughness": {"baseColorTexture": {"index": texture},
                                                                "metallicFactor": 0.0}})
        attributes = {"POSITION": self.accessor(corners, "VEC3"), "TEXCOORD_0": self.accessor(uv, "VEC2")}
        self.data["meshes"].append({"primitives": [{"attributes": attributes,
                                                    "indices": self.accessor(np.array([0, 2, 3, 0, 3, 1], np.uint16),
                                                                             "SCALAR", 5123),
                                                    "material": len(self.data["materials"]) - 1}]})
        return len(self.data["meshes"]) - 1

    def node(self, name: str, parent: int | None = None, **fields) -> int:
        self.data["nodes"].append({"name": name, **fields})
        k = len(self.data["nodes"]) - 1
        if parent is None:
            self.data["scenes"][0]["nodes"].append(k)
        else:
            self.data["nodes"][parent].setdefault("children", []).append(k)
        return k

    def animate(self, name: str, node: int, times, translations) -> None:
        self.data.setdefault("animations", []).append({"name": name, "samplers": [
            {"input": self.accessor(np.asarray(times, np.float32), "SCALAR"),
             "output": self.accessor(np.asarray(translations, np.float32), "VEC3"), "interpolation": "LINEAR"}],
            "channels": [{"sampler": 0, "target": {"node": node, "path": "translation"}}]})


def png(image: np.ndarray) -> bytes:
    """A PNG of an (H, W, 3) uint8 image, its deflate stream stored (level 0), so the bytes are the same
    whatever zlib wrote them."""
    h, w, _ = image.shape
    rows = b"".join(b"\0" + image[r].tobytes() for r in range(h))

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows, 0)) + chunk(b"IEND", b""))


def textures(d: Doc) -> dict:
    """The set's three textures, drawn here (a seeded generator for the grain): paving slabs, asphalt with
    the dashed centre line, a zebra crossing's stripes."""
    grain = np.random.default_rng(36).integers(-10, 11, (64, 64, 1))
    paving = np.full((64, 64, 3), (160, 158, 152)) + grain
    paving[::32, :], paving[:, ::32] = (110, 108, 104), (110, 108, 104)      # 1 m slabs (a tile is 2 m)
    asphalt = np.full((64, 64, 3), (58, 58, 62)) + grain
    asphalt[30:34, :32] = (225, 225, 215)                                  # the centre line, a dash per tile
    zebra = np.full((64, 64, 3), (58, 58, 62)) + grain
    zebra[:32, :] = (232, 232, 224)          # a stripe along the road and a gap per tile (1 m across it)
    return {k: d.texture(np.clip(v, 0, 255).astype(np.uint8))
            for k, v in (("paving", paving), ("asphalt", asphalt), ("zebra", zebra))}


def kerb_set() -> bytes:
    d = Doc()
    tex = textures(d)
    d.node("Pavement", mesh=d.box((-30, -0.1, -30), (30, -0.001, 30), (0.62, 0.62, 0.60)))
    d.node("Paving", mesh=d.quad((-30, -30), (30, 0.2), 0.0, tex["paving"], (2.0, 2.0)))
    d.node("FarPaving", mesh=d.quad((-30, 7.0), (30, 30), 0.0, tex["paving"], (2.0, 2.0)))
    d.node("Road", mesh=d.quad((-30, 0.2), (30, 7.0), 0.005, tex["asphalt"], (6.0, 6.8)))
    d.node("Crossing", mesh=d.quad((-1.1, 0.6), (1.9, 6.6), 0.008, tex["zebra"], (3.0, 1.0)))
    taxi = d.node("Taxi", translation=[-25.0, 0.0, 1.75], mesh=d.box((-2.1, 0.0, -0.9), (2.1, 1.45, 0.9),
                                                                       (0.95, 0.78, 0.10)))
    d.node("TaxiSign", taxi, translation=[0.0, 1.45, 0.0], mesh=d.box((-0.3, 0.0, -0.15), (0.3, 0.25, 0.15),
                                                                      (0.95, 0.95, 0.9)))
    d.animate("TaxiAction", taxi, [0.0, 6.0], [[-25.0, 0.0, 1.75], [20.0, 0.0, 1.75]])
    walker = d.node("Pedestrian", translation=[8.0, 0.0, 9.0], mesh=d.box((-0.25, 0.0, -0.15), (0.25, 1.7, 0.15),
                                                                           (0.30, 0.55, 0.30)))
    d.animate("PedestrianAction", walker, [0.0, 6.0], [[8.0, 0.0, 9.0], [-1.0, 0.0, 9.0]])
    sign = d.node("BusStopSign", translation=[-3.0, 0.0, -0.6], mesh=d.box((-0.05, 0.0, -0.05), (0.05, 2.4, 0.05),
                                                                           (0.5, 0.5, 0.5)))
    d.node("SignPlate", sign, translation=[0.0, 2.0, 0.0], mesh=d.box((-0.35, 0.0, -0.03), (0.35, 0.5, 0.03),
                                                                      (0.15, 0.35, 0.80)))
    d.node("Shop", translation=[4.0, 0.0, 12.0], mesh=d.box((-4, 0, 0), (4, 4, 2), (0.75, 0.55, 0.45)))
    door = np.eye(4)
    door[:3, :3], door[:3, 3] = geometry.rot_y(np.radians(8.0)), (2.0, 0.0, 11.9)
    d.node("Door", matrix=door.T.ravel().tolist(), mesh=d.box((-0.5, 0, 0), (0.5, 2.1, 0.08), (0.35, 0.20, 0.12)))
    look = geometry.look_at([2.8, 1.7, -3.4], [-6.0, 0.9, 3.0])
    d.data["cameras"] = [{"name": "ShotCam", "type": "perspective",
                          "perspective": {"yfov": 1.0, "aspectRatio": 4 / 3, "znear": 0.1, "zfar": 200.0}}]
    q = geometry.quaternions(look[:3, :3])
    camera = d.node("Camera", camera=0, translation=look[:3, 3].tolist(), rotation=[q[1], q[2], q[3], q[0]])
    d.animate("CameraAction", camera, [0.0, 6.0], [look[:3, 3], look[:3, 3] + [-0.3, 0.0, 0.3]])
    d.data["extensionsUsed"] = ["KHR_lights_punctual"]
    d.data["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 3.0}]}}
    d.node("Sun", translation=[4.0, 9.0, 7.0], extensions={"KHR_lights_punctual": {"light": 0}})
    d.data["buffers"][0]["byteLength"] = len(d.blob)
    return glb_bytes(d.data, bytes(d.blob))


if __name__ == "__main__":
    OUT.write_bytes(kerb_set())
    print(f"wrote {OUT}")
