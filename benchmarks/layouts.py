"""Scenes over layouts we did not choose (issue 35's measure): his base motion (the procedural walk, a
take) and 2-4 targets placed at random around his path, seeded; and the genomes generation 0 draws
for each (`gazeiga.ga.evolution.generation_zero`: every target alike).

`layout_scenes(n, seed, folder, takes)` writes n scene files (round robin over the procedural walk and
the takes) and returns their paths. Where a target goes, relative to where he is and faces at a random
moment of his path: ahead, beside (left or right), behind, or moving across ahead of him; standing or
(a person) walking slowly. Every layout is one a user would write: nothing is placed for the camera.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gazeiga.anim.placed import place
from gazeiga.formats.bvh_reader import load_bvh, take_of
from gazeiga.formats.scene_toml import load_scene

PLACES = ("ahead", "left", "right", "behind", "across")
BODIES = {   # size (m), offset box (min, max) in the target's frame: as the bundled scenes give them
    "person": ([0.5, 1.7, 0.3], [-0.25, 0.9, -0.15], [0.25, 1.75, 0.15]),
    "box": ([0.8, 1.3, 0.1], [-0.4, 0.9, 0.0], [0.4, 1.3, 0.0]),
    "marker": ([0.35, 2.2, 0.35], [-0.3, 0.0, -0.3], [0.3, 2.2, 0.3]),
    "car": ([1.8, 1.45, 4.2], [-0.9, 0.0, -2.1], [0.9, 1.45, 2.1]),
}
CLEAR_M = 1.2          # a standing target is at least this far from his path (he does not walk into it)
COLOURS = ([0.2, 0.3, 0.9], [0.8, 0.2, 0.8], [0.9, 0.8, 0.1], [0.1, 0.8, 0.8])


def _walk_character(rng) -> tuple[str, float]:
    """The procedural man's [character] and path: 5 s, about 1.3 m/s, a turn of up to 45 degrees halfway."""
    turn = float(rng.uniform(-45.0, 45.0))
    mid = np.array([0.0, 0.0, 3.2])
    a = np.radians(turn)
    end = mid + 3.2 * np.array([np.sin(a), 0.0, np.cos(a)])
    text = ('[camera]\nmode = "auto"\nyfov_deg = 52.0\n\n[character]\nheight_m = 1.75\n'
            'limits_deg = { eye = 45.0, head = 75.0, chest = 40.0 }\n'
            '[[character.path]]\nt = 0.0\nposition = [0.0, 0.0, 0.0]\nheading_deg = 0.0\n'
            f'[[character.path]]\nt = 2.5\nposition = [{mid[0]:.2f}, 0.0, {mid[2]:.2f}]\n'
            f'[[character.path]]\nt = 5.0\nposition = [{end[0]:.2f}, 0.0, {end[2]:.2f}]\n')
    return text, 5.0


def _take_character(take: Path) -> tuple[str, float]:
    duration = min(6.0, float(np.floor(take_of(load_bvh(take)).duration_s * 10) / 10))
    text = (f'[character]\nmotion = "{take}"\nposition = [0.0, 0.0, 0.0]\nheading_deg = 0.0\n'
            'limits_deg = { eye = 45.0, head = 75.0, chest = 40.0 }\n')
    return text, duration


def _path_of(character: str, duration: float, folder: Path):
    """(times, positions (T, 3), headings rad (T,)) of his ground path (a scene with one far target)."""
    probe = folder / "probe.toml"
    probe.write_text(f'name = "probe"\nduration_s = {duration}\n{character}\n' + _target_text(
        "probe", "marker", [0.0, 0.0, 50.0], 0.0, None, 0))
    ground = place(load_scene(probe)).motion_source.ground
    times = np.linspace(0.0, duration, 21)
    return times, ground.position(times), np.radians(ground.heading_deg(times))


def _target_text(name, body, start, heading_deg, end, k) -> str:
    size, lo, hi = BODIES[body]
    out = (f'\n[[target]]\nname = "{name}"\nbody = "{body}"\nsize = {size}\ncolor = {COLOURS[k % 4]}\n'
           f'offset_min = {lo}\noffset_max = {hi}\n[[target.path]]\nt = 0.0\n'
           f'position = [{start[0]:.2f}, 0.0, {start[2]:.2f}]\nheading_deg = {heading_deg:.1f}\n')
    if end is not None:
        out += f'[[target.path]]\nt = {end[0]:g}\nposition = [{end[1][0]:.2f}, 0.0, {end[1][2]:.2f}]\n'
    return out


def _targets(rng, path, duration: float) -> str:
    """2-4 targets' [[target]] blocks, each placed (PLACES) about where he is at a random moment."""
    times, positions, headings = path
    out = []
    for k in range(int(rng.integers(2, 5))):
        i = int(rng.integers(len(times)))
        h = headings[i]
        forward, left = np.array([np.sin(h), 0.0, np.cos(h)]), np.array([np.cos(h), 0.0, -np.sin(h)])
        place = PLACES[int(rng.integers(len(PLACES)))]
        along, aside = {"ahead": (rng.uniform(2.0, 6.0), rng.uniform(-1.5, 1.5)),
                        "left": (rng.uniform(-1.0, 2.5), rng.uniform(1.5, 3.5)),
                        "right": (rng.uniform(-1.0, 2.5), -rng.uniform(1.5, 3.5)),
                        "behind": (-rng.uniform(2.0, 4.0), rng.uniform(-2.0, 2.0)),
                        "across": (rng.uniform(4.0, 8.0), 0.0)}[place]
        at = positions[i] + along * forward + aside * left
        near = np.linalg.norm((positions - at) * [1.0, 0.0, 1.0], axis=1).min()
        if place != "across" and near < CLEAR_M:     # not in his way: push it aside, off his path
            at = at + (CLEAR_M - near + 0.1) * left * (1.0 if aside >= 0 else -1.0)
        if place == "across":               # a car or a person crossing ahead of him, one side to the other
            body = "car" if rng.random() < 0.5 else "person"
            sign = 1.0 if rng.random() < 0.5 else -1.0
            speed = 3.0 if body == "car" else 1.2
            start = at - sign * left * speed * duration / 2
            end = (duration, at + sign * left * speed * duration / 2)
            heading = float(np.degrees(np.arctan2(*(sign * left)[[0, 2]])))
        else:
            body = ("person", "box", "marker")[int(rng.integers(3))]
            moving = body == "person" and rng.random() < 0.3       # a person strolling past
            start, end = at, ((duration, at + 0.8 * duration * forward) if moving else None)
            heading = float(np.degrees(h)) + (0.0 if moving else 180.0)    # facing him, or walking his way
        out.append(_target_text(f"{place}{k}", body, start, heading, end, k))
    return "".join(out)


def motions(takes) -> list:
    """The base motions a layout is drawn over: None (the procedural walk) and each take's path."""
    return [None, *takes]


def layout_scenes(n: int, seed: int, folder: Path, takes) -> list:
    """n scene files in folder (layout-000.toml, ...) over the motions round robin, seeded."""
    folder = Path(folder)
    bases = motions(takes)
    characters = {}
    paths = []
    for i in range(n):
        rng = np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=(i,)))
        base = bases[i % len(bases)]
        if base is None:
            character, duration = _walk_character(rng)
            path = _path_of(character, duration, folder)
        else:
            if base not in characters:
                character, duration = _take_character(base)
                characters[base] = (character, duration, _path_of(character, duration, folder))
            character, duration, path = characters[base]
        label = "walk" if base is None else Path(base).stem
        text = f'name = "layout-{i:03d}-{label}"\nduration_s = {duration}\n{character}' + _targets(rng, path, duration)
        out = folder / f"layout-{i:03d}.toml"
        out.write_text(text)
        paths.append(out)
    return paths


def head_led(genome):
    """The genome's shifts with a head-led gaze (head blend 1: he turns his head onto the target)."""
    from gazeiga.anim.genome import Genome

    return Genome(genome.shifts, (1.0, 1.0, 0.2), (0.0, 0.0, 15.0), (35.0, 75.0, 30.0))


def aside_deg(scene, gaze, genome) -> float:
    """The median angle (deg) over the keep phases between his base head's horizontal forward and the
    horizontal line from his head to the gaze point: how far aside he looks."""
    base = gaze.base
    head = base.gaze_rig.look_frames(base.world(), "head")
    times = np.asarray(gaze.times, float)
    keep = np.zeros(len(times), bool)
    for s in genome.shifts:
        keep |= (times >= s.t_in) & (times <= s.t_out)
    if not keep.any():
        return float("nan")
    flat = np.array([1.0, 0.0, 1.0])
    forward, to = head[keep, :3, 2] * flat, (gaze.gaze_point[keep] - head[keep, :3, 3]) * flat
    cos = (forward * to).sum(axis=1) / np.maximum(np.linalg.norm(forward, axis=1) * np.linalg.norm(to, axis=1), 1e-9)
    return float(np.median(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))))


def cases(paths, genomes: int, seed: int):
    """Yield (path, scene, genome) for each layout and each of the first `genomes` individuals that
    generation 0 draws for it (seed + its index): every target alike, one gaze shift."""
    from gazeiga.ga.evolution import generation_zero
    from gazeiga.ga.space import GenomeSpace

    for i, path in enumerate(paths):
        scene = place(load_scene(path))
        space = GenomeSpace.from_scene(scene)
        for ind in generation_zero(space, max(genomes, space.n_targets), seed + i)[:genomes]:
            yield path, scene, space.decode(ind.targets, np.array(ind.u))


def measure_case(scene, genome, settings) -> dict:
    """One case's figures: the gazed target in the main view and clear of the close-up, both eyes in
    the close-up (its genome, and head-led), over the keep phase; him in view and his size, all frames."""
    from gazeiga.anim.gaze import animate
    from gazeiga.render.stills import framing, keep_framing

    gaze = animate(scene, genome, settings.fps)
    led_genome = head_led(genome)
    led = animate(scene, led_genome, settings.fps, base=gaze.base)
    kept, kept_led = keep_framing(scene, settings, gaze, genome), keep_framing(scene, settings, led, led_genome)
    whole = framing(scene, settings, settings.fps)
    return {"frames": kept["frames"], "target": kept["target"], "eyes": kept["eyes"], "eyes_led": kept_led["eyes"],
            "aside": aside_deg(scene, led, led_genome), "him": whole["him"], "size": whole["size"]}


def summary(rows: list) -> dict:
    """The issue's figures over the cases (rows of `measure_case`): medians and the 10th percentile."""
    kept = [r for r in rows if r["frames"] > 0]
    target = np.array([r["target"] for r in kept])
    led = np.array([r["eyes_led"] for r in kept if r["aside"] <= 75.0])
    return {"cases": len(rows), "with_keep": len(kept), "target_median": float(np.median(target)),
            "target_p10": float(np.percentile(target, 10)), "eyes_median": float(np.nanmedian([r["eyes"] for r in kept])),
            "eyes_led_cases": len(led), "eyes_led_median": float(np.nanmedian(led)) if len(led) else float("nan"),
            "eyes_led_p10": float(np.nanpercentile(led, 10)) if len(led) else float("nan"),
            "him_median": float(np.median([r["him"] for r in rows])), "him_min": float(min(r["him"] for r in rows)),
            "size_median": float(np.median([r["size"] for r in rows])),
            "size_p10": float(np.percentile([r["size"] for r in rows], 10))}
