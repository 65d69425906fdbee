"""The body interface: the procedural man and the capsule body draw exactly what they drew before the
interface (frames rendered before it, kept as PNGs), and their per-frame bounds hold what they draw.

The golden frames are the main view only (no close-up), 96x72 at 10 fps, the demo genome's gaze, frames
GOLDEN_FRAMES side by side. After a deliberate change of what a scene looks like, write them anew with
`.venv/bin/python tests/render/test_bodies.py --regenerate` and look at them before committing."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim import geometry
from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.formats.genome_json import load_genome
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace
from gazeiga.render.bodies import CapsuleBody, ProceduralBody, body_for
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.settings import RenderSettings

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "tests" / "data" / "golden"
SCENES = ("crossing", "mocap-walk")
GOLDEN_FRAMES = (0, 25, 50)
SETTINGS = RenderSettings(width=96, height=72, fps=10, inset=False)


# the golden frames were drawn through each scene's camera of then (mocap-walk's follow camera: its file as it was)
SCENE_FILES = {"crossing": ROOT / "scenes" / "crossing.toml",
               "mocap-walk": ROOT / "tests" / "data" / "scenes" / "mocap-walk-follow.toml"}


def _gaze(name: str):
    scene = place(load_scene(SCENE_FILES[name]))
    return scene, animate(scene, load_genome(ROOT / "scenes" / "demo-genome.json", GenomeSpace.from_scene(scene)),
                          SETTINGS.fps)


def _strip(name: str) -> np.ndarray:
    """(72, 96 * len(GOLDEN_FRAMES), 3) uint8: the scene's golden frames side by side, rendered now."""
    scene, gaze = _gaze(name)
    frames = list(ClipRenderer(scene, SETTINGS).render_frames(gaze.motion, gaze))
    return np.concatenate([frames[k] for k in GOLDEN_FRAMES], axis=1)


@pytest.mark.gl
@pytest.mark.parametrize("name", SCENES)
def test_the_existing_bodies_draw_the_frames_they_drew_before_the_interface(name):
    from PIL import Image
    golden = np.asarray(Image.open(GOLDEN / f"{name}-96x72.png").convert("RGB"))
    now = _strip(name)
    assert now.shape == golden.shape
    differ = (now != golden).any(axis=-1)
    assert not differ.any(), f"{differ.sum()} pixels differ from {name}'s golden frames"


@pytest.mark.parametrize("name, kind", [("crossing", ProceduralBody), ("mocap-walk", CapsuleBody)])
def test_the_scene_picks_its_body_and_its_bounds_hold_every_vertex(name, kind):
    scene, gaze = _gaze(name)
    body = body_for(scene)
    assert type(body) is kind
    world = gaze.motion.world()
    pose = body.pose(gaze.motion, world)
    T, M = len(gaze.motion.times), len(body.meshes)
    assert pose.poses.shape == (T, M, 4, 4) and pose.spheres.shape == (T, M, 4) and pose.vertices(0) == []
    for m, mesh in enumerate(body.meshes):
        points = geometry.apply(pose.poses[:, m, None], mesh.part[0][None])                # (T, V, 3)
        inside = np.linalg.norm(points - pose.spheres[:, m, None, :3], axis=2) <= pose.spheres[:, m, None, 3] + 1e-9
        assert inside.all()
        assert (np.linalg.norm(points - pose.whole[:, None, :3], axis=2) <= pose.whole[:, None, 3] + 1e-9).all()
        if mesh.name == "head":       # the head sphere is fitted to the light head; the fine one's vertices,
            slack = 0.0 if mesh.lod == "main" else 0.02 * pose.head[0, 3]   # elsewhere on the skin, bulge <2 mm
            assert (np.linalg.norm(points - pose.head[:, None, :3], axis=2) <= pose.head[:, None, 3] + slack + 1e-9).all()
    assert {m.lod for m in body.meshes} == {"all", "main", "closeup"}


def regenerate() -> None:
    from PIL import Image
    GOLDEN.mkdir(parents=True, exist_ok=True)
    for name in SCENES:
        Image.fromarray(_strip(name)).save(GOLDEN / f"{name}-96x72.png")
        print(f"wrote {GOLDEN / f'{name}-96x72.png'}")


if __name__ == "__main__" and sys.argv[1:] == ["--regenerate"]:
    regenerate()
