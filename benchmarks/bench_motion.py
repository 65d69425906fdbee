"""Your own motion: reading a BVH take, and rendering the mocap scene beside the crossing.

    .venv/bin/python benchmarks/bench_motion.py [--repeats 5] [--frames 90]

1. Reading: a 1,000-frame, 31-joint BVH (the bundled CMU take resampled to 1000 frames, written to a
   temp folder) read and turned into a Take (`load_bvh` + `take_of`): median wall-clock and CPU time of
   the repeats (CPU time is steadier on a shared machine).
2. Rendering: scenes/mocap-walk.toml and scenes/crossing.toml at 480x360 with the face close-up and the
   gaze overlay, the demo genome's gaze, each in its own process (bench_render.py's worker), warmed up
   once, repeats interleaved; median fps and CPU ms a frame. The goal is a ratio: the mocap scene
   within 20% of the crossing's fps.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_render  # noqa: E402  (its worker renders any scene)

TAKE = ROOT / "scenes" / "motions" / "cmu-131_01-walk.bvh"
SCENES = {"crossing": ROOT / "scenes" / "crossing.toml", "mocap-walk": ROOT / "scenes" / "mocap-walk.toml"}
GOAL_READ_S, GOAL_RENDER = 0.2, 0.8


def read_times(repeats: int) -> tuple[list, int, int]:
    from gazeiga.formats.bvh_reader import load_bvh, take_of
    from gazeiga.formats.bvh_writer import resampled_bvh

    text = resampled_bvh(load_bvh(TAKE), 0.0, 6.0, 999 / 6.0)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "take-1000.bvh"
        path.write_text(text)
        times, cpu = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            take = take_of(load_bvh(path))
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
    return times, cpu, take.n_frames, take.skeleton.n_joints


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frames", type=int, default=90)
    args = ap.parse_args()
    times, cpu_read, frames, joints = read_times(max(args.repeats, 5))
    specs = {name: {"name": "ours", "scene": scene, "label": name} for name, scene in SCENES.items()}
    with bench_render.interleaved(specs, args.repeats, args.frames) as workers:
        pass
    load = os.getloadavg()[0]
    read = statistics.median(times)
    fps = {n: statistics.median(w.fps) for n, w in workers.items()}
    cpu = {n: statistics.median(w.cpu_ms) for n, w in workers.items()}
    print(f"gazeiga motion benchmark; load average {load:.1f} on {os.cpu_count()} CPUs; medians of {args.repeats}")
    print(f"read a {frames}-frame {joints}-joint BVH (load_bvh + take_of): {1000 * read:.0f} ms "
          f"(min {1000 * min(times):.0f}, max {1000 * max(times):.0f}), {1000 * statistics.median(cpu_read):.0f} ms CPU")
    for n in SCENES:
        print(f"render {n:<11} 480x360 + close-up + overlay: {fps[n]:6.1f} fps, {cpu[n]:5.1f} CPU ms a frame")
    ratio = fps["mocap-walk"] / fps["crossing"]
    print(f"mocap-walk / crossing: {ratio:.2f}x fps, {cpu['crossing'] / cpu['mocap-walk']:.2f}x CPU per frame")
    for text, ok in ((f"reading < {GOAL_READ_S} s", read < GOAL_READ_S),
                     (f"the mocap scene within 20% of the crossing's fps (>= {GOAL_RENDER}x)", ratio >= GOAL_RENDER)):
        print(f"  [{'ok' if ok else 'MISSED'}] {text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
