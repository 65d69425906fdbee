"""Static meshes regrouped for drawing: merged by texture and level of detail, then split in space into
chunks of at most MAX_TRIANGLES, so that the views' sphere test skips what a camera cannot see and a
set of many small objects costs a few draw calls. Plain numpy: no GL.

Why: llvmpipe spends ~0.3 us a triangle on geometry whatever is visible, and a set's big meshes (a
200 m ground, a block of buildings) straddle the view, so culling whole meshes drew 40-48% of a 114k
triangle set while 15% of its triangles were in view (benchmarks/textured_set.py in the crossing).
"""

from __future__ import annotations

import numpy as np

from gazeiga.render.bodies import BodyMesh
from gazeiga.render.meshes import merge_parts

MAX_TRIANGLES = 1024          # with batches (a draw a texture) the set cost 48.7-50.6 CPU ms a frame in chunks of 1024, 2048:
                              # 54.5-55.7, 512: 66.5-71.3, 4096: 57.3-59.4 (benchmarks/README.md)


def chunks(meshes, max_triangles: int = MAX_TRIANGLES) -> list:
    """[BodyMesh] of the static `meshes` (BodyMesh, in world metres, posed by the identity), each group of
    one texture and lod merged, its triangles parted by the axis their face looks along most (+x, -x, ... -z:
    so a chunk faces one way and `normal_cone` can tell when a camera sees only its back) and split at the
    median of their centres along the longest axis of their box until a chunk holds at most max_triangles.
    Deterministic (stable sorts)."""
    groups: dict = {}                      # (texture, lod) -> meshes, in order (a texture by its object)
    for m in meshes:
        if m.dynamic:
            raise ValueError(f"mesh {m.name!r} is dynamic: only static meshes are chunked")
        groups.setdefault((m.texture, m.lod), []).append(m)
    out = []
    for (texture, lod), group in groups.items():
        positions, normals, colours, uv, faces = _merged(group, texture is not None)
        centres = positions[faces].mean(axis=1)
        facing = _facing(positions, faces)
        parts = [t for side in range(6) for t in _split(centres, max_triangles, np.flatnonzero(facing == side))]
        for k, triangles in enumerate(parts):
            used, local = np.unique(faces[triangles], return_inverse=True)
            part = (positions[used], normals[used], colours[used], local.reshape(-1, 3))
            out.append(BodyMesh(part, lod=lod, name=f"{group[0].name}+{len(group) - 1}#{k}",
                                uv=None if uv is None else uv[used], texture=texture))
    return out


def _merged(group: list, textured: bool) -> tuple:
    """positions, normals, RGBA colours, uv (or None) and faces of meshes merged into one."""
    rgba = [(p, n, c if c.shape[1] == 4 else np.concatenate([c, np.ones((len(c), 1))], axis=1), f)
            for p, n, c, f in (m.part for m in group)]
    positions, normals, colours, faces = merge_parts(rgba)
    return positions, normals, colours, np.concatenate([m.uv for m in group]) if textured else None, faces


def normal_cone(part: tuple) -> tuple:
    """(axis (3,), half angle rad) of a cone holding every face normal of the part (positions, normals, colours,
    faces) by its winding, which is what GL culls by; half angle pi: no cone (faces every way, or none)."""
    positions, faces = part[0], np.asarray(part[3])
    n = np.cross(positions[faces[:, 1]] - positions[faces[:, 0]], positions[faces[:, 2]] - positions[faces[:, 0]])
    n = n[np.linalg.norm(n, axis=1) > 0]
    if not len(n):
        return np.zeros(3), np.pi
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    axis = n.sum(axis=0)
    if np.linalg.norm(axis) < 1e-9:
        return np.zeros(3), np.pi
    axis /= np.linalg.norm(axis)
    return axis, float(np.arccos(np.clip(n @ axis, -1.0, 1.0)).max())


def _facing(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) 0..5: the axis and sign (+x -x +y -y +z -z) each triangle's winding normal is longest along."""
    n = np.cross(positions[faces[:, 1]] - positions[faces[:, 0]], positions[faces[:, 2]] - positions[faces[:, 0]])
    axis = np.argmax(np.abs(n), axis=1)
    return 2 * axis + (n[np.arange(len(n)), axis] < 0)


def _split(centres: np.ndarray, max_n: int, index: np.ndarray | None = None) -> list:
    """[triangle indices] (of `index`, default all) of at most max_n each, none empty: halved at the median along
    the longest side of their box."""
    index = np.arange(len(centres)) if index is None else index
    out, stack = [], [index] if len(index) else []
    while stack:
        index = stack.pop()
        if len(index) <= max_n:
            out.append(index)
            continue
        c = centres[index]
        order = np.argsort(c[:, np.argmax(np.ptp(c, axis=0))], kind="stable")
        half = len(index) // 2
        stack += [index[order[half:]], index[order[:half]]]
    return out
