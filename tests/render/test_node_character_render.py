"""A character inside the set ([character] node = "Hero"), rendered for real (OSMesa, small frames): he is
drawn once, as the character (skinned and gazed), and the set draws nothing of him."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from gazeiga.anim.placed import place
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render import clip as render
from gazeiga.render.bodies import Body, BodyPose

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import synthetic_gltf as sg  # noqa: E402
from test_set_render import SMALL, project  # noqa: E402

CHEST = np.array([[1.0, 1.2, 0.0]])      # his chest in the set's world (sg.KERB_AT, sg.HERO_AT)


class NoBody(Body):
    """Draws nothing for the character: what is left on screen is the set's."""

    head_radius_m = 0.12

    def pose(self, motion, world) -> BodyPose:
        t = len(motion.times)
        return BodyPose(np.zeros((t, 0, 4, 4)), np.zeros((t, 0, 4)), np.zeros((t, 4)), np.zeros((t, 4)), lambda k: [])


def skin(frame: np.ndarray) -> np.ndarray:
    """Pixels of his skin material (0.8, 0.6, 0.5) lit: red over green over blue, unlike the grey ground, the
    red car and the blue door."""
    r, g, b = (frame[..., k].astype(int) for k in range(3))
    return (r > 90) & (r - g > 12) & (g - b > 3) & (r < 1.6 * g)


def at_his_place(frames: np.ndarray) -> int:
    (u, v), = project(CHEST).round().astype(int)
    return int(skin(frames[:, max(v - 12, 0):v + 12, max(u - 8, 0):u + 8]).sum())


def test_he_is_drawn_once_as_the_character_and_not_by_the_set(tmp_path):
    sg.write_set(tmp_path / "set.glb", hero=True)
    (tmp_path / "shot.toml").write_text(sg.SET_SCENE.split("[character]")[0] + '[character]\nnode = "Hero"\n'
                                        + sg.CAR_TARGET)
    scene = place(load_scene(tmp_path / "shot.toml"))
    motion = scene.base_motion(SMALL.fps)
    his = np.stack(list(render.ClipRenderer(scene, SMALL).render_frames(motion)))
    set_alone = np.stack(list(render.ClipRenderer(scene, SMALL, body=NoBody()).render_frames(motion)))
    print("skin pixels at his place: scene", at_his_place(his), "the set alone", at_his_place(set_alone))
    assert at_his_place(his) > 40 * len(motion.times)
    assert at_his_place(set_alone) == 0
