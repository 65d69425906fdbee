"""closeup = "beside": the face close-up in a strip down the frame's right side, the main view narrower
beside it (the frame keeps its size, so both clips of a pair lay out alike). Real OSMesa frames."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import ROOT
from gazeiga.anim.base import base_motion
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render import clip as render
from gazeiga.render.graph import SKY
from gazeiga.render.settings import RenderSettings

SMALL = RenderSettings(width=128, height=96, fps=5)


@pytest.fixture(scope="module")
def scenes():
    """The crossing as shipped and with its close-up beside (closeup = "beside" in its [camera])."""
    text = (ROOT / "scenes" / "crossing.toml").read_text()
    assert 'mode = "follow"' in text
    path = ROOT / "scenes" / ".test-beside.toml"
    try:
        path.write_text(text.replace('mode = "follow"', 'mode = "follow"\ncloseup = "beside"', 1))
        beside = load_scene(path)
    finally:
        path.unlink()
    return load_scene(ROOT / "scenes" / "crossing.toml"), beside


def test_beside_is_a_strip_right_of_a_narrower_main_view():
    left, top, w, h = SMALL.inset_rect("beside")
    assert (left + w, top, h) == (SMALL.width, 0, SMALL.height) and w == SMALL.inset_rect()[2]
    assert SMALL.main_rect("beside") == (0, 0, left, SMALL.height)
    assert dataclasses.replace(SMALL, inset=False).main_rect("beside") == (0, 0, SMALL.width, SMALL.height)
    assert SMALL.main_rect("bottom-right") == (0, 0, SMALL.width, SMALL.height)


@pytest.mark.gl
def test_beside_frames_show_the_whole_main_view_and_the_face_beside_it(scenes):
    shipped, beside = scenes
    assert beside.camera.closeup == "beside"
    motion = base_motion(beside, SMALL.fps)
    frames = np.stack(list(render.ClipRenderer(beside, SMALL).render_frames(motion)))
    assert frames.shape == (len(motion.times), SMALL.height, SMALL.width, 3)
    left, _, w, _ = SMALL.inset_rect("beside")
    # The main view is the shipped scene's without the close-up, rendered at the narrower width: not cropped.
    narrow = dataclasses.replace(SMALL, width=left, inset=False)
    alone = np.stack(list(render.ClipRenderer(shipped, narrow).render_frames(base_motion(shipped, SMALL.fps))))
    b = SMALL.border_px()
    diff = np.abs(frames[:, :, :left - b].astype(int) - alone[:, :, :left - b].astype(int))
    assert (diff.max(axis=-1) <= 2).mean() > 0.99
    # The strip is his face against the sky in every frame (a quarter of it or more is not sky, some of it
    # skin), and it is not the main view's pixels.
    strip = frames[:, :, left:].astype(int)
    sky = np.abs(strip - np.asarray(SKY) * 255).max(axis=-1) <= 40
    skin = (strip[..., 0] > strip[..., 2] + 40) & (strip[..., 0] > 120)
    assert ((~sky).reshape(len(frames), -1).mean(axis=1) > 0.25).all()
    assert (skin.reshape(len(frames), -1).mean(axis=1) > 0.02).all()
    over = np.stack(list(render.ClipRenderer(shipped, SMALL).render_frames(base_motion(shipped, SMALL.fps))))
    assert not np.array_equal(over[:, :, left:], frames[:, :, left:])
