"""The auto camera's composer (issue 27): it keeps him large where a target would have the camera back
off, composes around the close-up's corner, follows the shape of the view beside a close-up strip, keeps
the side asked for and does not dolly with a hop."""

from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim import camera
from gazeiga.anim.placed import place
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render.graph import closeup_corner
from gazeiga.render.settings import RenderSettings
from gazeiga.render.stills import framing

ROOT = Path(__file__).resolve().parents[2]
TAKES = ROOT / "tests" / "data" / "takes"
HOPS = TAKES / "cmu-mb-01_01.bvh"           # CMU 01_01: he hops forward (his head dips ~0.3 m a hop)
BENT = TAKES / "cmu-max-131_02-metres.bvh"   # CMU 131_02: a bent-over walk
SETTINGS = RenderSettings(width=320, height=240)

TARGET = """
[[target]]
name = "{name}"
body = "{body}"
size = {size}
offset_min = [-0.2, 0.0, -0.2]
offset_max = [0.2, 1.4, 0.2]
[[target.path]]
t = 0.0
position = {start}
[[target.path]]
t = 2.9
position = {end}
"""


def scene(tmp_path, take, *targets, camera_lines=""):
    """A 2.9 s scene over `take` with targets (name, body, size, start, end)."""
    text = f'name = "composed"\nduration_s = 2.9\n[camera]\nmode = "auto"\n{camera_lines}\n[character]\nmotion = "{take}"\n'
    for name, body, size, start, end in targets:
        text += TARGET.format(name=name, body=body, size=size, start=start, end=end)
    path = tmp_path / "composed.toml"
    path.write_text(text)
    return place(load_scene(path))


SIGN = ("sign", "marker", [0.35, 2.2, 0.35], [-2.0, 0.0, 5.0], [-2.0, 0.0, 5.0])
FRIEND = ("friend", "person", [0.5, 1.7, 0.3], [1.8, 0.0, 4.5], [1.8, 0.0, 4.5])
FAR_CAR = ("car", "car", [1.8, 1.45, 4.2], [-40.0, 0.0, 45.0], [-10.0, 0.0, 45.0])   # 45 m ahead, far to his right


def test_a_far_target_is_worth_shrinking_him_to_a_fifth_not_further(tmp_path):
    """The car 40 m to his right fits in the frame with him a fifth of its height (issue 35: a target is
    worth that much of his size); the composer keeps it and the near ones, and him no smaller."""
    s = scene(tmp_path, BENT, SIGN, FRIEND, FAR_CAR)
    times = s.frame_times(10)
    uv, size, inside = camera.screen_points(s, times)
    assert inside[:, :4].all()
    assert size.min() >= 0.19 and np.median(size) < 0.3                     # traded, down to a fifth
    assert inside[:, 4:].mean(axis=0).min() >= 0.9                          # the sign, the friend and the car


def test_a_target_that_needs_him_under_a_fifth_is_let_go(tmp_path):
    """A car 30 m to his right (70 degrees off his way) fits only with him a tenth of the frame high (the
    tightest fit of every target did that): the composer keeps him a third high and lets it go."""
    wide = ("car", "car", [1.8, 1.45, 4.2], [-30.0, 0.0, 8.0], [-30.0, 0.0, 8.0])
    s = scene(tmp_path, BENT, SIGN, FRIEND, wide)
    uv, size, inside = camera.screen_points(s, s.frame_times(10))
    assert inside[:, :4].all() and size.min() >= 0.3
    assert inside[:, 4].mean() >= 0.9 and inside[:, 5].mean() >= 0.9 and inside[:, 6].mean() < 0.5


def test_the_close_up_corner_is_the_one_composed_for_and_hides_none_of_his_face(tmp_path):
    s = scene(tmp_path, BENT, SIGN, FRIEND)
    corner = closeup_corner(s, SETTINGS)
    assert corner == camera.auto_corner(s) and corner.startswith("bottom")
    report = framing(s, SETTINGS)                                           # in view: not under the close-up
    assert report["him"] == 1.0 and min(report["targets"].values()) >= 0.9


def test_beside_frames_the_narrower_view_it_leaves(tmp_path):
    """Beside a close-up strip the main view is taller than wide (0.73:1): framed for it, him and the
    two targets ahead stay in it; framed for 4:3 (as before), the friend fell out of it."""
    ahead = (("sign", "marker", [0.35, 2.2, 0.35], [-1.2, 0.0, 6.0], [-1.2, 0.0, 6.0]),
             ("friend", "person", [0.5, 1.7, 0.3], [1.2, 0.0, 6.0], [1.2, 0.0, 6.0]))
    s = scene(tmp_path, BENT, *ahead, camera_lines='closeup = "beside"')
    aspect = s.camera.main_aspect()
    assert aspect == pytest.approx(4.0 / 3.0 - 0.6)
    times = s.frame_times(10)
    uv, size, inside = camera.screen_points(s, times, aspect)
    assert inside[:, :4].all() and inside[:, 4:].mean(axis=0).min() >= 0.9 and np.median(size) >= 0.25
    (tmp_path / "wide").mkdir()
    wide = scene(tmp_path / "wide", BENT, *ahead)                           # a corner close-up: framed 4:3
    _, _, inside_wide = camera.screen_points(s, times, aspect, poses=wide.camera_poses(times))
    assert inside_wide[:, 4:].mean(axis=0).min() < 0.9


@pytest.mark.parametrize("side, sign", [("left", 1.0), ("right", -1.0)])
def test_a_side_asked_for_is_kept_all_clip(tmp_path, side, sign):
    s = scene(tmp_path, BENT, SIGN, FRIEND, camera_lines=f'side = "{side}"')
    times = s.frame_times(10)
    ground = s.motion_source.ground
    h = np.radians(ground.heading_deg(times))
    left = np.stack([np.cos(h), np.zeros_like(h), -np.sin(h)], axis=1)
    rel = s.camera_poses(times)[:, :3, 3] - ground.position(times)
    assert (sign * (rel * left).sum(axis=1) > 0).all()


def test_the_camera_does_not_dolly_with_his_hops(tmp_path):
    """His head dips and rises with each hop; the camera's distance to him holds (his size is taken over
    the clip), and it only follows him forward."""
    s = scene(tmp_path, HOPS, SIGN, FRIEND)
    times = s.frame_times(30)
    ground = s.motion_source.ground
    distance = np.linalg.norm((s.camera_poses(times)[:, :3, 3] - ground.position(times))[:, [0, 2]], axis=1)
    assert np.ptp(distance) < 0.25
    _, size, inside = camera.screen_points(s, times)
    assert inside[:, :4].all() and np.median(size) >= 0.3


def test_a_characters_own_big_head_is_kept_whole_in_the_frame():
    """The bundled robot's head is 0.63 m across (a man's is 0.28 m): the composer frames the head the
    mesh has, not a man's head on its joints (before: the top of its head out of frame all clip)."""
    from gazeiga.anim.skin import head_points

    scene = place(load_scene(ROOT / "scenes" / "character.toml"))
    source = scene.motion_source
    times = np.arange(0.0, scene.duration_s, 0.25)
    world = scene.sample(times).world()
    poses = camera.main_poses(scene, times)
    whole = []
    for k in range(len(times)):
        head = head_points(source.mesh, source.skeleton, source.rig.index("head"), world[k])
        u, v, depth = camera.project(poses[k], head, scene.camera.yfov_deg, camera.ASPECT)
        whole.append(bool(np.all((depth > 0) & (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1))))
    assert np.mean(whole) >= 0.95, f"its whole head in frame in {np.mean(whole):.0%} of frames"
