"""A scene with a glTF character draws its own skinned mesh (not capsules): its hat's colour shows where
the hat is, and the gaze turns what is drawn."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.settings import RenderSettings
from gazeiga.render.skinned import SkinnedBody, scene_body

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "formats"))
from synthetic_gltf import write_glb  # noqa: E402
from test_gltf_export import genome, scene_file  # noqa: E402


def test_the_scene_draws_the_characters_own_mesh(tmp_path):
    write_glb(tmp_path / "hero.glb")
    scene = place(load_scene(scene_file(tmp_path, extra='clip = "Idle"\neyes = "add"')))
    body = scene_body(scene)
    assert isinstance(body, SkinnedBody) and body.face is not None        # its mesh, and gazeiga's eyeballs
    settings = RenderSettings(width=96, height=72, fps=10)
    result = animate(scene, genome(scene), settings.fps)
    k = [0, 15]
    frames = list(ClipRenderer(scene, settings).render_frames(result.motion.frames(k)))
    hat = [np.all(np.abs(f.astype(int) - (26, 51, 178)) < 40, axis=2) for f in frames]
    assert all(h.sum() > 5 for h in hat)              # the hat (a rigid part on the head) is drawn
    assert not np.array_equal(frames[0], frames[1])    # the gaze (and the clip) move it
