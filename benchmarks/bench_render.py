"""Render throughput and memory of gazeiga.render, side by side with pyrender as installed and EGL.

    .venv/bin/python benchmarks/bench_render.py [--repeats 5] [--frames 180] [--rss-frames 2000] [--bodies-only]

First the bodies: a synthetic skinned character of 20k triangles (benchmarks/skin_character.py, linear
blend skinning every frame) against the capsule body, on the same take (scenes/mocap-walk.toml).

scenes/crossing.toml at 480x360 with everything on: the follow camera, the face close-up and the gaze
overlay, the demo genome's gaze. Each pipeline runs in its
own worker process (the GL backend is fixed per process, and the stock path leaks programs), warmed
up once; then the repeats are interleaved (ours, pbr, stock, egl, ours, ...) so that load from other
processes hits all of them alike. Reported: median wall-clock frames per second, and process CPU time
per frame (llvmpipe's threads included), which is steadier on a shared machine.

Pipelines (gazeiga.render.backend.PIPELINES); each reference switches one part of ours off, so every
part is shown to pay on the machine and PyOpenGL at hand:
  ours      uniform memo + Lambert shader + colour-only read-back (the default)
  pbr       pyrender's PBR shader instead of Lambert
  nomemo    pyrender's ShaderProgram, which sends every uniform for every primitive
  fullread  colour and depth read back by pyrender's render()
  stock     pyrender as installed (its program cache recompiles every program every frame under OSMesa
            with PyOpenGL 3.1.x; not with 4.0, which is why the stock ratio is printed with the version)
  egl       ours, through EGL (surfaceless llvmpipe here; the GPU path on farm nodes)

Goals are ratios of CPU time per frame, which is steadier than wall clock on a shared machine; absolute
fps are printed with the GL renderer and CPU count they were measured on.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "crossing.toml"
GENOME = ROOT / "scenes" / "demo-genome.json"
TAKE_SCENE = ROOT / "scenes" / "mocap-walk.toml"
GOAL_STOCK, GOAL_PART, GOAL_RSS_MB = 3.0, 1.1, 50.0   # CPU-per-frame ratios; MB
SKIN_TRIANGLES, GOAL_SKINNED = 20000, 1.5              # the skinned body's character; its CPU-per-frame ratio
WORKERS = {  # name: (pipeline, gl, share of --frames per repeat: the slow references render fewer)
    "ours": ("ours", "osmesa", 1.0),
    "pbr": ("pbr", "osmesa", 1 / 3),
    "nomemo": ("nomemo", "osmesa", 1 / 2),
    "fullread": ("fullread", "osmesa", 1 / 2),
    "stock": ("stock", "osmesa", 1 / 6),
    "egl": ("ours", "egl", 1.0),
}
LABELS = {"ours": "ours: uniform memo + Lambert + colour-only read-back",
          "pbr": "ours with pyrender's PBR shader",
          "nomemo": "ours without the uniform memo",
          "fullread": "ours reading colour and depth back",
          "stock": "pyrender as installed",
          "egl": "ours through EGL"}
PARTS = {"pbr": "the Lambert shader", "nomemo": "the uniform memo", "fullread": "the colour-only read-back"}


def rss_mb(field: str = "VmRSS") -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


# ------------------------------------------------------------------------------------------ worker

def worker(pipeline: str, gl: str, scene_path: str | Path = SCENE, body: str = "scene") -> None:
    """Answer one JSON line per request on stdin: `frames N`, `rss N`, `quit`. body "skinned": a synthetic
    skinned character (SKIN_TRIANGLES) on the scene's take, bound at its first frame, instead of the scene's."""
    from gazeiga.anim.gaze import animate
    from gazeiga.anim.placed import place
    from gazeiga.formats.genome_json import load_genome
    from gazeiga.formats.scene_toml import load_scene
    from gazeiga.ga.space import GenomeSpace
    from gazeiga.render import backend
    from gazeiga.render.clip import ClipRenderer
    from gazeiga.render.settings import RenderSettings

    t0 = time.perf_counter()
    scene = place(load_scene(scene_path))
    settings = RenderSettings(width=480, height=360, fps=30, inset=True, gl=gl, overlay="gaze")
    gaze = animate(scene, load_genome(GENOME, GenomeSpace.from_scene(scene)), settings.fps)
    drawn = None
    if body == "skinned":
        from skin_character import skin_character

        from gazeiga.anim.skin import head_sphere
        from gazeiga.render.skinned import SkinnedBody
        motion, rig = gaze.motion, gaze.motion.gaze_rig
        rest = motion.frames(slice(0, 1)).world()[0]
        mesh = skin_character(motion.skeleton, rig.index("head"), rest, scene.motion_source.height_m, SKIN_TRIANGLES)
        head = rig.index("head")
        drawn = SkinnedBody(mesh, motion.skeleton, head, head_sphere(mesh, motion.skeleton, head, rest))
    clip = ClipRenderer(scene, settings, pipeline=pipeline, body=drawn)

    def frames():
        while True:
            yield from clip.render_frames(gaze.motion, gaze)

    stream = frames()
    next(stream)
    info = backend.gl_info(settings) if pipeline == "ours" else {}
    triangles = sum(len(m.part[3]) for m in clip._graph.body.meshes)
    reply({"ready": True, "setup_s": time.perf_counter() - t0, "gl": info, "triangles": triangles})
    for line in sys.stdin:
        cmd, *arg = line.split()
        if cmd == "frames":
            n = int(arg[0])
            wall, cpu = time.perf_counter(), time.process_time()
            for _ in range(n):
                next(stream)
            reply({"n": n, "wall": time.perf_counter() - wall, "cpu": time.process_time() - cpu})
        elif cmd == "rss":
            n, before, samples = int(arg[0]), rss_mb(), []
            for i in range(1, n + 1):
                next(stream)
                if i % 500 == 0:
                    samples.append(round(rss_mb(), 1))
            reply({"before": before, "after": rss_mb(), "peak": rss_mb("VmHWM"), "samples": samples})
        else:
            return


def reply(obj: dict) -> None:
    print(json.dumps(obj), flush=True)


# ------------------------------------------------------------------------------------------ parent

class Worker:
    def __init__(self, name: str, scene: Path = SCENE, label: str | None = None, body: str = "scene"):
        pipeline, gl, self.share = WORKERS[name]
        self.name, self.gl = label or name, gl
        env = {**os.environ, "PYOPENGL_PLATFORM": gl}
        self.proc = subprocess.Popen([sys.executable, __file__, "--worker", pipeline, gl, str(scene), body], cwd=ROOT,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        self.ready = self.receive()
        self.fps, self.cpu_ms = [], []

    def ask(self, request: str) -> dict:
        self.proc.stdin.write(request + "\n")
        self.proc.stdin.flush()
        return self.receive()

    def receive(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"bench_render: the {self.name} worker died (exit {self.proc.wait()}); "
                             "see its error above")
        return json.loads(line)

    def run(self, frames: int) -> None:
        r = self.ask(f"frames {max(3, round(frames * self.share))}")
        self.fps.append(r["n"] / r["wall"])
        self.cpu_ms.append(1000 * r["cpu"] / r["n"])

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.write("quit\n")
            self.proc.stdin.flush()
            self.proc.wait(timeout=60)


@contextlib.contextmanager
def interleaved(specs: dict, repeats: int, frames: int):
    """Workers made from `specs` (label -> Worker keyword arguments), each run for `frames` frames in turn,
    `repeats` times (interleaved, so the shared machine's load swings hit them alike); yields them still
    open (for more requests) and closes them after."""
    workers = {}
    try:
        for label, kwargs in specs.items():
            workers[label] = Worker(**kwargs)
        for _ in range(repeats):
            for w in workers.values():
                w.run(frames)
        yield workers
    finally:
        for w in workers.values():
            w.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frames", type=int, default=180, help="frames per repeat for ours (one clip)")
    ap.add_argument("--rss-frames", type=int, default=2000)
    ap.add_argument("--bodies-only", action="store_true", help="only the skinned body against the capsule body")
    args = ap.parse_args()

    bodies(args)
    if args.bodies_only:
        return 0
    with interleaved({name: {"name": name} for name in WORKERS}, args.repeats, args.frames) as workers:
        memory = workers["ours"].ask(f"rss {args.rss_frames}")
    report(workers, memory, args)
    return 0


def bodies(args) -> None:
    """The skinned body (a synthetic character of SKIN_TRIANGLES on the take's bones) against the capsule
    body on the same take, scenes/mocap-walk.toml, interleaved repeats: median CPU per frame and its ratio."""
    specs = {label: {"name": "ours", "scene": TAKE_SCENE, "label": label, "body": body}
             for label, body in (("capsule", "scene"), ("skinned", "skinned"))}
    with interleaved(specs, args.repeats, args.frames) as workers:
        pass
    cpu = {n: statistics.median(w.cpu_ms) for n, w in workers.items()}
    print(f"bodies: {TAKE_SCENE.relative_to(ROOT)}, 480x360 + face close-up + gaze overlay, demo genome, "
          f"median of {args.repeats} interleaved repeats of {args.frames} frames")
    for n, w in workers.items():
        print(f"  {n:<8} {w.ready['triangles']:>6} triangles  {statistics.median(w.fps):6.1f} fps  {cpu[n]:6.1f} CPU ms/f "
              f"(min..max {min(w.cpu_ms):.1f}..{max(w.cpu_ms):.1f})")
    ratio = cpu["skinned"] / cpu["capsule"]
    print(f"  skinned / capsule: {ratio:.2f}x CPU per frame  [{'ok' if ratio <= GOAL_SKINNED else 'MISSED'}] "
          f"goal <= {GOAL_SKINNED}x\n")


def report(workers: dict, memory: dict, args) -> None:
    from importlib.metadata import version
    med = {n: statistics.median(w.fps) for n, w in workers.items()}
    cpu = {n: statistics.median(w.cpu_ms) for n, w in workers.items()}
    gl = workers["ours"].ready["gl"]
    print(f"gazeiga render benchmark: {SCENE.relative_to(ROOT)}, 480x360 + face close-up + gaze overlay, demo genome; "
          f"pyrender2 {version('pyrender2')}, PyOpenGL {version('PyOpenGL')}")
    print(f"GL: {gl.get('renderer')} / {gl.get('version')}; {os.cpu_count()} CPUs; "
          f"median of {args.repeats} interleaved repeats\n")
    print(f"{'pipeline':<56}{'backend':<8}{'frames':>7}{'fps':>9}{'min..max':>15}{'CPU ms/f':>10}")
    for n, w in workers.items():
        per = max(3, round(args.frames * w.share))
        spread = f"{min(w.fps):.1f}..{max(w.fps):.1f}"
        print(f"{LABELS[n]:<56}{w.gl:<8}{per:>7}{med[n]:>9.1f}{spread:>15}{cpu[n]:>10.1f}")
    print()
    ratio = {n: cpu[n] / cpu["ours"] for n in workers}
    print(f"ours / stock (PyOpenGL {version('PyOpenGL')}): {med['ours'] / med['stock']:.1f}x fps, "
          f"{ratio['stock']:.1f}x less CPU per frame")
    for n, part in PARTS.items():
        print(f"ours / {n + ':':<9} {med['ours'] / med[n]:.2f}x fps, {ratio[n]:.2f}x less CPU per frame ({part})")
    print(f"ours / egl:       {med['ours'] / med['egl']:.2f}x fps")
    growth = memory["after"] - memory["before"]
    print(f"memory (ours, osmesa): RSS {memory['before']:.0f} MB -> {memory['after']:.0f} MB over "
          f"{args.rss_frames} frames (growth {growth:+.1f} MB; every 500: {memory['samples']}), "
          f"peak RSS (VmHWM) {memory['peak']:.0f} MB")
    print()
    goals = [(f"ours uses <= 1/{GOAL_STOCK:.0f} of stock's CPU per frame", ratio["stock"] >= GOAL_STOCK)]
    goals += [(f"{part} pays: >= {GOAL_PART}x less CPU per frame with it", ratio[n] >= GOAL_PART)
              for n, part in PARTS.items()]
    goals.append((f"RSS growth < {GOAL_RSS_MB:.0f} MB over {args.rss_frames} frames", growth < GOAL_RSS_MB))
    for text, ok in goals:
        print(f"  [{'ok' if ok else 'MISSED'}] {text}")


if __name__ == "__main__":
    if len(sys.argv) == 6 and sys.argv[1] == "--worker":
        worker(*sys.argv[2:])
    else:
        sys.exit(main())
