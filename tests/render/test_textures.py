"""Base colour textures drawn by the renderer (real OSMesa renders of a synthetic GLB character with a
textured quad, tests/synthetic_gltf.py): the checker's cells where the projection of the skinned quad puts
them, at rest and with the head turned; mipmaps that keep a fine checker far away from aliasing; the
sampler's wrap modes; COLOR_0 x texture."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim.placed import place
from gazeiga.anim.skin import skin_positions
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.settings import RenderSettings
from gazeiga.render.view import View

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_gltf import FACE_PANEL, checker_png, png, sign_target, write_glb  # noqa: E402

SETTINGS = RenderSettings(width=160, height=120, fps=10, inset=False)
GREEN, BLUE, RED = (40, 200, 60), (40, 80, 220), (220, 40, 40)
SCENE = """name = "textured"
duration_s = 1.0
ground = "off"
[camera]
position = [0.0, {y}, {z}]
look_at = [0.0, {y}, 0.0]
yfov_deg = 40.0
closeup = "off"
[character]
mesh = "hero.glb"
clip = "Idle"
eyes = "none"
""" + sign_target()


def _scene(tmp_path, camera=(1.2, 1.3), **panel):
    tmp_path.mkdir(exist_ok=True)
    write_glb(tmp_path / "hero.glb", panel=panel)
    (tmp_path / "s.toml").write_text(SCENE.format(y=camera[0], z=camera[1]))
    return place(load_scene(tmp_path / "s.toml"))


def _render(scene, times) -> tuple:
    """(frames (T, H, W, 3) int, the panel's corners (T, 4, 3) in the world: TL, TR, BL, BR, the main View)."""
    motion = scene.base_motion(SETTINGS.fps).frames(list(times))
    frames = np.stack(list(ClipRenderer(scene, SETTINGS).render_frames(motion))).astype(int)
    panel = next(p for p in scene.motion_source.mesh.skinned if p.name == "panel")
    world = motion.world()
    corners = np.stack([skin_positions(panel, w) for w in world])
    focal = (SETTINGS.height / 2) / np.tan(np.radians(scene.camera.yfov_deg) / 2)
    view = View(scene.camera_poses(motion.times), focal, (SETTINGS.width / 2, SETTINGS.height / 2),
                (0, 0, SETTINGS.width, SETTINGS.height))
    return frames, corners, view


def _at(frame, corners, view, k: int, uv: np.ndarray) -> np.ndarray:
    """(N, 3) the frame's pixels where the panel's points at uv (N, 2) (its u across, v down) project."""
    tl, tr, bl, _ = corners
    points = tl + uv[:, :1] * (tr - tl) + uv[:, 1:] * (bl - tl)
    xy, depth = view.project(points, k)
    assert (depth > 0).all()
    x, y = np.floor(xy).astype(int).T
    return frame[y, x]


def _nearest(pixels: np.ndarray, colours) -> np.ndarray:
    """(N,) index of the colour whose chromaticity (rgb / sum) each pixel's is nearest: lighting scales a
    flat panel's colour, it does not change its chromaticity."""
    chroma = lambda c: np.asarray(c, float) / np.asarray(c, float).sum(axis=-1, keepdims=True)   # noqa: E731
    return np.argmin(np.linalg.norm(chroma(pixels)[:, None] - chroma(colours)[None], axis=2), axis=1)


CELLS = np.array([((c + 0.5) / 4, (r + 0.5) / 4) for r in range(4) for c in range(4)])
EXPECTED = np.array([2 if r == c == 0 else (r + c) % 2 for r in range(4) for c in range(4)])   # red top-left


@pytest.mark.gl
def test_the_checker_is_drawn_where_the_skinned_quad_puts_each_cell(tmp_path):
    """A 4 x 4 checker (its top-left cell red) on his face: every cell's centre has its cell's colour at rest and
    with the head turned by the clip (the skinned vertices move, their UVs stay); a flipped or mirrored image, or
    a texture baked to one colour per vertex, puts the wrong colours there."""
    scene = _scene(tmp_path, camera=(1.6, 1.0), image=checker_png(texels=8), corners=FACE_PANEL, joint=2)
    frames, corners, view = _render(scene, (0, 2))             # t = 0 and 0.2 s: the head 16 deg aside
    assert np.abs(corners[1] - corners[0]).max() > 0.02       # it moved
    for k in range(2):
        got = _nearest(_at(frames[k], corners[k], view, k, CELLS), (GREEN, BLUE, RED))
        assert got.tolist() == EXPECTED.tolist(), (k, got.reshape(4, 4))
    assert not np.array_equal(frames[0], frames[1])


def _spread(scene) -> tuple:
    """(std, mean) of the grey level over the middle of the panel's pixels."""
    frames, corners, view = _render(scene, (0,))
    g = np.linspace(0.2, 0.8, 12)
    pixels = _at(frames[0], corners[0], view, 0, np.array([(u, v) for u in g for v in g]))
    grey = pixels.mean(axis=1)
    return float(grey.std()), float(grey.mean())


@pytest.mark.gl
def test_mipmaps_keep_a_fine_checker_far_away_from_aliasing(tmp_path):
    """A black-and-white checker of one texel a cell, repeated 16 times across the chest's panel seen from 4 m
    (about 80 texels a pixel): with mipmaps (the sampler leaves minFilter to us: trilinear) the pixels are an
    even grey (spread < 6 of 255); sampled without them (minFilter NEAREST, as a file may ask) they alias into
    noise (spread > 40). The measure: the standard deviation of the panel's pixels."""
    image = png(np.repeat((np.add.outer(np.arange(64), np.arange(64)) % 2 * 255)[..., None], 3, axis=2))
    kw = dict(image=image, uv_max=(16.0, 16.0))
    mip_std, mip_mean = _spread(_scene(tmp_path / "mip", camera=(1.2, 4.0), **kw))
    raw_std, _ = _spread(_scene(tmp_path / "raw", camera=(1.2, 4.0), sampler={"minFilter": 9728}, **kw))
    assert mip_std < 6 < 40 < raw_std, (mip_std, raw_std)
    assert 60 < mip_mean < 200                                   # grey: the texels' mean, lit


@pytest.mark.gl
@pytest.mark.parametrize("wrap,want", [(10497, "RBRB"), (33071, "RBBB"), (33648, "RBBR")])
def test_the_samplers_wrap_mode(tmp_path, wrap, want):
    """A 2-texel image (red | blue), nearest magnification, UVs to u = 2 across the panel: repeat, clamp to
    edge and mirrored repeat each give their own four quarters."""
    image = png(np.array([[RED, BLUE]], np.uint8))
    scene = _scene(tmp_path, image=image, uv_max=(2.0, 1.0), sampler={"magFilter": 9728, "wrapS": wrap})
    frames, corners, view = _render(scene, (0,))
    quarters = np.array([(0.125 + q / 4, 0.5) for q in range(4)])
    got = "".join("RB"[i] for i in _nearest(_at(frames[0], corners[0], view, 0, quarters), (RED, BLUE)))
    assert got == want


@pytest.mark.gl
def test_vertex_colours_multiply_the_texture(tmp_path):
    """COLOR_0 (1, 0.25, 1) on the panel: each cell's green channel is 0.25^(1/2.2) of the uncoloured render's
    (the colour is gamma-encoded with the light), red and blue unchanged, and the checker still shows."""
    image = checker_png(texels=8, colours=((220, 220, 220), (120, 200, 240)), corner=None)
    plain = _render(_scene(tmp_path / "plain", image=image), (0,))
    tinted = _render(_scene(tmp_path / "tinted", image=image, colors=np.tile([1.0, 0.25, 1.0], (4, 1))), (0,))
    a, b = (_at(f[0], c[0], v, 0, CELLS).astype(float) for f, c, v in (plain, tinted))
    ratio = b / a
    np.testing.assert_allclose(ratio[:, [0, 2]], 1.0, atol=0.05)
    np.testing.assert_allclose(ratio[:, 1], 0.25 ** (1 / 2.2), atol=0.05)
    odd = EXPECTED % 2 == 1
    assert np.abs(b[odd].mean(axis=0) - b[~odd].mean(axis=0)).max() > 30    # the two cells' colours differ


@pytest.mark.gl
def test_a_textured_part_is_drawn_by_the_textured_lambert_variant(tmp_path):
    """The speed of the Lambert path: the textured primitive's program is gazeiga_lambert with its
    HAS_BASE_COLOR_TEX variant, and no primitive fell back to pyrender's PBR mesh shader."""
    scene = _scene(tmp_path)
    clip = ClipRenderer(scene, SETTINGS)
    next(clip.render_frames(scene.base_motion(SETTINGS.fps).frames([0])))
    keys = clip._offscreen._r._renderer._program_cache._program_cache.keys()
    ours = [dict(k[3]) for k in keys if k[0] == "gazeiga_lambert.vert"]
    assert any("HAS_BASE_COLOR_TEX" in d and "TEXCOORD_0_LOC" in d for d in ours)
    assert any("HAS_BASE_COLOR_TEX" not in d for d in ours) and not any(k[0] == "mesh.vert" for k in keys)
