"""Meshes of everything gazeiga draws, as plain arrays (numpy + trimesh, no GL): the character and
pedestrian (one rigid part per joint), cars, markers, and the static props merged into one part.

A part is an indexed mesh in some joint's or object's frame: positions (N, 3), normals (N, 3),
rgb (N, 3), faces (F, 3). Smooth parts share vertices; flat ones get three vertices per face.
"""

from __future__ import annotations

import numpy as np
import trimesh

from gazeiga.anim import geometry
from gazeiga.anim.motion import humanoid

DEFAULT_COLORS = {"skin": (0.87, 0.70, 0.56), "shirt": (0.22, 0.42, 0.72), "trousers": (0.20, 0.20, 0.24),
                  "hair": (0.15, 0.10, 0.07), "shoes": (0.08, 0.08, 0.09), "sclera": (1.0, 1.0, 1.0),
                  "iris": (0.22, 0.13, 0.06), "pupil": (0.0, 0.0, 0.0), "lips": (0.62, 0.32, 0.30)}


def _part(mesh: trimesh.Trimesh, rgb, smooth: bool) -> tuple:
    if smooth:  # area-weighted vertex normals (trimesh's own need scipy)
        weighted = mesh.face_normals * mesh.area_faces[:, None]
        summed = np.zeros_like(mesh.vertices)
        for corner in range(3):
            np.add.at(summed, mesh.faces[:, corner], weighted)
        positions, faces = mesh.vertices, mesh.faces
        normals = summed / np.linalg.norm(summed, axis=1, keepdims=True)
    else:
        positions = mesh.vertices[mesh.faces].reshape(-1, 3)
        normals = np.repeat(mesh.face_normals, 3, axis=0)
        faces = np.arange(len(positions)).reshape(-1, 3)
    return positions, normals, np.broadcast_to(np.asarray(rgb, float), positions.shape), faces


def box_part(size, centre, rgb) -> tuple:
    """A flat-shaded box of `size` (3,) m centred at `centre` (3,)."""
    return _part(trimesh.creation.box(extents=size, transform=geometry.rigid(np.eye(3), centre)), rgb, False)


def _ellipsoid(radii, centre, rgb, subdivisions: int = 2) -> tuple:
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    m.apply_transform(geometry.rigid(np.diag(radii), centre))
    return _part(m, rgb, True)


def _limb(p0, p1, radius: float, rgb, sections: int = 8) -> tuple:
    """A capsule from p0 to p1 (its axis is trimesh's z)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    z = axis / length
    x = np.cross([0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    rotation = np.stack([x, np.cross(z, x), z], axis=1)
    m = trimesh.creation.capsule(height=max(length - 2 * radius, 1e-3), radius=radius,
                                 count=[sections, sections])
    m.apply_transform(geometry.rigid(rotation, (p0 + p1) / 2))
    return _part(m, rgb, True)


def _wheel(centre, radius: float, width: float, rgb) -> tuple:
    m = trimesh.creation.cylinder(radius=radius, height=width, sections=14)
    m.apply_transform(geometry.rigid(geometry.rot_y(np.pi / 2), centre))
    return _part(m, rgb, False)


def _merge(parts: list) -> tuple:
    starts = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    return (*(np.concatenate([p[i] for p in parts]) for i in range(3)),
            np.concatenate([p[3] + start for p, start in zip(parts, starts)]))


def _eye_parts(s: float, colors: dict, centre=(0.0, 0.0, 0.0), detail: int = 1) -> list:
    """Sclera ball with iris and pupil disks on its +z (where the eye points). Radius 21 mm: bigger than
    life, so gaze reads at 480x360."""
    r, c = 0.021 * s, np.asarray(centre, float)
    return [_ellipsoid((r, r, r), c, colors["sclera"], 2 + detail),
            _ellipsoid((0.56 * r, 0.56 * r, 0.2 * r), c + (0, 0, 0.9 * r), colors["iris"], 1 + detail),
            _ellipsoid((0.28 * r, 0.28 * r, 0.1 * r), c + (0, 0, 1.05 * r), colors["pupil"], 1)]


def humanoid_parts(s: float, colors: dict, *, eyes_in_head: bool = False, detail: int = 1) -> dict:
    """joint name -> part (in that joint's frame) for a humanoid scaled by s = height / 1.75 m.
    detail 1 for the character (seen close up in the inset), 0 for far figures."""
    c, n = colors, 1 + detail
    head = [_ellipsoid((0.080 * s, 0.110 * s, 0.098 * s), (0, 0.095 * s, 0.005 * s), c["skin"], n + 1),
            _ellipsoid((0.086 * s, 0.095 * s, 0.100 * s), (0, 0.125 * s, -0.014 * s), c["hair"], n + 1),
            box_part((0.026 * s, 0.048 * s, 0.045 * s), (0, 0.058 * s, 0.104 * s), np.asarray(c["skin"]) * 0.88),
            box_part((0.036 * s, 0.009 * s, 0.012 * s), (0.035 * s, 0.113 * s, 0.096 * s), c["hair"]),
            box_part((0.036 * s, 0.009 * s, 0.012 * s), (-0.035 * s, 0.113 * s, 0.096 * s), c["hair"]),
            box_part((0.040 * s, 0.009 * s, 0.012 * s), (0, 0.028 * s, 0.087 * s), c["lips"]),
            box_part((0.022 * s, 0.05 * s, 0.03 * s), (0.080 * s, 0.085 * s, 0.0), c["skin"]),
            box_part((0.022 * s, 0.05 * s, 0.03 * s), (-0.080 * s, 0.085 * s, 0.0), c["skin"])]
    sections = 6 + 4 * detail
    parts = {
        "pelvis": [box_part((0.33 * s, 0.18 * s, 0.20 * s), (0, -0.02 * s, 0), c["trousers"])],
        "spine": [box_part((0.30 * s, 0.24 * s, 0.185 * s), (0, 0.10 * s, 0), c["shirt"])],
        "chest": [box_part((0.37 * s, 0.22 * s, 0.21 * s), (0, 0.09 * s, 0), c["shirt"]),
                  _ellipsoid((0.065 * s, 0.06 * s, 0.075 * s), (0.17 * s, 0.15 * s, 0), c["shirt"], n),
                  _ellipsoid((0.065 * s, 0.06 * s, 0.075 * s), (-0.17 * s, 0.15 * s, 0), c["shirt"], n),
                  _limb((0, 0.17 * s, 0), (0, 0.31 * s, 0.01 * s), 0.045 * s, c["skin"], sections)],
        "head": head,
    }
    for side in ("l", "r"):
        parts[f"shoulder_{side}"] = [_limb((0, 0, 0), (0, -0.28 * s, 0), 0.052 * s, c["shirt"], sections)]
        parts[f"elbow_{side}"] = [_limb((0, 0, 0), (0, -0.25 * s, 0), 0.042 * s, c["skin"], sections),
                                  _ellipsoid((0.025 * s, 0.055 * s, 0.045 * s), (0, -0.31 * s, 0), c["skin"], n)]
        parts[f"hip_{side}"] = [_limb((0, 0.02 * s, 0), (0, -0.43 * s, 0), 0.072 * s, c["trousers"], sections)]
        parts[f"knee_{side}"] = [_limb((0, 0, 0), (0, -0.42 * s, 0), 0.056 * s, c["trousers"], sections)]
        parts[f"ankle_{side}"] = [box_part((0.10 * s, 0.07 * s, 0.25 * s), (0, -0.025 * s, 0.05 * s), c["shoes"])]
    sk = humanoid(1.75 * s)
    for eye in ("eye_l", "eye_r"):
        if eyes_in_head:
            head.extend(_eye_parts(s, c, sk.offsets[sk.index(eye)], detail))
        else:
            parts[eye] = _eye_parts(s, c, detail=detail)
    return {joint: _merge(p) for joint, p in parts.items()}


def car_part(size, rgb) -> tuple:
    """A car in its own frame (it faces +z, wheels on y = 0): body, cabin, windows, wheels, lights."""
    w, h, l = (float(v) for v in size)
    r = 0.22 * h
    rgb = np.asarray(rgb, float)
    glass = (0.16, 0.20, 0.26)
    cabin_l, cabin_z, body_top = 0.50 * l, -0.06 * l, 0.55 * h
    parts = [box_part((w, body_top - 0.6 * r, l), (0, (body_top + 0.6 * r) / 2, 0), rgb),
             box_part((0.86 * w, h - body_top, cabin_l), (0, (h + body_top) / 2, cabin_z), rgb * 0.92),
             box_part((0.80 * w, 0.72 * (h - body_top), cabin_l + 0.02), (0, body_top + 0.45 * (h - body_top), cabin_z), glass),
             box_part((0.86 * w + 0.02, 0.62 * (h - body_top), 0.85 * cabin_l), (0, body_top + 0.45 * (h - body_top), cabin_z), glass),
             box_part((0.18 * w, 0.08 * h, 0.02), (0.33 * w, 0.45 * h, l / 2), (1.0, 0.97, 0.8)),
             box_part((0.18 * w, 0.08 * h, 0.02), (-0.33 * w, 0.45 * h, l / 2), (1.0, 0.97, 0.8)),
             box_part((0.18 * w, 0.07 * h, 0.02), (0.33 * w, 0.45 * h, -l / 2), (0.7, 0.05, 0.05)),
             box_part((0.18 * w, 0.07 * h, 0.02), (-0.33 * w, 0.45 * h, -l / 2), (0.7, 0.05, 0.05))]
    for x in (-1, 1):
        for z in (-1, 1):
            parts.append(_wheel((x * (w / 2 - 0.09), r, z * 0.32 * l), r, 0.2, (0.05, 0.05, 0.05)))
    return _merge(parts)


def marker_part(size, rgb) -> tuple:
    """A post with a sign board on top, facing +z; `size` is its (width, height, depth)."""
    w, h, d = (float(v) for v in size)
    rgb = np.asarray(rgb, float)
    board_h = 0.25 * h
    return _merge([box_part((0.35 * w, h - board_h / 2, 0.35 * d), (0, (h - board_h / 2) / 2, 0), rgb * 0.8),
                   box_part((1.8 * w, board_h, 0.15 * d), (0, h - board_h / 2, 0), rgb),
                   box_part((1.8 * w + 0.01, 0.18 * board_h, 0.15 * d + 0.01), (0, h - board_h / 2, 0), (0.1, 0.1, 0.1)),
                   box_part((1.2 * w, 0.06 * h, 1.2 * d), (0, 0.03 * h, 0), (0.35, 0.35, 0.35))])


def static_part(scene) -> tuple:
    """Every prop of the scene plus a large ground plane, in world coordinates, as one part.

    Drawn in one call in index order, so the highest surfaces come first: the depth test then
    rejects the hidden fragments of the road and ground under them before they are shaded (software
    GL spends most of a frame shading these big surfaces)."""
    parts = []
    for p in sorted(scene.props, key=lambda p: -(p.position[1] + p.size[1] / 2)):
        m = trimesh.creation.box(extents=p.size)
        m.apply_transform(geometry.rigid(geometry.rot_y(np.radians(p.heading_deg)), p.position))
        parts.append(_part(m, p.color, False))
    parts.append(box_part((400.0, 0.02, 400.0), (0, -0.035, 0), (0.46, 0.52, 0.40)))
    return _merge(parts)
