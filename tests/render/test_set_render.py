"""A scene with a set, rendered for real (OSMesa, small frames): the set's car drawn where an independent pinhole
projection of its node puts it at each frame, its still door and ground drawn, nothing of the procedural ground."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim.placed import place
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render import clip as render
from gazeiga.render.settings import RenderSettings

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import synthetic_gltf as sg  # noqa: E402

SMALL = RenderSettings(width=160, height=120, fps=2, inset=False)
EYE, LOOK, YFOV_DEG = np.array([0.0, 3.0, 10.0]), np.array([0.0, 1.0, -4.0]), 50.0   # sg.SET_SCENE's camera


def project(points: np.ndarray) -> np.ndarray:
    """(N, 2) pixel (u right, v down) of world points (N, 3) through sg.SET_SCENE's static camera."""
    forward = (LOOK - EYE) / np.linalg.norm(LOOK - EYE)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = points - EYE
    f = (SMALL.height / 2) / np.tan(np.radians(YFOV_DEG) / 2)
    depth = d @ forward
    return np.stack([SMALL.width / 2 + f * (d @ right) / depth, SMALL.height / 2 - f * (d @ up) / depth], axis=1)


def red(frame: np.ndarray) -> np.ndarray:
    r, g, b = (frame[..., k].astype(int) for k in range(3))
    return (r > 110) & (r > 2.5 * g) & (r > 2.5 * b)


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    scene = place(load_scene(sg.write_set_scene(tmp_path_factory.mktemp("set"))))
    motion = scene.base_motion(SMALL.fps)
    return motion.times, np.stack(list(render.ClipRenderer(scene, SMALL).render_frames(motion)))


def test_the_car_is_drawn_where_its_node_projects(frames):
    times, pixels = frames
    middle = sg.car_position(times) + np.array([0.0, 0.7, 0.0])      # the middle of its box
    expect = project(middle)
    seen = 0
    for t, frame, (u, v) in zip(times, pixels, expect):
        ys, xs = np.nonzero(red(frame))
        if not 0.1 * SMALL.width < u < 0.9 * SMALL.width:
            continue                                   # half out of the frame: its centroid is not its middle
        assert len(xs) > 30, f"no car at t = {t}"
        assert abs(xs.mean() - u) < 0.06 * SMALL.width and abs(ys.mean() - v) < 0.06 * SMALL.width, (t, xs.mean(),
                                                                                                   ys.mean(), u, v)
        seen += 1
    assert seen >= 4


def test_the_still_set_is_drawn_and_the_procedural_ground_is_not(frames):
    _, pixels = frames
    frame = pixels[0].astype(int)
    u, v = project(np.array([[0.0, 0.0, 5.0]]))[0]             # a point of the set's grey ground, before the man
    assert np.abs(frame[int(v), int(u)] - frame[int(v), int(u)].mean()).max() < 12      # grey, not our green
    door = project(np.array(sg.DOOR_AT) + np.array([[0.0, 1.0, 0.0]]))[0]
    r, g, b = frame[int(door[1]), int(door[0])]
    assert b > r + 40 and b > g + 30                           # the blue door


def test_the_auto_camera_frames_him_and_the_node_targets_over_a_set(tmp_path):
    """scenes/shot.toml with an auto camera instead of the file's (four node targets): the composer's framing
    report, from the scene alone."""
    from gazeiga.render.stills import framing

    root = Path(__file__).resolve().parents[2]
    text = (root / "scenes" / "shot.toml").read_text()
    camera = text[text.index("[camera]"):text.index("[character]")]
    text = text.replace(camera, '[camera]\nmode = "auto"\n\n').replace('"sets/', f'"{root}/scenes/sets/')
    (tmp_path / "shot.toml").write_text(text)
    scene = place(load_scene(tmp_path / "shot.toml"))
    assert scene.camera.mode == "auto"
    report = framing(scene, RenderSettings(width=160, height=120, fps=10))
    assert report["him"] == 1.0
    assert set(report["targets"]) == {"taxi", "pedestrian", "sign", "door"}
    assert min(report["targets"].values()) > 0.15         # each one in view for part of the clip, the taxi passing
