"""Eyes by expressions (eyes = "expressions"): a character without eye bones but with a VRM's look-at
expressions or ARKit eyeLook* shapes looks by morph weights that eq. 1's eye angles drive (VRM's range
maps for angle -> weight); the renderer applies the morph targets on the CPU before skinning, and the
GLB export's gaze clip carries a weights channel. Issue 34: such characters kept their eyes still."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.cli import cli
from gazeiga.errors import SceneError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.gltf_writer import ANIMATION_NAME
from gazeiga.formats.registry import GLB_RESULT
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.settings import RenderSettings

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_gltf import ARKIT_LOOKS, VRM_LOOKS, gaze_clip, sign_target, write_glb  # noqa: E402

SCENE = """name = "eyes"
duration_s = 3.0
[camera]
position = [0.0, 1.65, 0.8]
look_at = [0.0, 1.65, 0.0]
yfov_deg = 45.0
closeup = "off"
[character]
mesh = "c.glb"
{keys}
""" + sign_target(1.6, (1.93, 0.0, 2.3))
EYES_ONLY = {"target": "sign", "offset": [0.0, 1.6, 0.0], "t_start": 0.3, "t_in": 1.0, "t_out": 2.2, "t_end": 2.8,
             "blend": {"eye": 1.0, "head": 0.0, "chest": 0.0}, "threshold": {"eye": 0.0, "head": 30.0, "chest": 20.0},
             "max": {"eye": 35.0, "head": 75.0, "chest": 30.0}}


def scene_of(tmp_path, shapes: str, keys: str = ""):
    write_glb(tmp_path / "c.glb", eye_shapes=shapes, turned=shapes == "vrm0")
    (tmp_path / "s.toml").write_text(SCENE.format(keys=keys))
    return place(load_scene(tmp_path / "s.toml"))


def genome(scene, eye_blend: float = 1.0):
    return genome_from_dict({**EYES_ONLY, "blend": {**EYES_ONLY["blend"], "eye": eye_blend}},
                            GenomeSpace.from_scene(scene))


def exported_weights(raw: bytes) -> tuple:
    """(key times, (K, M) weights) of the gaze clip's one weights channel, read from the GLB here."""
    doc, _, keys, channels = gaze_clip(raw, ANIMATION_NAME)
    [(node, weights)] = [(n, out) for (n, path), out in channels.items() if path == "weights"]
    assert doc["nodes"][node]["name"] == "Irises"
    return keys, weights.reshape(len(keys), -1)


@pytest.mark.parametrize("shapes", ["vrm1", "vrm0", "arkit"])
def test_the_export_carries_the_eyes_as_morph_weights(tmp_path, shapes):
    scene = scene_of(tmp_path, shapes)
    assert scene.motion_source.eyes == "expressions"                # no eye bones: its expressions by default
    look = animate(scene, genome(scene), 10).angles_deg[:, 2:]       # eq. 1's (yaw, pitch) of each eye
    raw, notes = GLB_RESULT.result(scene, genome(scene), 10)
    keys, weights = exported_weights(raw)
    keep = (keys >= 1.2) & (keys <= 2.0)
    yaw = look[keep, :, 0]
    assert np.all(yaw > 20.0) and any("morph weights" in n for n in notes)    # his left, both eyes
    if shapes.startswith("vrm"):        # both eyes together, their mean; 90 deg in -> weight 1 (no range map given)
        names = list(VRM_LOOKS)
        np.testing.assert_allclose(weights[keep, names.index("lookLeft")], yaw.mean(axis=1) / 90.0, atol=0.01)
        assert np.all(weights[keep, names.index("lookRight")] == 0.0)
    else:                               # each eye its own: his left is the left eye's out, the right eye's in
        names = list(ARKIT_LOOKS)
        np.testing.assert_allclose(weights[keep, names.index("eyeLookOutLeft")], np.minimum(yaw[:, 0] / 30, 1), atol=0.01)
        np.testing.assert_allclose(weights[keep, names.index("eyeLookInRight")], np.minimum(yaw[:, 1] / 30, 1), atol=0.01)
        assert np.all(weights[keep, names.index("eyeLookInLeft")] == 0.0)
    assert np.all(weights[keys < 0.3] == 0.0)                       # before the shift: the base shape


@pytest.mark.parametrize("shapes", ["vrm1", "arkit"])
def test_an_eye_only_genome_moves_the_irises_as_drawn(tmp_path, shapes):
    scene = scene_of(tmp_path, shapes)
    settings = RenderSettings(width=160, height=120, fps=10)
    frames = []
    for blend in (1.0, 0.0):                                         # the eyes' gaze, and none
        motion = animate(scene, genome(scene, blend), settings.fps).motion
        frames.append(next(iter(ClipRenderer(scene, settings).render_frames(motion.frames([16])))))
    eyes = slice(52, 69)                          # the rows of the irises (1.635-1.665 m, the camera's height)
    blue = [f[eyes, :, 2].astype(int) - f[eyes, :, 0] > 60 for f in frames]     # blue irises on a skin-coloured face
    columns = [np.flatnonzero(b.any(axis=0)) for b in blue]
    assert blue[1].sum() > 20 and np.sum(blue[0] != blue[1]) > 10
    assert columns[0].mean() > columns[1].mean() + 1.0, columns      # to his left: the camera's right (+x)


def test_expressions_are_said_and_refused_without_shapes(tmp_path):
    write_glb(tmp_path / "c.glb", eye_shapes="vrm1")
    out = CliRunner().invoke(cli, ["character", str(tmp_path / "c.glb")])
    assert out.exit_code == 0 and ("eyes:      expressions; its VRM 1.0 look-at expressions (lookLeft, lookRight, "
                                   "lookUp, lookDown) as morph weights") in out.output, out.output
    with pytest.raises(SceneError, match=r's.toml:10: character.eyes: .*eyes = "expressions" but it has no VRM look-at'):
        scene_of(tmp_path, "", 'eyes = "expressions"')
