"""gazeiga.render: settings, lazy GL import, real OSMesa frames at small sizes, the shader-cache shim."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from gazeiga.anim.gaze import animate
from gazeiga.anim.motion import character_motion
from gazeiga.errors import RenderError
from gazeiga.formats.genome_json import load_genome
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace
from gazeiga.render import backend
from gazeiga.render import clip as render
from gazeiga.render.settings import RenderSettings

SCENE = ROOT / "scenes" / "crossing.toml"
SMALL = RenderSettings(width=128, height=96, fps=10)


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


@pytest.fixture(scope="module")
def base(scene):
    return character_motion(scene, SMALL.fps)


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
                                          ({"inset": 1}, "inset")])
def test_settings_are_validated(kwargs, word):
    with pytest.raises(RenderError, match=word):
        RenderSettings(**kwargs)


def test_settings_key_names_every_pixel_affecting_setting():
    keys = {RenderSettings(**kw).key() for kw in
            ({}, {"width": 640}, {"height": 480}, {"fps": 25}, {"inset": False}, {"gl": "egl"})}
    assert len(keys) == 6
    assert RenderSettings().key() == RenderSettings().key()


def test_inset_rect_is_a_third_of_the_width_in_the_top_right_corner():
    assert RenderSettings().inset_rect() == (320, 0, 160, 120)
    left, top, w, h = SMALL.inset_rect()
    assert left + w == SMALL.width and top == 0 and w % 2 == 0 and h % 2 == 0


def test_missing_gl_library_is_a_render_error_with_the_fix():
    code = ("import sys; sys.modules['OpenGL'] = None\n"
            "from gazeiga.render import backend\n"
            "from gazeiga.errors import RenderError\n"
            "try:\n    backend.load('osmesa')\nexcept RenderError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert "apt-get install libosmesa6" in out.stdout and "--gl egl" in out.stdout


# ------------------------------------------------------------------------------------------ GL

@pytest.mark.gl
def test_frames_have_the_clip_shape_and_are_not_blank(scene, base):
    frames = _frames(scene, base)
    assert frames.shape == (scene.n_frames(SMALL.fps), SMALL.height, SMALL.width, 3)
    assert frames.dtype == np.uint8
    assert frames.reshape(len(frames), -1).std(axis=1).min() > 10
    left, top, w, h = SMALL.inset_rect()
    assert frames[:, top:top + h, left:].std() > 10          # the face inset is drawn


@pytest.mark.gl
def test_same_motion_same_pixels_and_gaze_changes_only_the_character(scene, base):
    a, a_again = _frames(scene, base), _frames(scene, base)
    assert np.array_equal(a, a_again)
    turned = _gaze_motion(scene, SMALL.fps, base)
    b = _frames(scene, turned)
    left, top, w, h = SMALL.inset_rect()
    inset_diff = np.abs(a[:, top:top + h, left:].astype(int) - b[:, top:top + h, left:]).max(axis=(1, 2, 3))
    assert inset_diff.max() > 60                              # the face turns in the inset
    assert (inset_diff > 0).sum() >= 5
    # The man stays right of the first third of the main view: that third (road, pedestrian, car) is untouched.
    assert np.array_equal(a[:, :, : SMALL.width // 3], b[:, :, : SMALL.width // 3])
    # Frames where the gaze has no weight are identical everywhere.
    same = np.all(turned.local == base.local, axis=(1, 2, 3))
    assert same.any() and np.array_equal(a[same], b[same])


@pytest.mark.gl
def test_without_inset_the_corner_shows_the_scene(scene, base):
    one = dataclasses.replace(base, times=base.times[:1], root=base.root[:1], local=base.local[:1])
    with_inset = _frames(scene, one)
    without = _frames(scene, one, dataclasses.replace(SMALL, inset=False))
    left, top, w, h = SMALL.inset_rect()
    assert not np.array_equal(with_inset[:, top:top + h, left:], without[:, top:top + h, left:])
    assert np.array_equal(with_inset[:, h + 2:, : left - 2], without[:, h + 2:, : left - 2])


def _count_calls(monkeypatch, cls, name):
    calls = []
    original = getattr(cls, name)

    def counting(self, *args, **kwargs):
        calls.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(cls, name, counting)
    return calls


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["ours", "stock"])
def test_shader_programs_are_compiled_once_not_every_frame(scene, base, monkeypatch, pipeline):
    backend.load(SMALL.gl)
    from pyrender.shader_program import ShaderProgram
    settings = dataclasses.replace(SMALL, inset=False)
    frames = render.ClipRenderer(scene, settings, pipeline=pipeline).render_frames(base)
    compiled = _count_calls(monkeypatch, ShaderProgram, "_add_to_context")
    counts = []
    for _ in range(4):
        next(frames)
        counts.append(len(compiled))
    frames.close()
    new_per_frame = np.diff(counts)
    if pipeline == "ours":
        assert new_per_frame.tolist() == [0, 0, 0]       # constant after the first frame
    else:                                                # pyrender as installed under OSMesa: it grows,
        assert new_per_frame.min() > 0                   # which shows this test can fail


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

