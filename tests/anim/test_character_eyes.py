"""Where eyes = "add" puts gazeiga's eyeballs in a character's head: at 0.6 of the head's height, a fifth
of its width either side, just behind its front surface at that place, on a round head as on a box;
[character] eyes_offset_m moving them, `gazeiga character` saying where they are, bad offsets refused."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from synthetic_gltf import sign_target, write_glb

from gazeiga.anim import geometry
from gazeiga.anim.character import _sockets, place_character
from gazeiga.anim.placed import place
from gazeiga.cli import cli
from gazeiga.errors import SceneError
from gazeiga.formats.gltf_reader import load_gltf
from gazeiga.formats.scene_toml import load_scene

DEPTH = 0.013


def sphere(radius: float, n: int = 4000) -> np.ndarray:
    """(n, 3) points spread evenly over a sphere at the origin (a Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    y = 1.0 - 2.0 * k / n
    r = np.sqrt(1.0 - y * y)
    a = np.pi * (3.0 - np.sqrt(5.0)) * k
    return radius * np.stack([r * np.cos(a), y, r * np.sin(a)], axis=1)


@pytest.mark.parametrize("radius", [0.1, 0.4])
def test_on_a_round_head_each_eye_sits_just_behind_the_surface_in_front_of_it(radius):
    eyes = _sockets(sphere(radius), DEPTH)
    assert eyes[:, 0] == pytest.approx([0.4 * radius, -0.4 * radius], abs=0.01 * radius)
    assert eyes[:, 1] == pytest.approx([0.2 * radius] * 2, abs=0.01 * radius)
    surface = radius * np.sqrt(1.0 - 0.4 ** 2 - 0.2 ** 2)          # the sphere's front at each eye
    assert eyes[:, 2] == pytest.approx([surface - DEPTH] * 2, abs=0.01 * radius)


def test_on_a_box_head_the_eyes_sit_behind_its_front_face():
    corners = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.1, 0.15) for z in (-0.1, 0.12)])
    eyes = _sockets(corners, DEPTH)
    np.testing.assert_allclose(eyes, [[0.04, 0.05, 0.12 - DEPTH], [-0.04, 0.05, 0.12 - DEPTH]], atol=1e-9)


def test_a_thin_head_keeps_its_eyes_no_further_back_than_its_middle():
    flat = sphere(0.1) * [1.0, 1.0, 0.05]                            # 1 cm deep: the depth would pass its back
    eyes = _sockets(flat, DEPTH)
    assert np.all(eyes[:, 2] >= -1e-9)


def test_a_nose_in_front_does_not_pull_the_eyes_forward():
    head = sphere(0.1)
    nose = np.array([[0.0, 0.0, 0.1 + h] for h in np.linspace(0.0, 0.04, 20)])
    assert _sockets(np.concatenate([head, nose]), DEPTH) == pytest.approx(_sockets(head, DEPTH), abs=0.002)


def test_a_characters_added_eyes_sit_in_its_head_and_its_hat_counts_for_the_heads_height(tmp_path):
    """The synthetic character's head is a box (x +-0.1, y 1.5-1.75, front at z = 0.12) skinned to its
    head bone with a hat hanging off that bone up to y = 1.75 and out to x +-0.12."""
    write_glb(tmp_path / "c.glb")
    s = place_character(load_gltf(tmp_path / "c.glb"), clip="Idle", eyes="add")
    world = s.sample([0.0]).world()[0]
    eyes = world[[s.rig.index("eye_l"), s.rig.index("eye_r")], :3, 3]
    np.testing.assert_allclose(eyes, [[0.048, 1.65, 0.12 - DEPTH], [-0.048, 1.65, 0.12 - DEPTH]], atol=1e-6)


SCENE = """name = "hero"
duration_s = 1.0
[camera]
position = [2.0, 1.6, 4.0]
look_at = [0.0, 1.2, 0.0]
[character]
mesh = "c.glb"
clip = "Idle"
heading_deg = 30.0
{extra}
""" + sign_target()


def added_eyes(tmp_path, extra):
    write_glb(tmp_path / "c.glb")
    (tmp_path / "s.toml").write_text(SCENE.format(extra=extra))
    scene = place(load_scene(tmp_path / "s.toml"))
    source = scene.motion_source
    world = source.sample([0.0]).world()[0]
    return world[[source.rig.index("eye_l"), source.rig.index("eye_r")], :3, 3]


def test_eyes_offset_m_moves_each_eye_out_up_and_forward_in_the_faces_axes(tmp_path):
    found = added_eyes(tmp_path, 'eyes = "add"')
    moved = added_eyes(tmp_path, 'eyes = "add"\neyes_offset_m = [0.01, 0.02, -0.005]')
    turn = geometry.rot_y(np.radians(30.0))                      # the face's axes: the heading's
    np.testing.assert_allclose(moved - found, [turn @ [0.01, 0.02, -0.005], turn @ [-0.01, 0.02, -0.005]],
                               atol=1e-9)


@pytest.mark.parametrize("extra, said", [
    ('eyes = "none"\neyes_offset_m = [0.0, 0.01, 0.0]', 'eyes_offset_m moves gazeiga\'s added eyes, but its eyes are "none"'),
    ('eyes = "add"\neyes_offset_m = [0.0, 0.01]', "must be a list of 3 numbers"),
    ('eyes = "add"\neyes_offset_m = [0.0, 2.0, 0.0]', "out of range"),
])
def test_a_bad_eyes_offset_is_refused_naming_the_key_and_its_line(tmp_path, extra, said):
    with pytest.raises(SceneError) as e:
        added_eyes(tmp_path, extra)
    assert "s.toml:11: character.eyes_offset_m: " in str(e.value) and said in str(e.value)   # the file, line, key


def test_gazeiga_character_says_where_the_added_eyes_are_and_moves_them(tmp_path):
    write_glb(tmp_path / "c.glb")
    done = CliRunner().invoke(cli, ["character", str(tmp_path / "c.glb"), "--eyes", "add"])
    assert done.exit_code == 0, done.output
    assert "eyes:      add: 0.096 m apart, +0.050 m up and +0.107 m forward of the head joint" in done.output
    done = CliRunner().invoke(cli, ["character", str(tmp_path / "c.glb"), "--eyes", "add",
                                    "--eyes-offset", "0.002", "0", "0.01"])
    assert "0.100 m apart, +0.050 m up and +0.117 m forward" in done.output, done.output
