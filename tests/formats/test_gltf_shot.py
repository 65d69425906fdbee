"""The shot export: the set made in Blender (tests/data/shots/kerb-shot.glb) with a character from another
file placed in it and his gaze clip added, as one GLB, read back with gazeiga's own glTF reader and posed
by a forward kinematics written here (TRS with scales, parents first), not by gazeiga's."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gazeiga.anim import geometry
from gazeiga.anim.character import sample_channel
from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.cli import cli
from gazeiga.errors import GazeigaError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.gltf_reader import load_gltf
from gazeiga.formats.gltf_set import load_set
from gazeiga.formats.gltf_shot import CHARACTER_ROOT, SHOT_ANIMATION, scene_shot_glb
from gazeiga.formats.gltf_writer import ANIMATION_NAME, glb_motion
from gazeiga.formats.registry import SHOT_RESULT
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from synthetic_gltf import make_set, read_glb, write_glb  # noqa: E402
from test_gltf_export import GENOME, genome, scene_file  # noqa: E402

SET = Path(__file__).resolve().parents[1] / "data" / "shots" / "kerb-shot.glb"
FPS = 30


def shot_scene(tmp_path, extra='clip = "Idle"\nheading_deg = 30.0\nposition = [1.0, 0.0, 2.0]', **hero) -> Path:
    """A scene of the hero (synthetic_gltf's) and the sign in the Blender set."""
    write_glb(tmp_path / "hero.glb", **hero)
    shutil.copyfile(SET, tmp_path / SET.name)
    path = scene_file(tmp_path, extra=extra)
    path.write_text(path.read_text() + f'\n[set]\nfile = "{SET.name}"\n')
    return path


def shot(tmp_path, extra='clip = "Idle"\nheading_deg = 30.0\nposition = [1.0, 0.0, 2.0]', **hero):
    scene = place(load_scene(shot_scene(tmp_path, extra, **hero)))
    base = glb_motion(scene, FPS)
    gazed = animate(scene, genome(scene), FPS, base=base).motion
    raw, notes = scene_shot_glb(scene, base, gazed, FPS)
    (tmp_path / "shot.glb").write_bytes(raw)
    return scene, raw, notes


def worlds(char, clip, times) -> np.ndarray:
    """(T, N, 4, 4) every node's world matrix (its scale in) at times, the clip's channels on the rest TRS,
    each channel holding its last key after it (a shot plays once: no looping)."""
    t = np.asarray(times, float)
    trans, quats, scales = (np.broadcast_to(r, (len(t),) + r.shape).copy() for r in char.rest())
    for node, path, kind, keys, values in clip.channels:
        slot = {"translation": trans, "rotation": quats, "scale": scales}[path]
        slot[:, node] = sample_channel(keys, values, kind, t, path == "rotation")
    local = np.zeros(trans.shape[:2] + (4, 4))
    local[..., :3, :3] = geometry.quaternion_matrix(quats) * scales[..., None, :]
    local[..., :3, 3], local[..., 3, 3] = trans, 1.0
    out = local.copy()
    for k, p in enumerate(char.parents):      # parents come first
        if p >= 0:
            out[:, k] = out[:, p] @ local[:, k]
    return out


def test_the_shot_keeps_the_set_and_places_the_character(tmp_path):
    scene, raw, notes = shot(tmp_path)
    doc, _ = read_glb(raw)
    before, _ = read_glb(SET.read_bytes())
    assert doc["cameras"] == before["cameras"] and len(doc["images"]) == len(before["images"])
    assert [a["name"] for a in doc["animations"]] == [SHOT_ANIMATION, "CarAction", "CameraAction", ANIMATION_NAME]
    assert doc["nodes"][:len(before["nodes"])] == before["nodes"]
    assert doc["scenes"][0]["nodes"][:-1] == before["scenes"][0]["nodes"]
    the_set, out = load_gltf(SET), load_gltf(tmp_path / "shot.glb")
    times = [0.0, 2.0, 3.0, 5.5]
    set_world = worlds(the_set, [c for c in the_set.clips if c.name == "CarAction"][0], times)
    shot_world = worlds(out, out.clips[0], times)
    car = the_set.names.index("Car")
    np.testing.assert_allclose(shot_world[:, out.names.index("Car"), :3, 3], set_world[:, car, :3, 3], atol=1e-5)
    # The make_shot.py script's car: x -10 -> +10 over 0-4 s at z = 5, then parked.
    np.testing.assert_allclose(shot_world[:, out.names.index("Car"), :3, 3],
                               [[-10, 0.7, 5], [0, 0.7, 5], [5, 0.7, 5], [10, 0.7, 5]], atol=1e-4)
    camera = shot_world[:, out.names.index("Camera"), :3, 3]
    np.testing.assert_allclose(camera[0], [4.0, 1.7, -4.0], atol=1e-4)
    assert np.linalg.norm(camera[-1] - camera[0]) > 1.0            # the camera's own clip plays in the shot
    # His root stands where the scene's placement puts him: the hips over the scene's position.
    hips = scene.motion_source.skeleton.names.index("Hips")
    ours = scene.sample(times).world()[:, hips, :3, 3]
    np.testing.assert_allclose(shot_world[:, out.names.index("Hips"), :3, 3], ours, atol=1e-4)
    assert out.names[out.parents[out.names.index("Hips")]] == CHARACTER_ROOT
    hero = load_gltf(tmp_path / "hero.glb")       # his surface and skin, their indices moved, read back the same
    for a, b in zip(hero.mesh.skinned, out.mesh.skinned):
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.faces, b.faces)
        assert [hero.names[j] for j in a.joint_index] == [out.names[j] for j in b.joint_index]
    assert len(out.mesh.skinned) == len(hero.mesh.skinned) and out.n_materials == hero.n_materials + 3
    assert any("plays the set's animations and the gaze together" in n for n in notes)


@pytest.mark.parametrize("odd_axes, scale", [(False, ""), (True, ""), (False, "scale = 1.2")])
def test_the_face_in_the_shot_turns_to_the_target_in_the_keep_phase(tmp_path, odd_axes, scale):
    """odd_axes: centimetre bones under an armature scaled 0.01, turned; scale: the scene's: the root node's
    scale and the placement both in the FK."""
    scene, raw, _ = shot(tmp_path, extra=f'clip = "Idle"\nheading_deg = 30.0\n{scale}', odd_axes=odd_axes)
    out = load_gltf(tmp_path / "shot.glb")
    source = scene.motion_source
    head = source.rig.index("head")
    times = np.array([0.1, 1.2, 1.6, 2.0])          # before the shift, then its keep phase (1.0 to 2.2 s)
    m = worlds(out, out.clips[0], times)[:, out.names.index(source.skeleton.names[head])]
    face = np.array([geometry.unit(r[:3, :3] @ source.rig.look[head][:, 2]) for r in m])
    to = geometry.unit(scene.targets[0].gaze_point(times, GENOME["offset"]) - m[:, :3, 3])
    angles = np.degrees(np.arccos(np.clip(np.sum(face * to, axis=1), -1, 1)))
    assert angles[0] > 10.0 and angles[1:].max() < 2.0, angles


def test_a_character_carried_by_a_path_gets_an_animated_root(tmp_path):
    path = '[[character.path]]\nt = 0.0\nposition = [0.0, 0.0, 0.0]\n[[character.path]]\nt = 3.0\nposition = [2.0, 0.0, 0.0]'
    scene, raw, _ = shot(tmp_path, extra=f'clip = "Idle"\n{path}')
    out = load_gltf(tmp_path / "shot.glb")
    times = [0.0, 1.5, 2.9]
    hips = scene.motion_source.skeleton.names.index("Hips")
    np.testing.assert_allclose(worlds(out, out.clips[0], times)[:, out.names.index("Hips"), :3, 3],
                               scene.sample(times).world()[:, hips, :3, 3], atol=1e-4)
    gaze = next(c for c in out.clips if c.name == ANIMATION_NAME)
    root = out.names.index(CHARACTER_ROOT)
    assert {(n, p) for n, p, *_ in gaze.channels if n == root} == {(root, "translation"), (root, "rotation")}


def test_preview_gltf_writes_the_shot_beside_the_character_glb(tmp_path):
    scene_path = shot_scene(tmp_path)
    (tmp_path / "g.json").write_text(json.dumps(GENOME))
    done = CliRunner().invoke(cli, ["preview", "--scene", str(scene_path), "--genome", str(tmp_path / "g.json"),
                                    "--gltf", str(tmp_path / "o.glb")])
    assert done.exit_code == 0, done.output
    assert f"wrote {tmp_path / 'o-shot.glb'}" in done.output
    assert [c.name for c in load_gltf(tmp_path / "o.glb").clips] == ["Idle", ANIMATION_NAME]
    shot_set = load_set(tmp_path / "o-shot.glb")          # the set reader plays every animation together
    the_set = load_set(SET)
    times = [0.0, 2.0, 5.0]
    for name in ("Car", "Door", "Camera"):
        np.testing.assert_allclose(shot_set.world(shot_set.index(name), times),
                                   the_set.world(the_set.index(name), times), atol=1e-5)
    assert [c.name for c in shot_set.cameras] == ["Camera"]


def test_a_set_changed_since_the_scene_was_read_is_refused(tmp_path):
    scene = place(load_scene(shot_scene(tmp_path)))
    raw = bytearray((tmp_path / SET.name).read_bytes())
    raw[-1] ^= 1
    (tmp_path / SET.name).write_bytes(bytes(raw))
    with pytest.raises(GazeigaError, match=r"kerb-shot.glb: the set file changed since the scene was read; run the "
                                           r"command again$"):
        SHOT_RESULT.result(scene, genome(scene), FPS)


def test_a_head_led_genome_at_the_car_turns_the_exported_face_to_the_cars_animated_position(tmp_path):
    """The issue's measure: a target by node (the Blender car, driving past at 5 m/s), a head-led genome at
    it; in the shot's keep phase the face (an FK of the export) points at the car where make_shot.py
    drives it, within 20 degrees."""
    path = shot_scene(tmp_path, extra='clip = "Idle"\nposition = [1.0, 0.0, 0.5]\nheading_deg = 20.0')
    text = path.read_text()
    path.write_text(text[:text.index("[[target]]")] + '[[target]]\nname = "car"\nnode = "Car"\n'
                    + text[text.index("[set]"):])
    scene = place(load_scene(path))
    head_led = {**GENOME, "target": "car", "offset": [0.0, 0.0, 0.0], "threshold": {"eye": 0.0, "head": 0.0,
                                                                                   "chest": 15.0}}
    base = glb_motion(scene, FPS)
    gazed = animate(scene, genome_from_dict(head_led, GenomeSpace.from_scene(scene)), FPS, base=base).motion
    raw, _ = scene_shot_glb(scene, base, gazed, FPS)
    (tmp_path / "shot.glb").write_bytes(raw)
    out = load_gltf(tmp_path / "shot.glb")
    source = scene.motion_source
    head = source.rig.index("head")
    times = np.linspace(1.0, 2.2, 7)               # the keep phase: the car from x = -5 to x = +1
    m = worlds(out, out.clips[0], times)[:, out.names.index(source.skeleton.names[head])]
    face = np.array([geometry.unit(r[:3, :3] @ source.rig.look[head][:, 2]) for r in m])
    car = np.stack([-10.0 + 5.0 * times, np.full_like(times, 0.7), np.full_like(times, 5.0)], axis=1)
    angles = np.degrees(np.arccos(np.clip(np.sum(face * geometry.unit(car - m[:, :3, 3]), axis=1), -1, 1)))
    assert angles.max() <= 20.0, angles
    print("face to the car in the keep phase (deg):", np.round(angles, 2))


def test_a_gltf_set_with_its_bin_and_image_beside_it_is_embedded_whole(tmp_path):
    doc, blob = make_set()
    png = (Path(__file__).resolve().parents[1] / "data" / "golden" / "crossing-96x72.png").read_bytes()
    doc["buffers"][0]["uri"] = "set.bin"
    doc["images"], doc["textures"] = [{"uri": "tex.png"}], [{"source": 0}]
    (tmp_path / "set.bin").write_bytes(blob)
    (tmp_path / "tex.png").write_bytes(png)
    (tmp_path / "set.gltf").write_text(json.dumps(doc))
    write_glb(tmp_path / "hero.glb")
    path = scene_file(tmp_path)
    path.write_text(path.read_text() + '\n[set]\nfile = "set.gltf"\n')
    scene = place(load_scene(path))
    raw, _ = SHOT_RESULT.result(scene, genome(scene), FPS)
    (tmp_path / "shot.glb").write_bytes(raw)
    out, out_blob = read_glb(raw)
    assert "uri" not in out["buffers"][0] and len(out["buffers"]) == 1
    view = out["bufferViews"][out["images"][0]["bufferView"]]
    assert out_blob[view["byteOffset"]:view["byteOffset"] + view["byteLength"]] == png
    assert out["images"][0]["mimeType"] == "image/png" and out["textures"][0]["source"] == 0
    shot_set, the_set = load_set(tmp_path / "shot.glb"), load_set(tmp_path / "set.gltf")
    for name in the_set.names:
        np.testing.assert_allclose(shot_set.world(shot_set.index(name), [0.0, 1.5, 3.5]),
                                   the_set.world(the_set.index(name), [0.0, 1.5, 3.5]), atol=1e-5)


def test_a_textured_character_in_a_textured_set_keeps_both_textures(tmp_path):
    """Kenney's platformer character (CC0, its colour map beside it) in the Blender set (its checker packed):
    his materials' textures moved past the set's still sample his colour map, the ground its checker."""
    from test_real_characters import DATA, KENNEY

    shutil.copy(KENNEY, tmp_path / "k.glb")
    shutil.copytree(DATA / "Textures", tmp_path / "Textures")
    shutil.copyfile(SET, tmp_path / SET.name)
    path = scene_file(tmp_path, mesh="k.glb", extra='clip = "idle"\njoints = { head = "torso", chest = "root" }')
    path.write_text(path.read_text() + f'\n[set]\nfile = "{SET.name}"\n')
    scene = place(load_scene(path))
    raw, _ = SHOT_RESULT.result(scene, genome(scene), FPS)
    (tmp_path / "shot.glb").write_bytes(raw)
    out = load_gltf(tmp_path / "shot.glb")
    parts = {p.name: p.colors for p in out.mesh.rigid}
    for before in (load_gltf(KENNEY), load_gltf(SET)):
        for p in before.mesh.rigid:
            np.testing.assert_array_equal(parts[p.name], p.colors, err_msg=p.name)
