"""gazeiga.render.chunks: static meshes merged by texture and lod and split in space keep every triangle (the
same world triangles, colours and UVs), hold at most the limit each, are compact (a camera's sphere test can
skip them) and come out the same every time."""

from __future__ import annotations

import numpy as np
import pytest

from gazeiga.anim.skin import Texture
from gazeiga.render.bodies import BodyMesh
from gazeiga.render.chunks import chunks


def _grid(x0: float, n: int, texture=None, lod="all", seed=0) -> BodyMesh:
    """A ground strip of n x n quads from x0 (10 m a side) with random colours and UVs."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 10.0, n + 1)
    x, z = np.meshgrid(s + x0, s, indexing="ij")
    positions = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    k = (i * (n + 1) + j).ravel()
    faces = np.concatenate([np.stack([k, k + 1, k + n + 1], 1), np.stack([k + 1, k + n + 2, k + n + 1], 1)])
    part = (positions, np.tile([0.0, 1.0, 0.0], (len(positions), 1)), rng.random((len(positions), 3)), faces)
    uv = rng.random((len(positions), 2)) if texture is not None else None
    return BodyMesh(part, lod=lod, name=f"g{x0}", uv=uv, texture=texture)


def _triangles(meshes, texture, lod) -> np.ndarray:
    """Each triangle of the meshes of one texture and lod as a sorted row of its corners' position, colour, uv."""
    rows = []
    for m in meshes:
        if m.texture is not texture or m.lod != lod:
            continue
        p, _, c, f = m.part
        c = c[:, :3]
        uv = m.uv if m.uv is not None else np.zeros((len(p), 2))
        corners = np.concatenate([p, c, uv], axis=1)[f]                    # (F, 3, 8)
        rows.append(corners.reshape(len(f), -1))
    out = np.concatenate(rows).round(9)
    return out[np.lexsort(out.T[::-1])]


def test_chunks_keep_every_triangle_and_split_by_texture_lod_and_space():
    brick, stone = Texture(np.zeros((2, 2, 4), np.uint8)), Texture(np.ones((2, 2, 4), np.uint8))
    meshes = [_grid(0.0, 20, brick, seed=1), _grid(10.0, 20, brick, seed=2), _grid(20.0, 8, stone, seed=3),
              _grid(30.0, 8, None, seed=4), _grid(40.0, 8, brick, lod="main", seed=5)]
    out = chunks(meshes, max_triangles=300)
    assert all(len(m.part[3]) <= 300 for m in out) and not any(m.dynamic for m in out)
    for texture, lod in ((brick, "all"), (stone, "all"), (None, "all"), (brick, "main")):
        np.testing.assert_array_equal(_triangles(out, texture, lod), _triangles(meshes, texture, lod))
        assert all(m.part[2].shape[1] == 4 for m in out)                     # RGBA
    brick_all = [m for m in out if m.texture is brick and m.lod == "all"]
    assert len(brick_all) == 8                                     # 1600 triangles halved three times
    for m in brick_all:                                            # compact: a 5 x 5 m patch of the 20 x 10 m
        extent = np.ptp(m.part[0], axis=0)
        assert extent[0] <= 5.0 + 1e-9 and extent[2] <= 5.0 + 1e-9
    again = chunks(meshes, max_triangles=300)
    assert all(np.array_equal(a.part[3], b.part[3]) and np.array_equal(a.part[0], b.part[0]) for a, b in zip(out, again))


def test_only_static_meshes_are_chunked():
    moving = BodyMesh(_grid(0.0, 2).part, dynamic=True, name="skin")
    with pytest.raises(ValueError, match="'skin' is dynamic"):
        chunks([moving])


def test_chunks_face_one_way_and_a_camera_behind_them_skips_them():
    """A closed box's chunks each face one way (a cone of half angle 0 around its side's normal by winding);
    back_facing is True exactly for the sides whose back the eye sees (planting a flipped sign or a cone
    that ignores the sphere's radius fails), and a grid seen edge-on or from its front is never skipped."""
    from gazeiga.render.chunks import normal_cone
    from gazeiga.render.graph import back_facing

    s = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])   # corner k = 4x + 2y + z
    quads = {(1, 0, 0): (4, 6, 7, 5), (-1, 0, 0): (0, 1, 3, 2), (0, 1, 0): (2, 3, 7, 6), (0, -1, 0): (0, 4, 5, 1),
             (0, 0, 1): (1, 5, 7, 3), (0, 0, -1): (0, 2, 6, 4)}     # counter-clockwise seen from outside
    faces = np.array([t for a, b, c, d in quads.values() for t in ((a, b, c), (a, c, d))])
    box = BodyMesh((s, np.zeros_like(s), np.ones((8, 3)), faces))
    out = chunks([box], max_triangles=100)
    assert len(out) == 6
    cones = [normal_cone(m.part) for m in out]
    axes = {tuple(np.round(a).astype(int)) for a, _ in cones}
    assert axes == set(quads) and all(h < 1e-6 for _, h in cones)
    axis, half = np.array([a for a, _ in cones]), np.array([h for _, h in cones])
    spheres = np.array([[*m.part[0].mean(axis=0), 0.71] for m in out])[None]        # (1, 6, 4)
    eye = np.eye(4)
    eye[:3, 3] = (3.0, 0.5, 0.5)                                                    # out along +x
    skipped = back_facing(axis, half, spheres, eye[None])[0]
    # From +x: the -x side is seen from its back; the +x side from its front; the other four have the eye
    # between their plane and the opposite side's, but their spheres reach past it, so they are kept.
    assert [bool(v) for v in skipped] == [tuple(np.round(a).astype(int)) == (-1, 0, 0) for a in axis], skipped
    far = eye.copy()
    far[:3, 3] = (0.5, 0.5, 40.0)                                                   # far out along +z
    skipped = back_facing(axis, half, spheres, far[None])[0]
    assert [bool(v) for v in skipped] == [tuple(np.round(a).astype(int)) == (0, 0, -1) for a in axis]
    axis, half = normal_cone(_grid(0.0, 4).part)
    assert np.allclose(np.abs(axis), [0, 1, 0]) and half < 1e-6
