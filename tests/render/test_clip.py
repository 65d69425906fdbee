"""gazeiga.render: settings, lazy GL import, real OSMesa frames at small sizes, the shader-cache shim."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from gazeiga.anim import geometry
from gazeiga.anim.gaze import animate
from gazeiga.anim.motion import Motion
from gazeiga.anim.placed import place
from gazeiga.errors import RenderError
from gazeiga.formats.genome_json import load_genome
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace
from gazeiga.render import backend
from gazeiga.render import clip as render
from gazeiga.render.settings import RenderSettings

SCENE = ROOT / "scenes" / "crossing.toml"
SMALL = RenderSettings(width=128, height=96, fps=10)
INSET_BORDER_RGB = np.array(render.INSET_BORDER, np.uint8)


@pytest.fixture(scope="module")
def scene():
    return place(load_scene(SCENE))


@pytest.fixture(scope="module")
def base(scene):
    return scene.base_motion(SMALL.fps)


def _gaze_motion(scene, fps, base):
    """The same motion with only head and eyes turned: the demo genome without its chest."""
    g = load_genome(ROOT / "scenes" / "demo-genome.json", GenomeSpace.from_scene(scene))
    g = dataclasses.replace(g, blend=(g.blend[0], g.blend[1], 0.0))
    return animate(scene, g, fps, base=base).motion


def _frames(scene, motion, settings=SMALL, **kwargs) -> np.ndarray:
    return np.stack(list(render.ClipRenderer(scene, settings, **kwargs).render_frames(motion)))


# ------------------------------------------------------------------------------------ without GL

def test_import_does_not_load_opengl():
    code = "import sys, gazeiga.render; print('OpenGL' in sys.modules, 'pyrender' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.split() == ["False", "False"]


@pytest.mark.parametrize("kwargs, word", [({"width": 127}, "width"), ({"height": 0}, "height"),
                                          ({"fps": 0}, "fps"), ({"gl": "glx"}, "osmesa, egl"),
                                          ({"inset": 1}, "inset"), ({"overlay": "lines"}, "none, gaze")])
def test_settings_are_validated(kwargs, word):
    with pytest.raises(RenderError, match=word):
        RenderSettings(**kwargs)


def test_settings_key_names_every_pixel_affecting_setting():
    keys = {RenderSettings(**kw).key() for kw in
            ({}, {"width": 640}, {"height": 480}, {"fps": 25}, {"inset": False}, {"gl": "egl"}, {"overlay": "gaze"})}
    assert len(keys) == 7
    assert RenderSettings().key() == RenderSettings().key()


def test_face_close_up_is_a_square_in_the_bottom_right_corner():
    assert RenderSettings().inset_rect() == (264, 144, 216, 216)        # 0.6 of the height at 480x360
    for settings in (SMALL, RenderSettings(width=640, height=360), RenderSettings(width=320, height=480)):
        left, top, w, h = settings.inset_rect()
        assert (left + w, top + h) == (settings.width, settings.height) and w == h and w % 2 == 0
        assert w <= settings.width // 2


def test_missing_gl_library_is_a_render_error_with_the_fix():
    code = ("import sys; sys.modules['OpenGL'] = None\n"
            "from gazeiga.render import backend\n"
            "from gazeiga.errors import RenderError\n"
            "from gazeiga.cli.common import worded\n"
            "try:\n    backend.load('osmesa')\nexcept RenderError as e:\n    print(worded(e))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert "apt-get install libosmesa6" in out.stdout and "--gl egl" in out.stdout   # as the CLI words it


# ------------------------------------------------------------------------------------------ GL

@pytest.mark.gl
def test_frames_have_the_clip_shape_and_are_not_blank(scene, base):
    frames = _frames(scene, base)
    assert frames.shape == (scene.n_frames(SMALL.fps), SMALL.height, SMALL.width, 3)
    assert frames.dtype == np.uint8
    assert frames.reshape(len(frames), -1).std(axis=1).min() > 10
    left, top, w, h = SMALL.inset_rect()
    assert frames[:, top:top + h, left:].std() > 10          # the face inset is drawn


def man_box(scene, motion, settings, margin_px: int = 3) -> tuple:
    """(x0, y0, x1, y1) px: the box, in every frame of the main view, around his joints and his head."""
    world = motion.world()
    points = np.concatenate([world[:, :, :3, 3], world[:, 4:5, :3, 3] + [0, 0.25, 0]], axis=1)   # + head top
    view = np.linalg.inv(scene.camera_poses(motion.times))
    local = np.einsum("tij,tnj->tni", view[:, :3, :3], points) + view[:, None, :3, 3]
    f = (settings.height / 2) / np.tan(np.radians(scene.camera.yfov_deg) / 2)
    x = settings.width / 2 + f * local[..., 0] / -local[..., 2]
    y = settings.height / 2 - f * local[..., 1] / -local[..., 2]
    pad = margin_px + f * 0.12 / -local[..., 2].max()          # limbs are up to 12 cm thick around the joints
    return (int(x.min() - pad), int(y.min() - pad), int(np.ceil(x.max() + pad)), int(np.ceil(y.max() + pad)))


@pytest.mark.gl
def test_same_motion_same_pixels_and_gaze_changes_only_the_character(scene, base):
    a, a_again = _frames(scene, base), _frames(scene, base)
    assert np.array_equal(a, a_again)
    turned = _gaze_motion(scene, SMALL.fps, base)
    b = _frames(scene, turned)
    left, top, w, h = SMALL.inset_rect()
    inset_diff = np.abs(a[:, top:top + h, left:].astype(int) - b[:, top:top + h, left:]).max(axis=(1, 2, 3))
    assert inset_diff.max() > 60                              # the face turns in the close-up
    assert (inset_diff > 0).sum() >= 5
    # In the main view only pixels around him change: the road, the targets and the sky do not.
    x0, y0, x1, y1 = man_box(scene, turned, SMALL)
    changed = np.abs(a.astype(int) - b).max(axis=(0, 3)) > 0
    changed[top - SMALL.border_px():, left - SMALL.border_px():] = False
    ys, xs = np.nonzero(changed)
    assert len(ys) > 0 and xs.min() >= x0 and xs.max() <= x1 and ys.min() >= y0 and ys.max() <= y1
    assert (x1 - x0) * (y1 - y0) < 0.5 * SMALL.width * SMALL.height   # a real bound, not the whole frame
    # Frames where the gaze has no weight are identical everywhere.
    same = np.all(turned.local == base.local, axis=(1, 2, 3))
    assert same.any() and np.array_equal(a[same], b[same])


@pytest.mark.gl
def test_without_inset_the_corner_shows_the_scene(scene, base):
    one = dataclasses.replace(base, times=base.times[:1], root=base.root[:1], local=base.local[:1])
    with_inset = _frames(scene, one)
    without = _frames(scene, one, dataclasses.replace(SMALL, inset=False))
    left, top, w, h = SMALL.inset_rect()
    b = SMALL.border_px()
    assert not np.array_equal(with_inset[:, top:, left:], without[:, top:, left:])
    assert np.array_equal(with_inset[:, : top - b], without[:, : top - b])          # above the close-up
    assert np.array_equal(with_inset[:, :, : left - b], without[:, :, : left - b])  # left of it
    assert (with_inset[:, top - b:top, left:] == INSET_BORDER_RGB).all()           # its border


def _count_calls(monkeypatch, cls, name):
    calls = []
    original = getattr(cls, name)

    def counting(self, *args, **kwargs):
        calls.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(cls, name, counting)
    return calls


def _programs_compiled_per_frame(scene, base, monkeypatch, cache=None) -> list:
    """How many shader programs each of frames 2-4 compiles; `cache` replaces the renderer's program cache."""
    from pyrender.shader_program import ShaderProgram
    settings = dataclasses.replace(SMALL, inset=False)
    clip = render.ClipRenderer(scene, settings)
    ours = None if cache is None else clip._offscreen.swap_program_cache(cache)
    try:
        frames = clip.render_frames(base)
        compiled = _count_calls(monkeypatch, ShaderProgram, "_add_to_context")
        counts = []
        for _ in range(4):
            next(frames)
            counts.append(len(compiled))
        frames.close()
    finally:
        if ours is not None:
            clip._offscreen.swap_program_cache(ours)
    return np.diff(counts).tolist()


@pytest.mark.gl
def test_shader_programs_are_compiled_once_not_every_frame(scene, base, monkeypatch):
    assert _programs_compiled_per_frame(scene, base, monkeypatch) == [0, 0, 0]


@pytest.mark.gl
def test_a_program_cache_that_misses_is_seen_by_the_compile_count(scene, base, monkeypatch):
    """The negative control of the test above, built here rather than found in a library's bug: a cache
    that never hits compiles programs on every frame, and the count shows it."""
    b = backend.load(SMALL.gl)

    class MissingCache(b.caches["ours"]):
        def get_program(self, *args, **kwargs):
            self._program_cache.clear()          # forget every program: each call compiles anew
            return super().get_program(*args, **kwargs)

    per_frame = _programs_compiled_per_frame(scene, base, monkeypatch, MissingCache())
    assert min(per_frame) > 0


@pytest.mark.gl
def test_scene_graph_is_built_once_and_meshes_uploaded_once(scene, base, monkeypatch):
    backend.load(SMALL.gl)
    from pyrender.primitive import Primitive
    first = render.ClipRenderer(scene, SMALL)
    next(first.render_frames(base))
    uploads = _count_calls(monkeypatch, Primitive, "_add_to_context")
    meshes = set(first._graph.graph.meshes)
    second = render.ClipRenderer(scene, SMALL)               # a new clip of the same scene
    assert second._graph is first._graph and second._offscreen is first._offscreen
    for _ in zip(range(8), second.render_frames(_gaze_motion(scene, SMALL.fps, base))):
        pass
    assert uploads == [] and set(second._graph.graph.meshes) == meshes


@pytest.mark.gl
def test_a_second_backend_in_the_same_process_is_refused(scene):
    backend.load(SMALL.gl)
    with pytest.raises(RenderError, match="separate process"):
        render.ClipRenderer(scene, dataclasses.replace(SMALL, gl="egl"))


@pytest.mark.gl
def test_motion_with_the_wrong_frame_count_is_refused(scene, base, tmp_path):
    with pytest.raises(RenderError, match="frames"):
        render.render_clip(scene, base, dataclasses.replace(SMALL, fps=12), tmp_path / "x.mp4")


@pytest.mark.gl
def test_snapshot_writes_a_png_of_one_frame(scene, base, tmp_path):
    from PIL import Image
    out = render.snapshot(scene, base, SMALL, 20, tmp_path / "shot.png")
    frame = np.asarray(Image.open(out).convert("RGB"))
    assert np.array_equal(frame, _frames(scene, base)[20])


@pytest.mark.gl
def test_render_clip_writes_an_mp4_with_every_frame(scene, base, tmp_path):
    from gazeiga.render import video
    out = render.render_clip(scene, base, SMALL, tmp_path / "clip.mp4")
    decoded = video.read_frames(out)
    assert decoded.shape == (scene.n_frames(SMALL.fps), SMALL.height, SMALL.width, 3)
    assert np.abs(decoded.astype(int) - _frames(scene, base)).mean() < 8    # H.264 is lossy, not wrong


# ------------------------------------------------------------------------ the face close-up (GL)

FULL = RenderSettings()            # the default 480x360: what the visibility goals are about


def _posed(base, k: int, turns: list) -> Motion:
    """Frame k of `base` once per entry of turns: {joint: (yaw, pitch) degrees} added to its pose."""
    local = np.repeat(base.local[k:k + 1], len(turns), axis=0)
    for i, turn in enumerate(turns):
        for joint, (yaw, pitch) in turn.items():
            j = base.skeleton.index(joint)
            local[i, j] = local[i, j] @ geometry.yaw_pitch_rotation(np.radians(yaw), np.radians(pitch))
    return Motion(base.skeleton, np.full(len(turns), base.times[k]), np.repeat(base.root[k:k + 1], len(turns), axis=0),
                  local)


def _close_up(frames: np.ndarray, settings=FULL) -> np.ndarray:
    left, top, w, h = settings.inset_rect()
    return frames[:, top:top + h, left:left + w].astype(int)


@pytest.mark.gl
def test_a_20_degree_eye_turn_is_plain_in_the_close_up(scene):
    base = scene.base_motion(10)
    k = int(np.argmin(np.abs(base.times - 3.0)))                        # waiting at the kerb
    eyes = lambda yaw, pitch: {"eye_l": (yaw, pitch), "eye_r": (yaw, pitch)}   # noqa: E731
    frames = _close_up(_frames(scene, _posed(base, k, [{}, eyes(20, 0), eyes(-20, 0), eyes(0, 20)]), FULL))
    changed = [(np.abs(f - frames[0]).max(axis=-1) > 24).sum() for f in frames[1:]]
    assert min(changed) > 700, changed


@pytest.mark.gl
def test_the_close_up_eyes_show_pupil_iris_and_white_apart(scene):
    """Around each eye at rest: black pupil, brown iris and white sclera, each clearly apart."""
    from gazeiga.render.bodies import GazeigaFace
    from gazeiga.render.graph import INSET_DISTANCE_M, inset_camera_poses, inset_focal_px
    from gazeiga.render.meshes import DEFAULT_COLORS, EYE_RADIUS_M, HEAD_SCALE, head_sphere
    base = scene.base_motion(10)
    one = _posed(base, 0, [{}])
    frame = _frames(scene, one, FULL)[0].astype(int)
    sphere = head_sphere(1.0)
    camera = inset_camera_poses(one, GazeigaFace(1.0, DEFAULT_COLORS).head_spheres(one, one.world()), INSET_DISTANCE_M)[0]
    left, top, w, h = FULL.inset_rect()
    f = inset_focal_px(w, sphere[1], INSET_DISTANCE_M)
    world = one.world()[0]
    for eye in ("eye_l", "eye_r"):
        p = np.linalg.inv(camera) @ np.append(world[one.skeleton.index(eye), :3, 3], 1.0)
        u, v = left + w / 2 + f * p[0] / -p[2], top + h / 2 - f * p[1] / -p[2]
        r_px = f * EYE_RADIUS_M * HEAD_SCALE / -p[2]
        yy, xx = np.mgrid[0:FULL.height, 0:FULL.width]
        disc = frame[np.hypot(xx - u, yy - v) < 0.8 * r_px]                      # (N, 3) around the eye
        pupil = disc.max(axis=1) < 40
        white = disc.min(axis=1) > 190
        iris = (disc[:, 0] > 90) & (disc[:, 0] < 190) & (disc[:, 0] - disc[:, 2] > 40)
        assert pupil.mean() > 0.04 and white.mean() > 0.05 and iris.mean() > 0.15, (pupil.mean(), white.mean(), iris.mean())


@pytest.mark.gl
def test_the_whole_head_stays_in_the_close_up_at_the_scenes_limits(scene):
    """At the corners of the head and chest limits, no hair or skin touches the close-up's top or the upper
    half of its sides (below, his neck may; test_meshes checks every head vertex exactly)."""
    lim = scene.character.limits_deg
    base = scene.base_motion(10)
    turns = [{"chest": (c * lim["chest"], 0), "head": (yaw, pitch)} for c in (-1, 1)
             for yaw, pitch in ((lim["head"], 0), (0, lim["head"]), (0, -lim["head"]), (-lim["head"], -lim["head"]))]
    frames = _close_up(_frames(scene, _posed(base, 30, turns), FULL))
    half = frames.shape[1] // 2
    edges = np.concatenate([frames[:, 0], frames[:, :half, 0], frames[:, :half, -1]], axis=1)   # (T, 2 * side, 3)
    r, g, b = edges[..., 0], edges[..., 1], edges[..., 2]
    warm = (r - b > 30) & (r > g + 8)                                   # skin and hair; not sky, grass, road
    assert not warm.any()
    everywhere = frames.reshape(len(frames), -1, 3)
    head = (everywhere[..., 0] - everywhere[..., 2] > 30) & (everywhere[..., 0] > everywhere[..., 1] + 8)
    assert head.mean(axis=1).min() > 0.1                               # and the head is there, big


@pytest.mark.gl
def test_the_gaze_overlay_draws_only_a_magenta_line_and_only_while_the_gaze_has_weight(scene):
    from gazeiga.render.overlay import GAZE_RGB
    g = load_genome(ROOT / "scenes" / "demo-genome.json", GenomeSpace.from_scene(scene))
    result = animate(scene, g, SMALL.fps)
    plain = _frames(scene, result.motion)
    lined = np.stack(list(render.ClipRenderer(scene, dataclasses.replace(SMALL, overlay="gaze"))
                          .render_frames(result.motion, result)))
    changed = (plain != lined).any(axis=-1)                                  # (T, H, W)
    assert (lined[changed] == GAZE_RGB).all()                                # nothing but the line changes
    on = result.weight > 0
    assert changed[on].any(axis=(1, 2)).all() and not changed[~on].any()
    left, top, w, h = SMALL.inset_rect()
    assert changed[on][:, :top, :left].any() and changed[on][:, top:, left:].any()   # in both views
    with pytest.raises(RenderError, match="needs the gaze"):
        next(render.ClipRenderer(scene, dataclasses.replace(SMALL, overlay="gaze")).render_frames(result.motion))


@pytest.mark.gl
def test_the_lean_draw_loop_draws_what_pyrenders_draws(scene, base):
    """Ours (only the visible meshes, nearest first, a program's lights bound once) against pyrender's own
    draw loop ("pydraw") on the crossing with the close-up, at four times: the same pixels (a dropped mesh, a
    program left without its lights, a light bound for another scene would show; meshes of equal depth may
    draw in either order, and the crossing has none)."""
    motion = base.frames([0, 20, 40, 55])
    ours, theirs = (np.stack(list(render.ClipRenderer(scene, SMALL, pipeline=p).render_frames(motion)))
                    for p in ("ours", "pydraw"))
    assert len(np.unique(ours.reshape(-1, 3), axis=0)) > 50 and np.array_equal(ours, theirs)
