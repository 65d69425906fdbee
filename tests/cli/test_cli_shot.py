"""`gazeiga shot`: what it says of the synthetic set, the starter scene it writes (atomically) and that
`load_scene` reads back with every animated node as a target, and bad files as one line with exit 1."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from conftest import invoke
from gazeiga.anim.placed import place
from gazeiga.formats.scene_toml import load_scene

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import synthetic_gltf as sg  # noqa: E402


def test_it_lists_nodes_animations_cameras_size_and_what_it_ignores(tmp_path):
    sg.write_set(tmp_path / "set.glb")
    out = invoke("shot", tmp_path / "set.glb").output
    assert "nodes:     6 (3 mesh, 1 camera, 1 light, 1 empty)" in out
    assert "    Car (mesh, animated 0.00-4.00 s)" in out and "  Door (mesh)\n" in out     # under Street / a root
    assert "  Camera (camera, animated 0.00-3.00 s)" in out
    assert "camera:    Camera: yfov 45.8 deg, aspect 1.500, znear 0.1 m" in out
    assert "size:      40.0 x 2.1 x 40.0 m" in out and "units:     metres, y up" in out
    assert "ignored:   1 light(s) ignored" in out


def test_a_set_not_in_metres_is_said_in_its_units_line(tmp_path):
    sg.write_set(tmp_path / "cm.glb", units=100.0)
    out = invoke("shot", tmp_path / "cm.glb").output
    assert "units:     " + str(tmp_path / "cm.glb") + ": its contents are 210 m tall" in out


def test_the_starter_scene_loads_with_its_camera_and_every_animated_node_a_target(tmp_path):
    sg.write_set(tmp_path / "kerb set.glb")
    (tmp_path / "scenes").mkdir()
    out = tmp_path / "scenes" / "kerb.toml"
    said = invoke("shot", tmp_path / "kerb set.glb", "--scene-out", out).output
    assert f"wrote {out}" in said and not list((tmp_path / "scenes").glob(".*"))     # no temp file left
    text = out.read_text()
    assert f'file = "{tmp_path / "kerb set.glb"}"' in text and "note:      " in said     # outside: by its full path
    assert 'mode = "file"\nnode = "Camera"' in text                                  # the shot's own camera
    scene = place(load_scene(out))
    assert scene.camera.mode == "file" and scene.camera.node == "Camera"
    assert scene.target_names == ("car",) and scene.targets[0].node == "Car"        # not the camera
    assert scene.duration_s == 4.0
    man = scene.character.path.position([0.0])[0]
    np.testing.assert_allclose(man, np.array(sg.CAMERA_FROM) * [1, 0, 1] + [0, 0, -4.0], atol=1e-9)  # 4 m ahead


def test_a_broken_set_is_one_line_and_exit_1(tmp_path):
    (tmp_path / "bad.glb").write_bytes(b"glTF\x02\x00\x00\x00\x10\x00\x00\x00")
    result = invoke("shot", tmp_path / "bad.glb", ok=False)
    assert result.exit_code == 1 and result.output.count("\n") == 1
    assert result.output.startswith("Error: " + str(tmp_path / "bad.glb") + ": the GLB is 12 bytes")


def test_the_starter_scene_of_a_set_with_a_skinned_character_makes_him_the_character(tmp_path):
    """A set holding a skinned man (`make_set(hero=True)`): the starter names his node as the character (the
    set stands him) and none of his animated bones as a target; it loads and places."""
    sg.write_set(tmp_path / "set.glb", hero=True)
    out = tmp_path / "hero.toml"
    invoke("shot", tmp_path / "set.glb", "--scene-out", out)
    text = out.read_text()
    assert "[character]\nnode = " in text and "height_m" not in text
    scene = place(load_scene(out))
    assert type(scene.character).__name__ == "NodeCharacter"
    assert scene.target_names == ("car",)
