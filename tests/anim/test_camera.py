"""The cameras computed from the scene alone: auto framing, follow offsets in his heading's axes, the
close-up's aim from where his face points (issue 27)."""

from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim import camera
from gazeiga.anim.base import base_motion, motion_source
from gazeiga.formats.scene_toml import load_scene

ROOT = Path(__file__).resolve().parents[2]
MOCAP = ROOT / "scenes" / "mocap-walk.toml"
MOCAP_FOLLOW = ROOT / "tests" / "data" / "scenes" / "mocap-walk-follow.toml"   # its follow camera, as it was
BENT = ROOT / "tests" / "data" / "takes" / "cmu-max-131_02-metres.bvh"

# A bent-over walk (he looks down about 45 degrees), a colleague on his right, a screen on his left.
OFFICE = """
name = "office"
duration_s = 2.5
[character]
motion = "{take}"
[[target]]
name = "colleague"
body = "person"
size = [0.5, 1.7, 0.3]
offset_min = [-0.2, 1.4, -0.1]
offset_max = [0.2, 1.7, 0.1]
[[target.path]]
t = 0.0
position = [-1.5, 0.0, 2.5]
[[target]]
name = "screen"
body = "box"
size = [0.8, 1.3, 0.1]
offset_min = [-0.4, 0.9, 0.0]
offset_max = [0.4, 1.3, 0.0]
[[target.path]]
t = 0.0
position = [1.6, 0.0, 2.0]
"""


@pytest.fixture(scope="module")
def office(tmp_path_factory):
    path = tmp_path_factory.mktemp("office") / "office.toml"
    path.write_text(OFFICE.format(take=BENT))
    return load_scene(path)


def test_a_take_without_a_placed_camera_is_framed_automatically(office):
    assert office.camera.mode == "auto" and office.camera.closeup == "auto"


def test_the_auto_camera_keeps_him_and_every_target_in_frame_from_behind(office):
    times = office.frame_times(30)
    uv, size, inside = camera.screen_points(office, times)
    assert inside[:, :4].all()                                  # his head top, head, chest and hips
    assert inside[:, 4:].mean(axis=0).min() >= 0.9              # each target
    assert np.median(size) > 0.2
    poses = office.camera_poses(times)
    ground = motion_source(office).ground
    heading = np.radians(ground.heading_deg(times))
    forward = np.stack([np.sin(heading), np.zeros_like(heading), np.cos(heading)], axis=1)
    behind = ((poses[:, :3, 3] - ground.position(times)) * forward).sum(axis=1)
    assert (behind < 0).all()                                   # the camera is behind him


def test_the_auto_camera_is_damped_no_cut_no_jitter(office):
    poses = office.camera_poses(office.frame_times(30))
    step_m = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    turn = np.degrees(np.arccos(np.clip((poses[1:, :3, 2] * poses[:-1, :3, 2]).sum(axis=1), -1, 1)))
    assert step_m.max() < 0.1 and turn.max() < 1.5              # at 30 fps: < 3 m/s, < 45 deg/s
    jerk = np.diff(poses[:, :3, 3], n=3, axis=0)
    assert np.linalg.norm(jerk, axis=1).max() < 1e-3


def test_the_auto_camera_is_the_same_at_any_frame_rate(office):
    t = np.array([0.0, 1.0, 2.0])
    a = office.camera_poses(t)
    np.testing.assert_allclose(office.camera_poses(np.linspace(0, 2.5, 76))[[0, 30, 60]], a, atol=1e-12)


def test_side_and_distance_bias_the_auto_camera(office, tmp_path):
    text = OFFICE.format(take=BENT)
    right = tmp_path / "right.toml"
    right.write_text(text.replace("[character]", '[camera]\nside = "right"\ndistance = 1.6\n\n[character]'))
    scene = load_scene(right)
    t = np.array([0.0, 1.2, 2.4])
    ground = motion_source(scene).ground
    heading = np.radians(ground.heading_deg(t))
    left = np.stack([np.cos(heading), np.zeros_like(heading), -np.sin(heading)], axis=1)
    rel = scene.camera_poses(t)[:, :3, 3] - ground.position(t)
    assert ((rel * left).sum(axis=1) < 0).all()                   # behind his right shoulder
    near = np.linalg.norm(office.camera_poses(t)[:, :3, 3] - ground.position(t), axis=1)
    assert (np.linalg.norm(rel, axis=1) > near).all()


def test_the_close_up_looks_at_where_his_face_points_not_his_trunk(office):
    times = office.frame_times(30)
    forward = camera.face_forward(office, times)
    pitch = np.degrees(np.arcsin(forward[:, 1]))
    assert np.median(pitch) < -20                              # he looks down: the close-up sits below his face
    head = base_motion(office, times=times)
    face = head.gaze_rig.look_frames(head.world(), "head")[:, :3, 2]
    assert np.median((face * forward).sum(axis=1)) > np.cos(np.radians(15))


def test_the_procedural_man_keeps_the_body_forward_close_up(tmp_path):
    scene = load_scene(ROOT / "scenes" / "crossing.toml")
    times = scene.frame_times(30)
    root = base_motion(scene, 30).root[:, :3, 2] * np.array([1.0, 0.0, 1.0])
    np.testing.assert_array_equal(camera.face_forward(scene, times), root / np.linalg.norm(root, axis=1, keepdims=True))


def follow_scene(tmp_path, axes_line: str, version: str = ""):
    text = MOCAP_FOLLOW.read_text().replace("../../../scenes/motions/", str(MOCAP.parent / "motions") + "/")
    text = text.replace("[camera]", f"{version}\n[camera]\n{axes_line}", 1)
    text = text.replace('heading_deg = 0.0                        # which way', 'heading_deg = 90.0  # which way')
    path = tmp_path / "follow.toml"
    path.write_text(text)
    return load_scene(path)


@pytest.mark.parametrize("axes_line, version", [('axes = "heading"', ""), ("", "version = 2")])
def test_follow_offsets_in_his_heading_s_axes_keep_the_camera_behind_him(tmp_path, axes_line, version):
    scene = follow_scene(tmp_path, axes_line, version)
    assert scene.camera.axes == "heading"
    t = np.array([0.0])
    ground = motion_source(scene).ground
    h = np.radians(ground.heading_deg(t)[0])
    forward = np.array([np.sin(h), 0.0, np.cos(h)])
    rel = scene.camera_poses(t)[0, :3, 3] - ground.position(t)[0]
    assert rel @ forward == pytest.approx(-1.5, abs=1e-9)        # offset z = -1.5: behind him


def test_follow_offsets_of_a_version_1_scene_stay_in_world_axes(tmp_path):
    scene = follow_scene(tmp_path, "")
    assert scene.camera.axes == "world"
    t = np.array([0.0])
    rel = scene.camera_poses(t)[0, :3, 3] - motion_source(scene).ground.position(t)[0]
    np.testing.assert_allclose(rel, [1.8, 1.6, -1.5], atol=1e-12)


def test_a_bad_version_or_auto_key_names_its_line(tmp_path):
    from gazeiga.errors import SceneError

    path = tmp_path / "bad.toml"
    path.write_text(OFFICE.format(take=BENT).replace('name = "office"', 'name = "office"\nversion = 3'))
    with pytest.raises(SceneError, match=r"bad.toml:3: version: 3 is not a scene format version"):
        load_scene(path)
    path.write_text(OFFICE.format(take=BENT).replace("[character]", '[camera]\nside = "up"\n[character]'))
    with pytest.raises(SceneError, match=r"bad.toml:5: camera.side: must be one of auto, left, right, got 'up'"):
        load_scene(path)
    path.write_text(OFFICE.format(take=BENT).replace("[character]", '[camera]\nmode = "follow"\noffset = [1, 1, 1]\n'
                                                     'look_offset = [0, 1, 2]\nside = "left"\n[character]'))
    with pytest.raises(SceneError, match=r"camera.side: is for mode = \"auto\""):
        load_scene(path)
