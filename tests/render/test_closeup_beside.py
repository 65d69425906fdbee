"""closeup = "beside": the face close-up in a strip down the frame's right side, the main view narrower
beside it (the frame keeps its size, so both clips of a pair lay out alike). Real OSMesa frames."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import ROOT
from gazeiga.anim.placed import place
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
        beside = place(load_scene(path))
    finally:
        path.unlink()
    return place(load_scene(ROOT / "scenes" / "crossing.toml")), beside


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
    motion = beside.base_motion(SMALL.fps)
    frames = np.stack(list(render.ClipRenderer(beside, SMALL).render_frames(motion)))
    assert frames.shape == (len(motion.times), SMALL.height, SMALL.width, 3)
    left, _, w, _ = SMALL.inset_rect("beside")
    # The main view is the shipped scene's without the close-up, rendered at the narrower width: not cropped.
    narrow = dataclasses.replace(SMALL, width=left, inset=False)
    alone = np.stack(list(render.ClipRenderer(shipped, narrow).render_frames(shipped.base_motion(SMALL.fps))))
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
    over = np.stack(list(render.ClipRenderer(shipped, SMALL).render_frames(shipped.base_motion(SMALL.fps))))
    assert not np.array_equal(over[:, :, left:], frames[:, :, left:])


def test_the_main_views_aspect_is_what_the_strip_leaves_of_the_frame():
    """Camera.main_aspect, the aspect a camera framed from the scene alone has to fit, is the main view's
    at any frame size within its rounding to even pixels."""
    from gazeiga.anim.scene import Camera
    for closeup in ("beside", "bottom-right", "auto", "off"):
        for share in (0.2, 0.45, 0.6, 0.9):
            camera = Camera(np.zeros(3), np.ones(3), 50.0, "auto", closeup=closeup, closeup_size=share)
            for width, height in ((480, 360), (320, 240), (96, 72), (640, 360)):
                s = RenderSettings(width=width, height=height)
                w = s.main_rect(closeup if closeup == "beside" else "bottom-right", share)[2]
                assert camera.main_aspect(width / height) == pytest.approx(w / height, abs=2.0 / height)
    four_three = Camera(np.zeros(3), np.ones(3), 50.0, closeup="beside")
    assert four_three.main_aspect() == pytest.approx(4 / 3 - 0.6)    # 176 of 320 px: narrower than 1:1


@pytest.mark.gl
def test_bench_framing_measures_the_beside_main_view_as_composed(scenes):
    """benchmarks/bench_framing.py with closeup = "beside": the main view counted in the frame's left part,
    as a render of the narrower view alone counts it; nothing hidden; his eyes in the strip."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("bench_framing", ROOT / "benchmarks" / "bench_framing.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    _, beside = scenes
    size, fps = (SMALL.width, SMALL.height), 2.0
    m = bench.measure(beside, size, fps, "none")
    left = SMALL.inset_rect("beside")[0]
    assert m["closeup"] == "beside" and m["main_px"] == left
    assert m["him_hidden"] == 0.0 and all(hidden == 0.0 for _, hidden in m["targets"].values())
    assert m["eyes"] >= 0.9
    # Independently: the coded scene rendered alone at the main view's width (no close-up), where the
    # pedestrian on his far left is out of view most of the clip (the full-width frame shows him).
    coded = bench.coded_scene(beside)
    narrow = RenderSettings(width=left, height=SMALL.height, fps=fps, inset=False)
    motion = coded.base_motion(fps)
    masks = bench.code_masks(np.stack(list(render.ClipRenderer(coded, narrow, body=bench.coded_body(coded))
                                           .render_frames(motion))), (bench.SHIRT, *bench.TARGET_CODES[:3]))
    shown = (masks.sum(axis=(2, 3)) >= bench.MIN_PX).mean(axis=1)
    assert m["him"] == pytest.approx(shown[0], abs=0.1)
    for i, (name, (share, _)) in enumerate(m["targets"].items()):
        assert share == pytest.approx(shown[1 + i], abs=0.1), name
    full = bench.measure(beside.replaced(camera=dataclasses.replace(beside.camera, closeup="bottom-right")),
                         size, fps, "none")
    assert m["targets"]["pedestrian"][0] < full["targets"]["pedestrian"][0] - 0.5
