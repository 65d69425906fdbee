"""A BVH take driving a mesh character ([character] mesh + motion): retargeted onto its nodes, placed as
a take (position, heading, its soles on the ground), the same in the scene whatever the file's axes and
units, exported as the character plus one clip that poses it as the scene did; its keys' errors."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gazeiga.anim.character import place_character, rest_points
from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.cli import cli
from gazeiga.errors import SceneError
from gazeiga.formats.gltf_reader import load_gltf
from gazeiga.formats.gltf_writer import ANIMATION_NAME
from gazeiga.formats.registry import BVH_RESULT, GLB_RESULT, has_bvh
from gazeiga.formats.scene_toml import load_scene

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from synthetic_gltf import write_glb  # noqa: E402
from test_gltf_export import GENOME, genome, scene_file  # noqa: E402

WALK = Path(__file__).resolve().parents[2] / "scenes" / "motions" / "cmu-131_01-walk.bvh"
KEYS = 'motion = "walk.bvh"\nstart_s = 0.5\nposition = [1.0, 0.0, 0.5]\nheading_deg = 30.0'


def character_scene(tmp_path, odd_axes=False, extra=KEYS, **kwargs):
    write_glb(tmp_path / "hero.glb", limbs=True, odd_axes=odd_axes, **kwargs)
    shutil.copy(WALK, tmp_path / "walk.bvh")
    return scene_file(tmp_path, extra=extra)


def test_a_bvh_take_drives_the_character_the_same_whatever_its_files_axes_and_units(tmp_path):
    """The character in metres and y up, and the same in centimetres under a rotated, scaled armature:
    every node stands in the same place at every frame, the face looks the same way; the hips start at `position`; the hips' path is
    the take's (as the take alone would be placed) scaled by the leg lengths' ratio."""
    times = np.linspace(0.0, 3.0, 31)
    worlds = []
    for odd in (False, True):
        folder = tmp_path / str(odd)
        folder.mkdir()
        scene = place(load_scene(character_scene(folder, odd_axes=odd)))
        source = scene.motion_source
        world = source.sample(times).world()
        worlds.append({n: world[:, j, :3, 3] for j, n in enumerate(source.skeleton.names)})
        worlds[-1]["face"] = source.rig.look_frames(world, "head")[:, :3, :3]
        assert scene.character.motion_file == "walk.bvh" and source.take is not None
    for name in worlds[0]:
        np.testing.assert_allclose(worlds[1][name], worlds[0][name], atol=1e-6, err_msg=name)
    hips = worlds[0]["Hips"]
    np.testing.assert_allclose(hips[0, [0, 2]], [1.0, 0.5], atol=1e-6)
    alone = tmp_path / "False" / "alone.toml"
    alone.write_text(scene_file(tmp_path / "False", extra=KEYS).read_text().replace('mesh = "hero.glb"\n', ""))
    take = (place(load_scene(alone))).motion_source
    taken = take.sample(times).world()[:, 0, :3, 3]
    sk = take.take.skeleton
    leg = np.linalg.norm(sk.offsets[sk.indices("LeftKnee", "LeftAnkle")], axis=1).sum() * take.scale   # metres
    ratio = (0.43 + 0.42) / leg                                              # the character's hip to ankle
    moved, expected = hips[-1] - hips[0], ratio * (taken[-1] - taken[0])
    assert np.linalg.norm(moved[[0, 2]] - expected[[0, 2]]) < 0.05 * np.linalg.norm(expected[[0, 2]])


def test_the_export_poses_the_character_as_the_scene_did(tmp_path):
    """The GLB's one added clip, read back and placed as the scene places the character, gives every node
    the world transform the gazed scene motion gave it (the take's path carried by the root nodes)."""
    scene = place(load_scene(character_scene(tmp_path, odd_axes=True)))
    raw, _ = GLB_RESULT.result(scene, genome(scene), 30)
    (tmp_path / "out.glb").write_bytes(raw)
    after = load_gltf(tmp_path / "out.glb")
    assert [c.name for c in after.clips] == ["Idle", ANIMATION_NAME]
    times = scene.frame_times(30)
    gazed = animate(scene, genome(scene), 30).motion.world()
    replay = place_character(after, clip=ANIMATION_NAME, position=(1.0, 0.0, 0.5), heading_deg=30.0)
    n = len(after.names)
    np.testing.assert_allclose(replay.sample(times).world()[:, :n], gazed[:, :n], atol=2e-4)


def test_keys_of_a_mesh_character_driven_by_a_take(tmp_path):
    path = character_scene(tmp_path)
    cases = {KEYS + '\nclip = "Idle"': ("motion", "not both"),
             'clip = "Idle"\nstart_s = 0.5': ("start_s", "is for a BVH take"),
             'motion = "walk.bvh"\nstart_s = 5.5': ("start_s", "walk.bvh: the take is", "s long"),
             'motion = "walk.mp4"': ("motion", ".mp4")}
    for extra, said in cases.items():
        path.write_text(scene_file(tmp_path, extra=extra).read_text())
        with pytest.raises(SceneError) as e:
            place(load_scene(path))
        message = str(e.value)
        assert "\n" not in message and all(s in message for s in said), message
    write_glb(tmp_path / "hero.glb")                      # no arms below the shoulders, no shins or feet
    path.write_text(scene_file(tmp_path, extra=KEYS).read_text())
    with pytest.raises(SceneError, match=r"motion: retargeting: the character: cannot tell which joint is the forearm_l \(nor shin_l"):
        place(load_scene(path))


def test_new_copies_the_take_and_the_character_beside_the_scene(tmp_path):
    scene_path = character_scene(tmp_path)
    (tmp_path / "g.json").write_text(json.dumps(GENOME))
    done = CliRunner().invoke(cli, ["new", str(tmp_path / "run"), "--scene", str(scene_path), "--seed", "3",
                                    "--size", "96x72", "--fps", "5"])
    assert done.exit_code == 0, done.output
    assert (tmp_path / "run" / "hero.glb").exists() and (tmp_path / "run" / "walk.bvh").exists()


def test_a_real_character_with_ik_feet_walks_the_take(tmp_path):
    """The bundled RobotExpressive (an FBX2GLTF export, 100x armature, IK feet hanging from its root bone,
    no hand joint): its limbs map by structure, its feet stay at its ankles over the take, its rigid
    feet go with them, and its surface stays on the ground."""
    robot = Path(__file__).resolve().parents[2] / "scenes" / "characters" / "RobotExpressive.glb"
    shutil.copy(WALK, tmp_path / "walk.bvh")
    path = scene_file(tmp_path, mesh=str(robot), extra=KEYS + "\nscale = 0.4")
    source = (place(load_scene(path))).motion_source
    names = source.skeleton.names
    times = np.linspace(0.0, 3.0, 31)
    world = source.sample(times).world()
    for side in "LR":
        foot, ankle = names.index(f"Foot.{side}"), names.index(f"LowerLeg.{side}_end")
        assert np.abs(world[:, foot, :3, 3] - world[:, ankle, :3, 3]).max() < 1e-4   # where the file has it
    hips = world[:, names.index("Body"), :3, 3]
    assert np.linalg.norm(hips[-1] - hips[0]) > 0.3
    lowest = min(min(p[:, 1].min() for p in rest_points(source.mesh, w)) for w in world)
    assert -0.05 < lowest < 0.05


def test_the_bvh_export_is_the_takes_own_file_with_the_take_alone_gaze(tmp_path):
    """Driving a mesh, the take's BVH export is what the take alone would export: its own HIERARCHY and
    frames, the gaze on its own head (the issue's "the BVH export onto the take's skeleton stays")."""
    scene = place(load_scene(character_scene(tmp_path, odd_axes=True)))
    assert has_bvh(scene)
    text, _ = BVH_RESULT.result(scene, genome(scene), 30)
    alone = tmp_path / "alone.toml"
    alone.write_text(scene_file(tmp_path, extra=KEYS).read_text().replace('mesh = "hero.glb"\n', ""))
    take_scene = place(load_scene(alone))
    expected, _ = BVH_RESULT.result(take_scene, genome(take_scene), 30)
    assert text == expected
    assert text != (tmp_path / "walk.bvh").read_text()                     # the gaze is in it
