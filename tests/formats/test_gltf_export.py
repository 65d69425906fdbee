"""A mesh character in a scene ([character] mesh, clip, eyes, ...) and its GLB export: the same character
plus one gaze clip in which only the mapped gaze joints differ from the base clip, and the head looks at
the target in the keep phase."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gazeiga.anim import geometry
from gazeiga.anim.base import motion_source
from gazeiga.cli import cli
from gazeiga.errors import SceneError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.gltf_reader import load_gltf
from gazeiga.formats.gltf_writer import ANIMATION_NAME
from gazeiga.formats.registry import GLB_RESULT
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_gltf import sign_target, write_glb, write_gltf  # noqa: E402

SCENE = """name = "hero"
duration_s = 3.0

[camera]
position = [2.0, 1.6, 4.0]
look_at = [0.0, 1.2, 0.0]
yfov_deg = 45.0

[character]
mesh = "{mesh}"
{extra}

""" + sign_target()

GENOME = {"target": "sign", "offset": [0.0, 1.4, 0.0], "t_start": 0.3, "t_in": 1.0, "t_out": 2.2, "t_end": 2.8,
          "blend": {"eye": 1.0, "head": 1.0, "chest": 0.3}, "threshold": {"eye": 0.0, "head": 0.0, "chest": 15.0},
          "max": {"eye": 35.0, "head": 75.0, "chest": 30.0}}


def scene_file(tmp_path, mesh="hero.glb", extra='clip = "Idle"\nheading_deg = 30.0'):
    path = tmp_path / "s.toml"
    path.write_text(SCENE.format(mesh=mesh, extra=extra))
    return path


def genome(scene):
    return genome_from_dict(GENOME, GenomeSpace.from_scene(scene))


def test_the_export_is_the_character_plus_one_gaze_clip(tmp_path):
    write_glb(tmp_path / "hero.glb")
    scene = load_scene(scene_file(tmp_path))
    raw, notes = GLB_RESULT.result(scene, genome(scene), 30)
    (tmp_path / "out.glb").write_bytes(raw)
    before, after = load_gltf(tmp_path / "hero.glb"), load_gltf(tmp_path / "out.glb")
    assert before.names == after.names and before.parents == after.parents
    assert [c.name for c in after.clips] == [c.name for c in before.clips] + [ANIMATION_NAME]
    for a, b in zip(before.clips[0].channels, after.clips[0].channels):
        assert a[:3] == b[:3] and np.array_equal(a[3], b[3]) and np.array_equal(a[4], b[4])
    for a, b in zip(before.mesh.skinned + before.mesh.rigid, after.mesh.skinned + after.mesh.rigid):
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.faces, b.faces)
    gaze = after.clips[-1]
    assert gaze.duration_s == pytest.approx(scene.duration_s - 1 / 30, abs=1e-5)
    source = motion_source(scene)
    times = scene.frame_times(30)
    base_t, base_q, _ = source.pose_arrays(times)
    t, q, _ = gaze.sample(times, before.rest())
    np.testing.assert_allclose(t, base_t, atol=1e-6)
    moved = np.flatnonzero(np.any(np.abs(np.abs(np.sum(q * base_q, axis=2)) - 1) > 1e-6, axis=0))
    mapped = {source.rig.index(r) for r in ("chest", "neck", "head") if r in source.rig.joints}
    assert set(moved) <= mapped and source.rig.index("head") in moved
    assert any("no eye bones" in n for n in notes)


def test_the_head_looks_at_the_target_in_the_keep_phase(tmp_path):
    write_glb(tmp_path / "hero.glb", odd_axes=True)
    scene = load_scene(scene_file(tmp_path))
    raw, _ = GLB_RESULT.result(scene, genome(scene), 30)
    (tmp_path / "out.glb").write_bytes(raw)
    after = load_gltf(tmp_path / "out.glb")
    source = motion_source(scene)
    times = np.array([1.2, 1.6, 2.0])
    trans, quats, _ = after.clips[-1].sample(times, after.rest())
    motion = source.sample(times)
    motion = motion.with_local(geometry.quaternion_matrix(
        np.concatenate([quats, np.tile([1.0, 0, 0, 0], (3, motion.local.shape[1] - quats.shape[1], 1))], axis=1)))
    head = source.rig.look_frames(motion.world(), "head")
    point = scene.targets[0].gaze_point(times, GENOME["offset"])
    to = geometry.unit(point - head[:, :3, 3])
    angles = np.degrees(np.arccos(np.clip(np.sum(head[:, :3, 2] * to, axis=1), -1, 1)))
    assert angles.max() < 2.0


def test_scene_keys_of_a_mesh_character(tmp_path):
    write_glb(tmp_path / "hero.glb")
    cases = {'clip = "Walk"': ("clip 'Walk' is not in", ":11:"), 'eyes = "glued"': ("eyes", "must be one of bones"),
             'eyes = "bones"': ("no eye bones", "add"), 'clip = "Idle"\nmotion = "walk.bvh"': ("motion", "not both"),
             "height_m = 1.8": ("height_m", "not for a character with a mesh file"),
             "scale = 0.01": ("0.0175 m tall", "scale =")}
    for extra, said in cases.items():
        with pytest.raises(SceneError) as e:
            load_scene(scene_file(tmp_path, extra=extra))
        message = str(e.value)
        assert "\n" not in message and all(s in message for s in said), message
    with pytest.raises(SceneError, match="mesh: .*hero.fbx: gazeiga reads a character from .glb, .gltf, .vrm"):
        load_scene(scene_file(tmp_path, mesh="hero.fbx"))
    with pytest.raises(SceneError, match="clip.*is for a character with a mesh file"):
        path = tmp_path / "walk.toml"
        path.write_text(scene_file(tmp_path).read_text().replace('mesh = "hero.glb"\n', ""))
        load_scene(path)


def test_preview_writes_the_glb_and_new_copies_the_gltf_with_its_bin(tmp_path):
    write_gltf(tmp_path)
    scene_path = scene_file(tmp_path, mesh="hero.gltf")
    (tmp_path / "g.json").write_text(json.dumps(GENOME))
    runner = CliRunner()
    done = runner.invoke(cli, ["preview", "--scene", str(scene_path), "--genome", str(tmp_path / "g.json"),
                               "--curves", str(tmp_path / "c.csv"), "--gltf", str(tmp_path / "o.glb")])
    assert done.exit_code == 0, done.output
    assert [c.name for c in load_gltf(tmp_path / "o.glb").clips] == ["Idle", ANIMATION_NAME]
    done = runner.invoke(cli, ["new", str(tmp_path / "run"), "--scene", str(scene_path), "--seed", "3"])
    assert done.exit_code == 0, done.output
    assert (tmp_path / "run" / "hero.gltf").exists() and (tmp_path / "run" / "hero.bin").exists()


def test_preview_gltf_for_a_man_without_a_mesh_is_refused_before_writing(tmp_path):
    root = Path(__file__).resolve().parents[2]
    done = CliRunner().invoke(cli, ["preview", "--scene", str(root / "scenes" / "crossing.toml"), "--genome",
                                    str(root / "scenes" / "demo-genome.json"), "--curves", str(tmp_path / "c.csv"),
                                    "--gltf", str(tmp_path / "o.glb")])
    assert done.exit_code == 1 and "exports to .bvh" in done.output
    assert not any(tmp_path.iterdir())
