"""Parse, then place, once: the reader only reads (a take too short for the window is read without
complaint), `place` words what cannot be placed with the scene file's line, and the placed scene owns
what is derived from the scene: the base motion, the camera's solve, the head sphere, each made once."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from gazeiga.anim.placed import place
from gazeiga.errors import SceneError
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render.skinned import scene_body


def edited(tmp_path, name: str, key_line: str) -> tuple:
    """scenes/NAME.toml with `key_line` added to its [character] table, its files named absolutely:
    (path, the added line's number)."""
    text = (ROOT / "scenes" / f"{name}.toml").read_text()
    text = text.replace('"motions/', f'"{ROOT}/scenes/motions/').replace('"characters/', f'"{ROOT}/scenes/characters/')
    text = text.replace("[character]\n", f"[character]\n{key_line}\n", 1)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path, text.splitlines().index(key_line) + 1


def test_a_take_too_short_for_the_window_is_read_and_then_refused_at_its_line(tmp_path):
    path, line = edited(tmp_path, "mocap-walk", "start_s = 5.0")
    scene = load_scene(path)                   # the reader only reads: nothing is placed yet
    with pytest.raises(SceneError) as e:
        place(scene)
    take = ROOT / "scenes" / "motions" / "cmu-131_01-walk.bvh"
    assert str(e.value).startswith(f"{path}:{line}: character.start_s: {take}: the take is "), str(e.value)
    assert "\n" not in str(e.value)


def test_a_mapping_that_fails_is_refused_at_the_line_of_its_key(tmp_path):
    path, line = edited(tmp_path, "character", 'joints = { head = "Nope" }')
    with pytest.raises(SceneError) as e:
        place(load_scene(path))
    assert str(e.value).startswith(f"{path}:{line}: character.joints: "), str(e.value)


def test_the_placed_scene_solves_the_camera_and_fits_the_head_once():
    """The auto camera's solve and the mesh's head sphere are made once per placed scene (what the
    camera frames and what the close-up frames is the same sphere), and a second placing makes its own:
    nothing is kept anywhere else."""
    scene = load_scene(ROOT / "scenes" / "character.toml")
    placed = place(scene)
    first = placed.camera_poses(np.array([0.0, 1.0]))
    assert placed.camera_solve is placed.camera_solve
    body = scene_body(placed)
    centre, radius = placed.head_sphere
    assert body._head_centre is centre and body.head_radius_m == radius
    again = place(scene)
    assert again.camera_solve is not placed.camera_solve and again.head_sphere is not placed.head_sphere
    np.testing.assert_array_equal(again.camera_poses(np.array([0.0, 1.0])), first)
