"""Your own character: reading glTF characters (`gazeiga.formats.gltf_reader.load_gltf`, then placing it
with `gazeiga.anim.character.place_character`).

    .venv/bin/python benchmarks/bench_gltf.py [--repeats 5]

A 5 MB GLB made here (a 40-bone chain skinning an 88,000-vertex, 176,000-triangle tube, joints u8,
weights float, and a 4 s clip at 30 fps on every bone's rotation and translation) and the bundled
robot (0.46 MB, 14 clips), each read and placed the repeats times: median wall-clock and CPU time (CPU
time is steadier on a shared machine). Goal: the 5 MB GLB read and placed in under 0.5 s.
"""

from __future__ import annotations

import argparse
import json
import statistics
import struct
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from gazeiga.anim.character import place_character  # noqa: E402
from gazeiga.formats.gltf_reader import load_gltf  # noqa: E402

ROBOT = ROOT / "scenes" / "characters" / "RobotExpressive.glb"
GOAL_S = 0.5


def _add(blob: bytearray, views: list, accessors: list, array: np.ndarray, kind: str, component: int, **extra) -> int:
    blob += b"\0" * (-len(blob) % 4)
    raw = np.ascontiguousarray(array).tobytes()
    views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(raw)})
    blob += raw
    accessors.append({"bufferView": len(views) - 1, "componentType": component, "count": len(array), "type": kind,
                      **extra})
    return len(accessors) - 1


def big_glb(bones: int = 40, rings: int = 2200, sides: int = 40, seconds: float = 4.0) -> bytes:
    """A tall tube skinned to a chain of bones named like a spine to a head, ~5 MB."""
    blob, views, accessors = bytearray(), [], []
    step = 1.7 / bones
    names = [f"Spine{k}" for k in range(bones - 2)] + ["Neck", "Head"]
    nodes = [{"name": n, "translation": [0.0, step if k else 0.0, 0.0], **({"children": [k + 1]} if k + 1 < bones else {})}
             for k, n in enumerate(names)]
    nodes += [{"name": "ArmL", "translation": [0.2, 0, 0]}, {"name": "ArmR", "translation": [-0.2, 0, 0]}]
    nodes[bones - 4]["children"] = nodes[bones - 4]["children"] + [bones, bones + 1]
    y = np.repeat(np.linspace(0.0, 1.7, rings), sides)
    a = np.tile(np.linspace(0, 2 * np.pi, sides, endpoint=False), rings)
    pos = np.stack([0.15 * np.cos(a), y, 0.15 * np.sin(a)], axis=1).astype(np.float32)
    k = np.arange(rings - 1)[:, None] * sides + np.arange(sides)[None]
    n = (k // sides) * sides + (k + 1) % sides
    faces = np.stack([np.stack([k, n, k + sides], -1), np.stack([n, n + sides, k + sides], -1)], 2).reshape(-1, 3)
    joint = np.minimum((y / step).astype(int), bones - 1)
    joints = np.stack([joint, np.minimum(joint + 1, bones - 1), joint, joint], 1).astype(np.uint8)
    frac = (y / step) - np.floor(y / step)
    weights = np.stack([1 - frac, frac, 0 * frac, 0 * frac], 1).astype(np.float32)
    ibm = np.stack([np.eye(4) for _ in range(bones)])
    ibm[:, 1, 3] = -np.arange(bones) * step
    attrs = {"POSITION": _add(blob, views, accessors, pos, "VEC3", 5126, min=pos.min(0).tolist(), max=pos.max(0).tolist()),
             "JOINTS_0": _add(blob, views, accessors, joints, "VEC4", 5121),
             "WEIGHTS_0": _add(blob, views, accessors, weights, "VEC4", 5126)}
    index = _add(blob, views, accessors, faces.astype(np.uint32).ravel(), "SCALAR", 5125)
    skin = {"joints": list(range(bones)), "inverseBindMatrices": _add(
        blob, views, accessors, ibm.transpose(0, 2, 1).reshape(-1, 16).astype(np.float32), "MAT4", 5126)}
    times = np.arange(int(seconds * 30) + 1, dtype=np.float32) / 30
    t_in = _add(blob, views, accessors, times, "SCALAR", 5126, min=[0.0], max=[float(times[-1])])
    samplers, channels = [], []
    for b in range(bones):
        angle = 0.05 * np.sin(2 * np.pi * times / seconds + b)
        q = np.stack([np.zeros_like(angle), np.sin(angle / 2), np.zeros_like(angle), np.cos(angle / 2)], 1)
        t = np.tile(nodes[b]["translation"], (len(times), 1)).astype(np.float32)
        for path, values, kind in (("rotation", q.astype(np.float32), "VEC4"), ("translation", t, "VEC3")):
            samplers.append({"input": t_in, "output": _add(blob, views, accessors, values, kind, 5126)})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": b, "path": path}})
    nodes.append({"name": "Tube", "mesh": 0, "skin": 0})
    blob += b"\0" * (-len(blob) % 4)
    doc = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0, len(nodes) - 1]}], "nodes": nodes,
           "meshes": [{"primitives": [{"attributes": attrs, "indices": index}]}], "skins": [skin],
           "animations": [{"name": "Idle", "samplers": samplers, "channels": channels}],
           "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(blob)}]}
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + bytes(blob)
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def timed(path: Path, repeats: int, **placement) -> tuple[float, float]:
    """(median wall s, median CPU s) of reading and placing `path`."""
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        place_character(load_gltf(path), **placement)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "big.glb"
        big.write_bytes(big_glb())
        rows = [("synthetic tube", big, {"clip": "Idle"}), ("bundled robot", ROBOT, {"clip": "Idle", "scale": 0.4})]
        print(f"{'file':<16} {'MB':>6} {'wall s':>8} {'CPU s':>8}")
        results = {}
        for name, path, placement in rows:
            wall, cpu = timed(path, args.repeats, **placement)
            results[name] = (wall, cpu)
            print(f"{name:<16} {path.stat().st_size / 1e6:>6.2f} {wall:>8.3f} {cpu:>8.3f}")
        size = big.stat().st_size / 1e6
    wall, cpu = results["synthetic tube"]
    verdict = "met" if cpu < GOAL_S else "NOT met"
    print(f"goal: a {size:.1f} MB GLB read and placed in < {GOAL_S} s: {verdict} in CPU time ({cpu:.3f} s; wall "
          f"{wall:.3f} s, median of {args.repeats}: wall clock swings with the shared machine's load)")


if __name__ == "__main__":
    main()
