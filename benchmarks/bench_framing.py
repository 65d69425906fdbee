"""The framing measured in pixels (issue 27's Measure), on every scene we ship (scenes/*.toml).

    .venv/bin/python benchmarks/bench_framing.py [--fps 2] [--size 320x240] [scenes/crossing.toml ...]

Each scene is rendered with colour-coded materials: his shirt pure red, his irises pure green, each
target's colour a distinct pure primary/secondary (a mesh character: his whole mesh red). Lambert
shading scales a colour's channels alike, so a zero channel stays zero and a pixel's code is read back
from which channels are on. Rendered at 320x240, `--fps` frames a second, without the close-up (the
main view) and with it, once with no gaze and once with a head-led gaze (a shift to each target in turn,
head blend 1). Printed per scene and gaze, beside the issue's goals:

  him     share of frames his shirt shows in the main view (>= 95%) and its median px (>= ~500)
  target  share of frames each target shows in the main view (>= 90%)
  hides   the share of his shirt and of each target's pixels under the close-up's rectangle (median
          over the frames it shows; <= 25%); "0 (beside)" for closeup = "beside", which hides nothing
  eyes    share of frames his irises show in the close-up (>= 90%; n/a: a mesh with painted-on eyes)

The main view is measured as it is composed: for a corner close-up the frame without the close-up
(what the close-up then hides is `hides`); for closeup = "beside" the frame's left part, left of the
strip and its border, from the frames with the close-up (the main view is narrower, with the same
vertical field of view: it sees less across than the full-width frame). `--closeup beside` (or a
corner, or off) measures the scenes with that close-up instead of their own.

"Shows": at least MIN_PX pixels of its code.

    .venv/bin/python benchmarks/bench_framing.py --layouts 50 [--genomes 4] [--seed 35] [--take T.bvh] [--check]

measures layouts we did not choose instead (issue 35, `benchmarks/layouts.py`): N seeded scenes over the
procedural walk, mocap-walk's take and tests/data/takes (and any --take), 2-4 targets around his path,
and for each the first --genomes genomes of generation 0. By projection, at 10 fps: the gazed target's
middle in the main view and clear of the close-up's rectangle in the keep phase (t_in to t_out); both
irises facing the close-up's camera (`gazeiga.render.stills.eyes_seen`), as drawn and head-led (head
blend 1) where he looks at most 75 degrees aside; him (head and chest) in view and his height share, all
frames. `--check` renders layout 0's first case (coded, head-led) and sets the projection's figures
beside the pixels'.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gazeiga.anim.camera import SOLVE_HZ, auto_poses  # noqa: E402
from gazeiga.anim.gaze import animate  # noqa: E402
from gazeiga.anim.genome import Genome, Shift  # noqa: E402
from gazeiga.anim.placed import place  # noqa: E402
from gazeiga.anim.scene import CLOSEUP_CORNERS, MeshCharacter  # noqa: E402
from gazeiga.formats.bvh_reader import load_bvh, take_of  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402
from gazeiga.render.clip import ClipRenderer  # noqa: E402
from gazeiga.render.graph import closeup_corner  # noqa: E402
from gazeiga.render.settings import RenderSettings  # noqa: E402
from gazeiga.render.skinned import scene_body  # noqa: E402

SHIRT, IRIS = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
TARGET_CODES = ((0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (1.0, 1.0, 0.0), (0.0, 1.0, 1.0))
MIN_PX = 4                    # a code shows in a frame with at least this many pixels
GOALS = {"him": 0.95, "shirt_px": 500, "target": 0.90, "hides": 0.25, "eyes": 0.90}


def coded_scene(scene):
    """The scene with his shirt, irises and each target in their codes (a copy; no digest, so no cache
    entry of the real scene is reused)."""
    if len(scene.targets) > len(TARGET_CODES):
        raise SystemExit(f"{scene.source}: more than {len(TARGET_CODES)} targets; add codes to TARGET_CODES")
    character = dataclasses.replace(scene.character, colors={**scene.character.colors, "shirt": SHIRT, "iris": IRIS})
    targets = tuple(dataclasses.replace(t, color=np.array(code)) for t, code in zip(scene.targets, TARGET_CODES))
    return scene.replaced(character=character, targets=targets, digest="")


def coded_body(scene):
    """The scene's body; a mesh character's own meshes (lod "all") recoloured to the shirt's code."""
    body = scene_body(scene)
    if isinstance(scene.character, MeshCharacter):
        body.meshes = tuple(dataclasses.replace(m, part=(*m.part[:2], np.tile(SHIRT, (len(m.part[0]), 1)), m.part[3]))
                            if m.lod == "all" else m for m in body.meshes)
    return body


def code_masks(frames: np.ndarray, codes) -> np.ndarray:
    """(C, T, H, W) bool: which pixels of frames (T, H, W, 3) uint8 carry each code (3,) in [0, 1]."""
    f = frames.astype(np.int32)
    top = f.max(axis=-1)
    lit = top >= 40
    on, off = f >= 0.6 * top[..., None], f <= 0.08 * top[..., None]
    out = []
    for code in codes:
        want = np.array(code) > 0.5
        out.append(lit & np.all(np.where(want, on, off), axis=-1))
    return np.stack(out)


def head_led(scene) -> Genome:
    """One shift to each target in turn over the clip (at most four), head-led (head blend 1)."""
    names = [t.name for t in scene.targets][:4]
    span = scene.duration_s / len(names)
    shifts = tuple(Shift(name, (0.0, 0.0, 0.0), i * span + 0.05 * span, i * span + 0.25 * span,
                         i * span + 0.75 * span, i * span + 0.95 * span) for i, name in enumerate(names))
    return Genome(shifts, (1.0, 1.0, 0.2), (0.0, 0.0, 15.0), (35.0, 75.0, 30.0))


def measure(scene, size: tuple, fps: float, gaze: str) -> dict:
    """The figures of one scene and gaze ("none" | "head-led")."""
    coded = coded_scene(scene)
    motion = coded.base_motion(fps) if gaze == "none" else animate(coded, head_led(coded), fps).motion
    body = coded_body(coded)
    plain = RenderSettings(width=size[0], height=size[1], fps=fps, inset=False)
    inset = dataclasses.replace(plain, inset=True)
    codes = (SHIRT, IRIS, *TARGET_CODES[:len(scene.targets)])
    has_closeup = coded.camera.closeup != "off"
    beside = coded.camera.closeup == "beside"
    closeup = (code_masks(np.stack(list(ClipRenderer(coded, inset, body=body).render_frames(motion))), codes)
               if has_closeup else None)
    corner = closeup_corner(coded, inset)
    left, top, w, h = inset.inset_rect(corner, coded.camera.closeup_size)
    main_px = inset.main_rect(corner, coded.camera.closeup_size)[2] if has_closeup else size[0]
    if beside:              # the main view as composed: left of the strip and of the border drawn along it
        main = closeup[..., :main_px - inset.border_px()]
    else:
        main = code_masks(np.stack(list(ClipRenderer(coded, plain, body=body).render_frames(motion))), codes)
    in_rect = np.zeros(size[::-1], bool)
    in_rect[top:top + h, left:left + w] = True
    px = main.sum(axis=(2, 3))                                   # (C, T)
    under = None if beside else (main & in_rect).sum(axis=(2, 3))

    def hides(c):
        if beside:                  # the strip is beside the main view, over nothing of it
            return 0.0
        shown = px[c] >= MIN_PX
        return float(np.median(under[c][shown] / px[c][shown])) if has_closeup and shown.any() else float("nan")

    painted = getattr(coded.motion_source, "eyes", None) == "none"   # a mesh whose eyes are painted on: no irises
    eyes = (float(((closeup[1] & in_rect).sum(axis=(1, 2)) >= MIN_PX).mean())
            if has_closeup and not painted else float("nan"))
    return {"frames": px.shape[1], "closeup": corner if has_closeup else "off", "main_px": main_px,
            "him": float((px[0] >= MIN_PX).mean()), "shirt_px": float(np.median(px[0])), "him_hidden": hides(0),
            "eyes": eyes, "targets": {t.name: (float((px[2 + i] >= MIN_PX).mean()), hides(2 + i))
                                       for i, t in enumerate(scene.targets)}}


def _pct(x: float, goal: float, low_is_good: bool = False) -> str:
    if x != x:
        return "n/a"
    ok = x <= goal if low_is_good else x >= goal
    return f"{x:.0%}" + ("" if ok else " ✗")


def rows(name: str, camera: str, gaze: str, m: dict) -> str:
    g = GOALS
    beside = m["closeup"] == "beside"

    def hidden(x: float) -> str:
        return "0 (beside)" if beside else _pct(x, g["hides"], True)

    targets = "; ".join(f"{t} {_pct(shown, g['target'])} / hides {hidden(hid)}" for t, (shown, hid) in m["targets"].items())
    main = f", main view {m['main_px']} px wide" if beside else ""
    return (f"| {name} ({camera}, close-up {m['closeup']}{main}) | {gaze} | {m['frames']} | {_pct(m['him'], g['him'])} | "
            f"{m['shirt_px']:.0f}{'' if m['shirt_px'] >= g['shirt_px'] else ' ✗'} | "
            f"{hidden(m['him_hidden'])} | {targets} | {_pct(m['eyes'], g['eyes'])} |")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", type=Path, help="scene files (default: scenes/*.toml)")
    parser.add_argument("--fps", type=float, default=2.0, help="frames a second sampled (default 2)")
    parser.add_argument("--size", default="320x240", help="frame size WxH (default 320x240)")
    parser.add_argument("--closeup", choices=CLOSEUP_CORNERS, help="measure the scenes with this close-up instead of their own")
    parser.add_argument("--takes", action="store_true",
                        help="also takes of other conventions under the bundled mocap scene's targets (`take_scenes`)")
    parser.add_argument("--layouts", type=int, metavar="N",
                        help="instead: N seeded layouts of 2-4 targets around his path (benchmarks/layouts.py)")
    parser.add_argument("--genomes", type=int, default=4, help="generation-0 genomes a layout (default 4)")
    parser.add_argument("--seed", type=int, default=35, help="the layouts' and genomes' seed (default 35)")
    parser.add_argument("--take", type=Path, action="append", default=[], help="a take to lay out over too")
    parser.add_argument("--check", action="store_true", help="with --layouts: compare layout 0's figures with a render")
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))
    if args.layouts:
        return layouts_main(args, size)
    paths = args.scenes or sorted((ROOT / "scenes").glob("*.toml"))
    folder = tempfile.TemporaryDirectory()
    if args.takes:
        paths = [*paths, *take_scenes(Path(folder.name))]
    print(f"framing in pixels at {size[0]}x{size[1]}, {args.fps:g} fps; goals: him >= {GOALS['him']:.0%} of frames, "
          f"shirt >= ~{GOALS['shirt_px']} px, every target >= {GOALS['target']:.0%}, the close-up hides "
          f"<= {GOALS['hides']:.0%} (median), eyes in the close-up >= {GOALS['eyes']:.0%}; ✗: goal not met")
    print("| scene (camera) | gaze | frames | him shows | shirt px (median) | close-up hides of him | "
          "each target: shows / close-up hides | eyes in close-up |")
    print("| --- | --- | ---: | ---: | ---: | ---: | --- | ---: |")
    solved = []
    for path in paths:
        scene = place(load_scene(path))
        if args.closeup:
            scene = scene.replaced(camera=dataclasses.replace(scene.camera, closeup=args.closeup))
        if scene.camera.mode == "auto":
            solved.append((path.stem, scene.duration_s, solve_cpu_s(scene)))
        for gaze in ("none", "head-led"):
            print(rows(path.stem, scene.camera.mode, gaze, measure(scene, size, args.fps, gaze)), flush=True)
    for name, duration, cpu in solved:
        print(f"{name}: the auto camera composed its {duration:g} s in {cpu:.2f} s CPU (median of 3)")


LAYOUT_TAKES = (ROOT / "scenes" / "motions" / "cmu-131_01-walk.bvh",
                *sorted((ROOT / "tests" / "data" / "takes").glob("*.bvh")))


def layouts_main(args, size: tuple) -> None:
    """The layouts' table (issue 35): per base motion and over all cases, at `size`, 10 fps."""
    from benchmarks import layouts

    folder = tempfile.TemporaryDirectory()
    takes = [*LAYOUT_TAKES, *args.take]
    paths = layouts.layout_scenes(args.layouts, args.seed, Path(folder.name), takes)
    settings = RenderSettings(width=size[0], height=size[1], fps=10.0, inset=True)
    rows, start = {}, time.time()
    for path, scene, genome in layouts.cases(paths, args.genomes, args.seed):
        motion = scene.name.split("-", 2)[2]
        rows.setdefault(motion, []).append(layouts.measure_case(scene, genome, settings))
    print(f"layouts: {args.layouts} x {args.genomes} generation-0 genomes (seed {args.seed}), {size[0]}x{size[1]}, "
          f"10 fps, {time.time() - start:.0f} s wall")
    print("| motion | cases (with a keep phase) | gazed target in view, clear of the close-up: median / 10th pct | "
          "both eyes in the close-up: gen 0 / head-led <= 75 deg aside (cases): median / 10th pct | "
          "him in view: median / least | his height share: median / 10th pct |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for motion, r in [*rows.items(), ("all", [x for v in rows.values() for x in v])]:
        f = layouts.summary(r)
        print(f"| {motion} | {f['cases']} ({f['with_keep']}) | {f['target_median']:.0%} / {f['target_p10']:.0%} | "
              f"{f['eyes_median']:.0%} / {f['eyes_led_median']:.0%} ({f['eyes_led_cases']}): p10 {f['eyes_led_p10']:.0%} | "
              f"{f['him_median']:.0%} / {f['him_min']:.0%} | {f['size_median']:.0%} / {f['size_p10']:.0%} |", flush=True)
    if args.check:
        check_layout(paths[0], args, size)


def check_layout(path: Path, args, size: tuple) -> None:
    """Layout 0's first case, rendered coded at `size`: the geometric figures beside the pixels' (the
    gazed target shows in the main view outside the close-up's rectangle; irises show in it)."""
    from benchmarks import layouts
    from gazeiga.render.stills import _in_main_view, eyes_seen

    _, scene, genome = next(layouts.cases([path], 1, args.seed))
    coded = coded_scene(scene)
    gaze = animate(coded, layouts.head_led(genome), 10.0)
    inset = RenderSettings(width=size[0], height=size[1], fps=10.0, inset=True)
    plain = dataclasses.replace(inset, inset=False)
    j = scene.target_names.index(genome.shifts[0].target)
    codes = (SHIRT, IRIS, TARGET_CODES[j])
    body = coded_body(coded)
    main = code_masks(np.stack(list(ClipRenderer(coded, plain, body=body).render_frames(gaze.motion))), codes)
    closeup = code_masks(np.stack(list(ClipRenderer(coded, inset, body=body).render_frames(gaze.motion))), codes)
    left, top, w, h = inset.inset_rect(closeup_corner(coded, inset), coded.camera.closeup_size)
    rect = np.zeros(size[::-1], bool)
    rect[top:top + h, left:left + w] = True
    shown_px = (main[2] & ~rect).sum(axis=(1, 2)) >= MIN_PX
    eyes_px = (closeup[1] & rect).sum(axis=(1, 2)) >= MIN_PX
    shown_geo = _in_main_view(coded, inset, gaze.times)[:, 4 + j]
    eyes_geo = eyes_seen(coded, gaze.motion)
    print(f"check {scene.name}, target {genome.shifts[0].target}, head-led, {len(gaze.times)} frames: "
          f"target shown: geometry {shown_geo.mean():.0%}, pixels {shown_px.mean():.0%}, agree {np.mean(shown_geo == shown_px):.0%}; "
          f"eyes: geometry {eyes_geo.mean():.0%}, pixels {eyes_px.mean():.0%}, agree {np.mean(eyes_geo == eyes_px):.0%}")


def solve_cpu_s(scene) -> float:
    """CPU seconds the auto camera takes to compose the scene's clip (median of 3; its base motion
    sampled once before, as a render has it)."""
    grid = np.linspace(0.0, scene.duration_s, max(2, int(round(scene.duration_s * SOLVE_HZ)) + 1))
    scene.sample(grid)
    spent = []
    for _ in range(3):
        start = time.process_time()
        auto_poses(scene, grid)
        spent.append(time.process_time() - start)
    return float(np.median(spent))


def take_scenes(folder: Path) -> list:
    """Scenes (written into folder) that frame takes of other conventions, each under
    scenes/mocap-walk.toml's targets and auto camera, its window cut to the take (the car stopped where
    it is then): tests/data/takes/*.bvh (a bent-over walk, CMU's MotionBuilder release, a DAZ-like
    rewrite in centimetres), the bundled walk rewritten with a static reference root at 120 fps
    (tests/static_root_bvh.py), and the office scene of tests/anim/test_camera.py over the bent-over walk."""
    from tests.anim.test_camera import BENT, OFFICE
    from tests.static_root_bvh import static_root_walk

    static = folder / "static-root-120fps.bvh"
    static.write_text(static_root_walk())
    walk = (ROOT / "scenes" / "mocap-walk.toml").read_text()
    out = []
    for take in [*sorted((ROOT / "tests" / "data" / "takes").glob("*.bvh")), static]:
        duration = min(6.0, np.floor(take_of(load_bvh(take)).duration_s * 10) / 10)
        text = walk.replace('motions/cmu-131_01-walk.bvh', str(take)).replace("duration_s = 6.0", f"duration_s = {duration}")
        text = _cut_paths(text, 6.0, duration)
        path = folder / f"mocap-targets-over-{take.stem}.toml"
        path.write_text(text)
        out.append(path)
    office = folder / "office-over-bent-walk.toml"
    office.write_text(OFFICE.format(take=BENT))
    return [*out, office]


def _cut_paths(text: str, end: float, cut: float) -> str:
    """The scene text with every two-point target path that ends at `end` s ending at `cut` s instead,
    where it is then (linearly between its points)."""
    pattern = re.compile(r"t = 0\.0\nposition = \[([^\]]*)\]((?:(?!\[\[target\]\]|\nt = ).)*?)\[\[target\.path\]\]\nt = "
                         + re.escape(f"{end}") + r"\nposition = \[([^\]]*)\]", re.S)

    def cut_here(m):
        start, stop = (np.array([float(v) for v in g.split(",")]) for g in (m.group(1), m.group(3)))
        at = start + (stop - start) * cut / end
        return (f"t = 0.0\nposition = [{m.group(1)}]{m.group(2)}[[target.path]]\nt = {cut}\n"
                f"position = [{', '.join(f'{v:.2f}' for v in at)}]")
    return pattern.sub(cut_here, text)


if __name__ == "__main__":
    main()
