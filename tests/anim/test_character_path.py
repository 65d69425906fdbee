"""A mesh character's own clip (a walk cycle in place) carried along the scene's [[character.path]], as
the procedural man is: where it stands and faces at every time, its gaze turning to a target from there,
the GLB export keeping its clip in place (and saying so), and the keys that cannot go with a path refused."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_gltf import sign_target, write_glb

from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.errors import SceneError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.registry import GLB_RESULT
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

SCENE = """name = "walker"
duration_s = 2.0
[camera]
mode = "auto"
[character]
mesh = "c.glb"
clip = "Idle"
{extra}
[[character.path]]
t = 0.0
position = [0.0, 0.0, 0.0]
heading_deg = 90.0
[[character.path]]
t = 2.0
position = [3.0, 0.0, 0.0]
""" + sign_target(1.6, (5.0, 0.0, 1.5))
GENOME = {"target": "sign", "offset": [0.0, 1.6, 0.0], "t_start": 0.2, "t_in": 0.6, "t_out": 1.6, "t_end": 1.9,
          "blend": {"eye": 1.0, "head": 1.0, "chest": 0.0}, "threshold": {"eye": 0.0, "head": 0.0, "chest": 15.0},
          "max": {"eye": 35.0, "head": 75.0, "chest": 30.0}}


def walker(tmp_path, extra="smoothing_s = 0.0"):
    write_glb(tmp_path / "c.glb")
    (tmp_path / "s.toml").write_text(SCENE.format(extra=extra))
    return place(load_scene(tmp_path / "s.toml"))


def test_the_clip_goes_along_the_path_facing_its_heading(tmp_path):
    scene = walker(tmp_path)
    times = np.array([0.0, 0.5, 1.0, 2.0])
    motion = scene.sample(times)
    world = motion.world()
    hips = world[:, motion.skeleton.names.index("Hips"), :3, 3]
    np.testing.assert_allclose(hips[:, [0, 2]], [[0.0, 0.0], [0.75, 0.0], [1.5, 0.0], [3.0, 0.0]], atol=1e-6)
    np.testing.assert_allclose(hips[:, 1], 0.95, atol=1e-6)             # the soles on the ground all along
    chest = motion.gaze_rig.look_frames(world, "chest")[:, :3, 2]
    np.testing.assert_allclose(chest, np.broadcast_to([1.0, 0.0, 0.0], (4, 3)), atol=1e-6)   # heading 90: +x
    assert scene.motion_source.ground.position([1.0])[0] == pytest.approx([1.5, 0.0, 0.0])


def test_its_head_turns_to_the_target_from_where_the_path_has_it(tmp_path):
    scene = walker(tmp_path)
    genome = genome_from_dict(GENOME, GenomeSpace.from_scene(scene))
    fps = 10
    gazed = animate(scene, genome, fps).motion
    world = gazed.world()
    k = [i for i, t in enumerate(gazed.times) if 0.7 <= t <= 1.5]          # the keep phase
    head = gazed.gaze_rig.look_frames(world, "head")[k]
    to_sign = np.array([5.0, 1.6, 1.5]) - head[:, :3, 3]
    to_sign /= np.linalg.norm(to_sign, axis=1, keepdims=True)
    misses = np.degrees(np.arccos(np.clip((head[:, :3, 2] * to_sign).sum(axis=1), -1, 1)))
    assert misses.max() < 2.0, misses


def test_the_glb_keeps_the_clip_in_place_and_says_so(tmp_path):
    scene = walker(tmp_path)
    genome = genome_from_dict(GENOME, GenomeSpace.from_scene(scene))
    raw, notes = GLB_RESULT.result(scene, genome, 10)
    assert raw[:4] == b"glTF" and any("keeps its clip in place" in n for n in notes)


@pytest.mark.parametrize("extra, key, said", [
    ('position = [1.0, 0.0, 0.0]', "position", "the [[character.path]] gives where it stands"),
    ('heading_deg = 30.0', "heading_deg", "the [[character.path]] gives where it stands"),
    ('height_m = 1.8', "height_m", "its height is the file's"),
])
def test_keys_that_cannot_go_with_a_path_are_refused_naming_their_line(tmp_path, extra, key, said):
    with pytest.raises(SceneError) as e:
        walker(tmp_path, extra)
    assert f"s.toml:8: character.{key}: " in str(e.value) and said in str(e.value)


def test_smoothing_without_a_path_is_refused(tmp_path):
    write_glb(tmp_path / "c.glb")
    text = SCENE.format(extra="smoothing_s = 0.3")
    text = text[:text.index("[[character.path]]")] + text[text.index("[[target]]"):]
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(SceneError, match=r"s.toml:8: character.smoothing_s: smooths a \[\[character.path\]\]"):
        place(load_scene(tmp_path / "s.toml"))


@pytest.mark.gl
def test_the_auto_camera_keeps_the_walker_in_frame_along_its_path(tmp_path):
    import json

    from click.testing import CliRunner

    from gazeiga.cli import cli

    walker(tmp_path)
    (tmp_path / "g.json").write_text(json.dumps(GENOME))
    done = CliRunner().invoke(cli, ["preview", "--scene", str(tmp_path / "s.toml"), "--genome", str(tmp_path / "g.json"),
                                    "--stills", "0.2,1.0,1.8", "-o", str(tmp_path / "f.png"), "--size", "96x72"])
    assert done.exit_code == 0, done.output
    assert "him in view 100% of frames" in done.output and "sign 100%" in done.output, done.output
