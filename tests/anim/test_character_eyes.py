"""Where eyes = "add" puts gazeiga's eyeballs in a character's head: at 0.6 of the head's height, a fifth
of its width either side, just behind its front surface at that place, on a round head as on a box, and
over the whole head when it is skinned to several bones."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_gltf import write_glb

from gazeiga.anim.character import _sockets, place_character
from gazeiga.formats.gltf_reader import load_gltf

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
