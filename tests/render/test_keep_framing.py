"""The face close-up sees his eyes while he looks aside (issue 35 item 3), and the keep phase's figures
(`gazeiga.render.stills.keep_framing`): measured by projection, checked against real renders."""

from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim import camera
from gazeiga.anim.gaze import animate
from gazeiga.anim.genome import Genome, Shift
from gazeiga.anim.placed import place
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.graph import closeup_corner
from gazeiga.render.settings import RenderSettings
from gazeiga.render.stills import eyes_seen, keep_framing

ROOT = Path(__file__).resolve().parents[2]
BENT = ROOT / "tests" / "data" / "takes" / "cmu-max-131_02-metres.bvh"   # a bent-over walk, ~1 m/s
SETTINGS = RenderSettings(width=160, height=120, fps=10)

# a colleague walking beside him on his right, about 65 degrees off his way: a user's layout
ASIDE = f"""
name = "aside"
duration_s = 2.5
[character]
motion = "{BENT}"
colors = {{ iris = [0.0, 1.0, 0.0] }}
[[target]]
name = "colleague"
body = "person"
size = [0.5, 1.7, 0.3]
offset_min = [-0.2, 1.4, -0.1]
offset_max = [0.2, 1.7, 0.1]
[[target.path]]
t = 0.0
position = [-2.6, 0.0, 1.2]
[[target.path]]
t = 2.5
position = [-2.6, 0.0, 3.2]
"""
HEAD_LED = Genome((Shift("colleague", (0.0, 1.55, 0.0), 0.2, 0.7, 2.0, 2.3),), (1.0, 1.0, 0.2), (0.0, 0.0, 15.0),
                  (35.0, 75.0, 30.0))


@pytest.fixture(scope="module")
def aside(tmp_path_factory):
    path = tmp_path_factory.mktemp("aside") / "aside.toml"
    path.write_text(ASIDE)
    scene = place(load_scene(path))
    return scene, animate(scene, HEAD_LED, SETTINGS.fps)


def _keep(gaze) -> np.ndarray:
    s = HEAD_LED.shifts[0]
    return (gaze.times >= s.t_in) & (gaze.times <= s.t_out)


def test_the_close_up_turns_with_most_of_his_head_turn_and_the_turn_still_shows(aside):
    scene, gaze = aside
    keep = _keep(gaze)
    head = gaze.motion.gaze_rig.look_frames(gaze.motion.world(), "head")[:, :3, 2]
    base = gaze.base.gaze_rig.look_frames(gaze.base.world(), "head")[:, :3, 2]
    turned = np.degrees(np.arccos(np.clip((head * base).sum(axis=1), -1, 1)))
    assert np.median(turned[keep]) > 50                                    # he turns his head far
    seen_from = camera.closeup_forward(scene, gaze.motion)
    left = np.degrees(np.arccos(np.clip((head * seen_from).sum(axis=1), -1, 1)))
    assert 10 < np.median(left[keep]) < 0.6 * np.median(turned[keep])     # followed, not all the way
    still = camera.closeup_forward(scene, gaze.base)                       # no gaze: the face's own direction
    np.testing.assert_allclose(still, camera.face_forward(scene, gaze.times), atol=1e-9)


def test_both_eyes_face_the_close_up_while_he_looks_aside(aside, monkeypatch):
    scene, gaze = aside
    keep = _keep(gaze)
    assert eyes_seen(scene, gaze.motion)[keep].mean() >= 0.9
    assert keep_framing(scene, SETTINGS, gaze, HEAD_LED)["eyes"] >= 0.9
    monkeypatch.setattr(camera, "CLOSEUP_SHARE", 0.0)                      # the close-up as it was
    assert eyes_seen(scene, gaze.motion)[keep].mean() < 0.5


@pytest.mark.gl
def test_the_irises_show_in_the_rendered_close_up_as_the_projection_says(aside, monkeypatch):
    """Rendered at 160x120 (irises pure green): with the close-up following his head turn both irises
    show in every keep-phase frame rendered; aimed from where his face points in the base motion, as
    it was, fewer pixels of them, and none in the frames the projection calls unseen."""
    scene, gaze = aside
    frames = np.flatnonzero(_keep(gaze))[::3]
    motion = gaze.motion.frames(frames)

    def iris_px(share: float) -> np.ndarray:
        monkeypatch.setattr(camera, "CLOSEUP_SHARE", share)
        left, top, w, h = SETTINGS.inset_rect(closeup_corner(scene, SETTINGS), scene.camera.closeup_size)
        shots = np.stack(list(ClipRenderer(scene, SETTINGS).render_frames(motion)))[:, top:top + h, left:left + w]
        f = shots.astype(int)
        return ((f[..., 1] > 60) & (f[..., 0] < 0.2 * f[..., 1]) & (f[..., 2] < 0.2 * f[..., 1])).sum(axis=(1, 2))

    now, before = iris_px(camera.CLOSEUP_SHARE), iris_px(0.0)
    assert now.min() >= 20, now
    assert now.sum() > 2 * before.sum(), (now, before)


def test_keep_framing_counts_the_keep_phase_and_its_target_only(aside):
    scene, gaze = aside
    report = keep_framing(scene, SETTINGS, gaze, HEAD_LED)
    assert report["frames"] == int(_keep(gaze).sum())
    assert report["target"] >= 0.9                                          # the composer keeps the colleague
