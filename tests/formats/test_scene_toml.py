import re

import numpy as np
import pytest

from conftest import CROSSING, ROOT
from gazeiga.anim.placed import place
from gazeiga.errors import Option, SceneError, worded
from gazeiga.formats.scene_toml import load_scene


def test_crossing_scene_has_the_papers_targets(scene):
    assert scene.target_names == ("road_right", "car", "pedestrian")
    assert scene.n_frames(30) == 180 and scene.frame_times(30)[-1] == pytest.approx(179 / 30)
    car = scene.targets[1]
    x = car.pose([0.0, 3.0, 6.0])[:, 0, 3]
    assert x[0] < -30 < 0 < x[2]  # it drives past


def test_the_character_walks_pauses_and_crosses(scene):
    path = scene.character.path
    speed = path.speed(np.array([1.5, 3.5, 5.5]))
    assert speed[0] > 1.0 and speed[1] == pytest.approx(0.0) and speed[2] > 1.0


def test_car_gaze_point_follows_the_car(scene):
    car = scene.targets[scene.target_index("car")]
    p = car.gaze_point(np.array([2.0, 3.0]), (0.0, 1.0, 2.0))
    assert p[1, 0] - p[0, 0] == pytest.approx(10.0)  # 10 m/s along +x
    assert p[0, 1] == pytest.approx(1.0)
    assert p[0, 0] - car.pose([2.0])[0, 0, 3] == pytest.approx(2.0)  # +z of a car heading +x is world +x


def edit(tmp_path, old, new, count=1):
    text = CROSSING.read_text()
    assert old in text, old
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, count))
    return path


BAD = [
    ("duration_s = 6.0", "duration_s = -1", r"duration_s: -1 is out of range"),
    ("duration_s = 6.0", "duration_s = \"six\"", r"duration_s: must be a number"),
    ('name = "crossing"', 'name = "crossing"\ncolour = 3', r"unknown key 'colour'; allowed here"),
    ("yfov_deg = 52.0", "yfov_deg = 52.0\nfov = 3", r"camera.fov: unknown key 'fov'"),
    ('body = "car"', 'body = "truck"', r"target\[1\]\.body: must be one of car, person, .*got 'truck'"),
    ("t = 2.8", "t = 0.0", r"character\.path\[1\]\.t: 0.0 must be later than the previous keyframe"),
    ('name = "pedestrian"', 'name = "car"', r"'car' is used twice"),
    ('name = "pedestrian"', 'name = "Pedestrian X"', r"must be lower-case letters"),
    ("offset_min = [-0.9, 0.0, -2.1]", "offset_min = [5.0, 0.0, -2.1]", r"target\[1\]\.offset_min: \[5.0, 0.0, -2.1\] must be <= offset_max"),
    ("size = [1.8, 1.45, 4.2]", "size = [1.8, 1.45]", r"target\[1\]\.size: must be a list of 3 numbers"),
    ("eye = 45.0, head", "eye = 145.0, head", r"character\.limits_deg\.eye: 145.0 is out of range"),
    ("[camera]", "[kamera]", r"unknown key 'kamera'"),
    ("duration_s = 6.0", "duration_s = 6.0\nduration_s = 7.0", r"invalid TOML"),
    ('mode = "follow"', 'mode = "orbit"', r"camera\.mode: must be one of static, follow.*, got 'orbit'"),
    ("offset = [1.8, 1.6, -1.5]", "position = [1.8, 1.6, -1.5]",
     r"camera\.position: is for mode = \"static\"; a follow camera takes offset and look_offset"),
    ("look_offset = [-2.0, 0.4, 1.0]", "look_offset = [1.8, 1.6, -1.5]", r"camera\.look_offset: must differ from offset"),
    ("offset = [1.8, 1.6, -1.5]", "offset = [1.8, 1.6]", r"camera\.offset: must be a list of 3 numbers"),
    # found by an adversarial pass: each was accepted, and broke later
    ("eye = 45.0, head", "eye = 0.5, head", r"character\.limits_deg\.eye: 0.5 is out of range; allowed: >= 1.0"),
    ("skin = [0.87, 0.70, 0.56]", "skn = [0.0, 1.0, 0.0]", r"character\.colors\.skn: unknown key 'skn'; allowed here: skin"),
    ("position = [0.4, 0.0, -4.5]", "position = [1e300, 0.0, -4.5]",
     r"character\.path\[0\]\.position: \[1e\+300, 0.0, -4.5\] is out of range; each value must be in \[-1000.0, 1000.0\]"),
    ("t = 2.8", "t = 18446744073709551616", r"character\.path\[1\]\.t: 18446744073709551616 is out of range"),
]


@pytest.mark.parametrize("old, new, message", BAD, ids=[m for _, _, m in BAD])
def test_bad_scene_names_file_and_key(tmp_path, old, new, message):
    path = edit(tmp_path, old, new)
    with pytest.raises(SceneError) as err:
        place(load_scene(path))
    text = str(err.value)
    assert text.startswith(str(path) + ":") and "\n" not in text
    assert re.search(message, text), text
    if "[kamera]" not in new and "invalid TOML" not in message:  # the key's own line is named
        original = CROSSING.read_text()
        line = original[: original.index(old)].count("\n") + 1 + new.count("\n")
        assert text.startswith(f"{path}:{line}: "), text


def test_missing_key_and_missing_file(tmp_path):
    path = edit(tmp_path, "duration_s = 6.0\n", "")
    with pytest.raises(SceneError, match=r"bad.toml: missing key 'duration_s'"):
        place(load_scene(path))
    with pytest.raises(SceneError, match=r"cannot read the scene file"):
        place(load_scene(tmp_path / "nope.toml"))


def test_digest_changes_with_the_file(tmp_path, scene):
    path = edit(tmp_path, "yfov_deg = 52.0", "yfov_deg = 53.0")
    assert place(load_scene(path)).digest != scene.digest


def with_camera(tmp_path, camera: str):
    """crossing.toml with its [camera] table replaced by `camera` (TOML lines)."""
    text = CROSSING.read_text()
    start, end = text.index("[camera]"), text.index("[character]")
    path = tmp_path / "camera.toml"
    path.write_text(text[:start] + "[camera]\n" + camera + "\n\n" + text[end:])
    return path


def test_a_follow_camera_keeps_its_offset_from_the_walking_character(scene):
    assert scene.camera.mode == "follow"
    times = np.array([0.0, 1.5, 3.5, 5.9])
    poses = scene.camera_poses(times)
    ground = scene.character.path.position(times)
    offset, look = scene.camera.position, scene.camera.look_at
    np.testing.assert_allclose(poses[:, :3, 3] - ground, np.broadcast_to(offset, (4, 3)), atol=1e-12)
    to_look = ground + look - poses[:, :3, 3]                       # it looks along its -z at the look point
    np.testing.assert_allclose(-poses[:, :3, 2], to_look / np.linalg.norm(to_look, axis=1, keepdims=True), atol=1e-12)
    assert ground[0, 2] < ground[-1, 2] - 5                         # he did walk, and the camera with him


def test_a_static_camera_does_not_move(tmp_path):
    scene = place(load_scene(with_camera(tmp_path, "position = [14.0, 4.6, 2.2]\nlook_at = [-5.0, 0.2, 1.6]")))
    poses = scene.camera_poses(np.array([0.0, 3.0, 5.9]))
    assert scene.camera.mode == "static" and np.array_equal(poses[0], poses[2])
    np.testing.assert_allclose(poses[0, :3, 3], [14.0, 4.6, 2.2])


def test_camera_keys_of_the_other_mode_are_errors_naming_the_line(tmp_path):
    path = with_camera(tmp_path, 'mode = "static"\nposition = [1, 2, 3]\nlook_at = [0, 0, 0]\noffset = [1, 1, 1]')
    with pytest.raises(SceneError, match=r"camera\.toml:11: camera\.offset: is for mode = \"follow\"; "
                                         r"a static camera takes position and look_at"):
        place(load_scene(path))
    path = with_camera(tmp_path, 'mode = "follow"\nlook_offset = [1, 1, 1]')
    with pytest.raises(SceneError, match=r"camera\.toml:7: camera: missing key 'offset'"):
        place(load_scene(path))


def test_an_empty_path_names_the_toml_header_to_write(tmp_path):
    path = edit(tmp_path, "[[target.path]]\nt = 0.0\nposition = [-12.0, 0.0, -0.6]\n", "path = []\n")
    with pytest.raises(SceneError, match=r"target\[0\]\.path: must be one or more \[\[target\.path\]\] tables"):
        place(load_scene(path))


def test_a_clip_needs_two_frames(scene):
    assert scene.too_short(30.0) is None
    why = scene.too_short(0.01)
    assert "gives 0 frame(s)" in worded(why) and "raise fps or" in worded(why) and Option("fps") in why


@pytest.mark.parametrize("name", ["mocap-walk.toml", "character.toml", "crossing.toml"])
def test_a_scene_is_plain_data_and_placing_it_builds_its_base_motion_once(name):
    """Reading holds what the files say (a take or a character as read, where the scene puts it), never
    a placed rig or a motion; `place` builds the character's source once, and its placed scene the base
    motion once per rate, read-only; a second placing is a placed scene of its own (no hidden cache)."""
    import dataclasses

    from gazeiga.anim.character import CharacterSource
    from gazeiga.anim.motion import Motion
    from gazeiga.anim.take import Take, TakeSource

    plain = load_scene(ROOT / "scenes" / name)
    built = (Motion, TakeSource, CharacterSource)
    for holder in (plain, plain.character):
        for field in dataclasses.fields(holder):
            assert not isinstance(getattr(holder, field.name), built), f"{name}: {field.name} holds a built motion"
    assert getattr(plain.character, "take", None) is None or isinstance(plain.character.take, Take)
    scene = place(plain)
    motion = scene.base_motion(30)
    assert scene.base_motion(30) is motion and scene.motion_source is scene.motion_source
    assert len(scene.base_motion(15).times) == len(motion.times) // 2
    assert not motion.local.flags.writeable and not motion.root.flags.writeable
    again = place(plain)
    assert again.motion_source is not scene.motion_source and again.base_motion(30) is not motion
    np.testing.assert_array_equal(again.base_motion(30).local, motion.local)
