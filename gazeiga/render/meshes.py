"""Meshes of everything gazeiga draws, as plain arrays (numpy + trimesh, no GL): the character and
pedestrian (one rigid part per joint; the head with its eyeballs inside it), cars, markers, and the
static props merged into one part.

A part is an indexed mesh in some joint's or object's frame: positions (N, 3), normals (N, 3),
rgb (N, 3), faces (F, 3). Smooth parts share vertices; flat ones get three vertices per face.
"""

from __future__ import annotations

import numpy as np
import trimesh

from gazeiga.anim import geometry
from gazeiga.anim.motion import REFERENCE_HEIGHT_M, humanoid
from gazeiga.anim.scene import CHARACTER_COLORS

DEFAULT_COLORS = {"skin": (0.87, 0.70, 0.56), "shirt": (0.22, 0.42, 0.72), "trousers": (0.20, 0.20, 0.24),
                  "hair": (0.15, 0.10, 0.07), "shoes": (0.08, 0.08, 0.09), "sclera": (1.0, 1.0, 1.0),
                  "iris": (0.22, 0.13, 0.06), "pupil": (0.0, 0.0, 0.0), "lips": (0.62, 0.32, 0.30)}
assert tuple(DEFAULT_COLORS) == CHARACTER_COLORS  # a default for every colour a scene may set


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


def ellipsoid_part(radii, centre, rgb, subdivisions: int = 2) -> tuple:
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    m.apply_transform(geometry.rigid(np.diag(radii), centre))
    return _part(m, rgb, True)


def limb_part(p0, p1, radius: float, rgb, sections: int = 8) -> tuple:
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


def merge_parts(parts: list) -> tuple:
    starts = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    return (*(np.concatenate([p[i] for p in parts]) for i in range(3)),
            np.concatenate([p[3] + start for p, start in zip(parts, starts)]))


# The head, in the head joint's frame for a 1.75 m man (scaled by s, then by HEAD_SCALE: a head a tenth
# larger than life, and ears that stand out, read better at the main view's distance): skin and hair
# ellipsoids (centre, radii). The eyes are eyeballs of EYE_RADIUS_M (over twice life size, so that a
# 20 degree turn moves the iris 10 mm) centred at the skeleton's eye joints, entirely inside the skin
# ellipsoid, which is cut open in front of each; a socket lines each cut down to the eyeball. Nothing of
# an eye is outside the skin's volume, so no eye can stick out of the head's outline at any head turn,
# from any view.
HEAD_SCALE = 1.1              # the skeleton's eye joints (gazeiga.anim.motion) are placed for it
SKIN = ((0.0, 0.095, 0.005), (0.083, 0.110, 0.098))
HAIR = ((0.0, 0.125, -0.014), (0.089, 0.095, 0.100))
HAIR_BACK = ((0.0, 0.088, -0.024), (0.086, 0.100, 0.088))   # covers the back of the skull down to the nape
EYE_RADIUS_M = 0.026
EYE_OPENING_M = 0.0055         # depth of the cut through the skin in front of each eye: sets the opening's size
IRIS_DEG, PUPIL_DEG = 36.0, 17.0   # angular radii on the eyeball, around its forward (+z)


def _ellipsoid_normal(point, ellipsoid) -> np.ndarray:
    centre, radii = (np.asarray(v, float) for v in ellipsoid)
    n = (np.asarray(point, float) - centre) / radii ** 2
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _front_point(ellipsoid, x: float, y: float) -> np.ndarray:
    """The point of the ellipsoid's front (+z) surface at (x, y)."""
    (cx, cy, cz), (a, b, c) = ellipsoid
    return np.array([x, y, cz + c * np.sqrt(1.0 - ((x - cx) / a) ** 2 - ((y - cy) / b) ** 2)])


def _orient(positions, faces, normals) -> np.ndarray:
    """faces (F, 3) wound so that each one's front (counter-clockwise) side faces its vertices' normals."""
    p = positions[faces]
    flip = (np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]) * normals[faces].sum(axis=1)).sum(axis=1) < 0
    return np.where(flip[:, None], faces[:, ::-1], faces)


def _eyeball(r: float, colors: dict, centre, detail: int) -> tuple:
    """A sphere of radius r around `centre` looking along +z, in bands: pupil, iris, sclera. Each band has
    its own vertices, so the colour edges are exact circles; normals are the sphere's."""
    around, c = 12 + 20 * detail, np.asarray(centre, float)
    bands = ((0.0, PUPIL_DEG, 2, colors["pupil"]), (PUPIL_DEG, IRIS_DEG, 2 + detail, colors["iris"]),
             (IRIS_DEG, 180.0, 6 + 6 * detail, colors["sclera"]))
    phi = np.linspace(0.0, 2.0 * np.pi, around + 1)[:-1]
    parts = []
    for lo, hi, rings, rgb in bands:
        theta = np.radians(np.linspace(lo, hi, rings + 1))
        t, p = np.meshgrid(theta, phi, indexing="ij")                      # (rings + 1, around)
        unit = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
        i, j = np.meshgrid(np.arange(rings), np.arange(around), indexing="ij")
        a, b = i * around + j, i * around + (j + 1) % around                # ring i; ring i + 1 is + around
        faces = np.concatenate([np.stack([a, a + around, b], -1), np.stack([b, a + around, b + around], -1)])
        faces = faces.reshape(-1, 3)
        q = unit[faces]
        faces = faces[np.linalg.norm(np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]), axis=1) > 1e-12]  # no pole slivers
        parts.append((c + r * unit, unit, np.broadcast_to(np.asarray(rgb, float), unit.shape), _orient(unit, faces, unit)))
    return merge_parts(parts)


def _cut_skin(s: float, eyes: np.ndarray, detail: int) -> tuple:
    """The skin ellipsoid (vertices (V, 3), faces (F, 3), indexed) cut open by a plane EYE_OPENING_M under
    its surface in front of each eye (eyes (2, 3) centres), and each cut's axis (2, 3): the skin's normal
    in front of the eye."""
    skin = tuple(np.asarray(v, float) * s for v in SKIN)
    m = trimesh.creation.icosphere(subdivisions=3 + detail)   # 642 or 2562 vertices
    vertices, faces = m.vertices * skin[1] + skin[0], m.faces
    axes = []
    for eye in eyes:
        front = _front_point(skin, eye[0], eye[1])
        axes.append(_ellipsoid_normal(front, skin))
        vertices, faces, _ = trimesh.intersections.slice_faces_plane(
            vertices, faces, -axes[-1], front - EYE_OPENING_M * s * axes[-1])
        vertices, index = np.unique(vertices.round(12), axis=0, return_inverse=True)   # the cut's new vertices
        faces = index.ravel()[faces]                                                     # come once per face
    return vertices, faces, np.array(axes)


def _skin_with_sockets(s: float, rgb, eyes: np.ndarray, r_eye: float, detail: int) -> tuple:
    """The skin, cut open in front of each eye (eyes (2, 3) centres), each cut lined with a socket: a
    darker band from the cut's rim down inside the eyeball, so no gap shows between skin and eye."""
    vertices, faces, axes = _cut_skin(s, eyes, detail)
    normals = _ellipsoid_normal(vertices, tuple(np.asarray(v, float) * s for v in SKIN))
    parts = [(vertices, normals, np.broadcast_to(np.asarray(rgb, float), vertices.shape), _orient(vertices, faces, normals))]
    rim = vertices[_boundary_edges(faces)]                                    # (E, 2, 3), both cuts
    nearest = np.argmin(np.linalg.norm(rim.mean(axis=1)[:, None] - eyes, axis=2), axis=1)
    for i, (eye, axis) in enumerate(zip(eyes, axes)):
        parts.append(_socket(rim[nearest == i], eye, axis, r_eye, np.asarray(rgb, float) * 0.6))
    return merge_parts(parts)


def _boundary_edges(faces) -> np.ndarray:
    """(E, 2) vertex indices of the edges that belong to one face only (the rims of the cuts)."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, inverse, counts = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True, return_counts=True)
    return edges[counts[inverse.ravel()] == 1]


def _socket(rim, eye, axis, r_eye: float, rgb) -> tuple:
    """The lining of one cut: quads from each rim edge (rim (E, 2, 3)) to its image at 0.97 r_eye from
    the eye's centre (inside the eyeball), facing the eye's axis (the side seen through the cut)."""
    inner = eye + 0.97 * r_eye * (rim - eye) / np.linalg.norm(rim - eye, axis=2, keepdims=True)
    tris = np.concatenate([np.stack([rim[:, 0], rim[:, 1], inner[:, 1]], 1),
                           np.stack([rim[:, 0], inner[:, 1], inner[:, 0]], 1)]).reshape(-1, 3)
    normals = eye + ((tris - eye) @ axis)[:, None] * axis - tris
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    faces = np.arange(len(tris)).reshape(-1, 3)
    return tris, normals, np.broadcast_to(rgb, tris.shape), _orient(tris, faces, normals)


def _brow(s: float, rgb, side: int, detail: int) -> tuple:
    """An eyebrow: a strip of the skin ellipsoid 0.5 mm above its surface, over the eye on `side` (+1 left)."""
    centre, radii = (np.asarray(v, float) * s for v in SKIN)
    lon = np.radians(side * np.linspace(6.0, 36.0, 4 + 4 * detail))     # around +y, from the face's front
    lat = np.radians(np.linspace(10.0, 14.0, 3))                         # above the skin's equator
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    unit = np.stack([np.cos(la) * np.sin(lo), np.sin(la), np.cos(la) * np.cos(lo)], axis=-1).reshape(-1, 3)
    surface = centre + unit * radii
    normals = _ellipsoid_normal(surface, (centre, radii))
    nu, nv = len(lon), len(lat)
    i, j = np.meshgrid(np.arange(nv - 1), np.arange(nu - 1), indexing="ij")
    a = i * nu + j
    faces = np.concatenate([np.stack([a, a + 1, a + nu], -1), np.stack([a + 1, a + nu + 1, a + nu], -1)]).reshape(-1, 3)
    lifted = surface + 0.0005 * s * normals
    return lifted, normals, np.broadcast_to(np.asarray(rgb, float), surface.shape), _orient(lifted, faces, normals)


def head_parts(s: float, colors: dict, eyes: np.ndarray, *, eyes_in_head: bool, detail: int) -> list:
    """The head's parts in the head joint's frame (s = height / 1.75 m); eyes (2, 3): the eye joints'
    offsets. With eyes_in_head the eyeballs are part of the head (figures whose eyes never turn), else they
    are left to the eye joints."""
    s = s * HEAD_SCALE
    c, n, r = colors, 1 + detail, EYE_RADIUS_M * s
    parts = [_skin_with_sockets(s, c["skin"], eyes, r, detail),
             ellipsoid_part(np.asarray(HAIR[1]) * s, np.asarray(HAIR[0]) * s, c["hair"], n + 1),
             ellipsoid_part(np.asarray(HAIR_BACK[1]) * s, np.asarray(HAIR_BACK[0]) * s, c["hair"], n),
             ellipsoid_part((0.015 * s, 0.026 * s, 0.022 * s), (0, 0.058 * s, 0.097 * s), np.asarray(c["skin"]) * 0.92, n),
             box_part((0.040 * s, 0.009 * s, 0.012 * s), (0, 0.026 * s, 0.087 * s), c["lips"]),
             *(ellipsoid_part((0.017 * s, 0.038 * s, 0.027 * s), (side * 0.092 * s, 0.080 * s, 0.0),
                          np.asarray(c["skin"]) * 0.8, n) for side in (1, -1)),
             _brow(s, c["hair"], 1, detail), _brow(s, c["hair"], -1, detail)]
    if eyes_in_head:
        parts += [_eyeball(r, c, eye, detail) for eye in eyes]
    return parts


def face_parts(s: float, colors: dict, detail: int) -> dict:
    """{"head", "eye_l", "eye_r"} -> part: the head and its eyeballs (each in its joint's frame)."""
    sk = humanoid(REFERENCE_HEIGHT_M * s)
    eyes = sk.offsets[sk.indices("eye_l", "eye_r")]
    eye = _eyeball(EYE_RADIUS_M * s * HEAD_SCALE, colors, (0.0, 0.0, 0.0), detail)
    return {"head": merge_parts(head_parts(s, colors, eyes, eyes_in_head=False, detail=detail)), "eye_l": eye, "eye_r": eye}


def humanoid_parts(s: float, colors: dict, *, eyes_in_head: bool = False, detail: int = 1) -> dict:
    """joint name -> part (in that joint's frame) for a humanoid scaled by s = height / 1.75 m.
    detail 1 for the character (seen large), 0 for far figures. With eyes_in_head the eyeballs are part
    of the head (figures whose eyes never turn); else the "eye_l" and "eye_r" joints carry them."""
    c, n = colors, 1 + detail
    sections = 6 + 4 * detail
    parts = {
        "pelvis": [box_part((0.33 * s, 0.18 * s, 0.20 * s), (0, -0.02 * s, 0), c["trousers"])],
        "spine": [box_part((0.30 * s, 0.24 * s, 0.185 * s), (0, 0.10 * s, 0), c["shirt"])],
        "chest": [box_part((0.37 * s, 0.22 * s, 0.21 * s), (0, 0.09 * s, 0), c["shirt"]),
                  ellipsoid_part((0.065 * s, 0.06 * s, 0.075 * s), (0.17 * s, 0.15 * s, 0), c["shirt"], n),
                  ellipsoid_part((0.065 * s, 0.06 * s, 0.075 * s), (-0.17 * s, 0.15 * s, 0), c["shirt"], n),
                  limb_part((0, 0.17 * s, 0), (0, 0.31 * s, 0.01 * s), 0.045 * s, c["skin"], sections)],
    }
    for side in ("l", "r"):
        parts[f"shoulder_{side}"] = [limb_part((0, 0, 0), (0, -0.28 * s, 0), 0.052 * s, c["shirt"], sections)]
        parts[f"elbow_{side}"] = [limb_part((0, 0, 0), (0, -0.25 * s, 0), 0.042 * s, c["skin"], sections),
                                  ellipsoid_part((0.025 * s, 0.055 * s, 0.045 * s), (0, -0.31 * s, 0), c["skin"], n)]
        parts[f"hip_{side}"] = [limb_part((0, 0.02 * s, 0), (0, -0.43 * s, 0), 0.072 * s, c["trousers"], sections)]
        parts[f"knee_{side}"] = [limb_part((0, 0, 0), (0, -0.42 * s, 0), 0.056 * s, c["trousers"], sections)]
        parts[f"ankle_{side}"] = [box_part((0.10 * s, 0.07 * s, 0.25 * s), (0, -0.025 * s, 0.05 * s), c["shoes"])]
    out = {joint: merge_parts(p) for joint, p in parts.items()}
    if eyes_in_head:
        sk = humanoid(REFERENCE_HEIGHT_M * s)
        return {**out, "head": merge_parts(head_parts(s, c, sk.offsets[sk.indices("eye_l", "eye_r")], eyes_in_head=True,
                                                 detail=detail))}
    return {**out, **face_parts(s, c, detail)}


def head_sphere(s: float) -> tuple:
    """(centre (3,), radius m) of a sphere around every part of the head, in the head joint's frame: the
    face close-up keeps it in view, so the whole head stays in frame however the head turns."""
    sk = humanoid(REFERENCE_HEIGHT_M * s)
    eyes = sk.offsets[sk.indices("eye_l", "eye_r")]
    part = merge_parts(head_parts(s, DEFAULT_COLORS, eyes, eyes_in_head=True, detail=0))
    points = part[0]
    centre = points.mean(axis=0)
    for i in range(1, 400):   # Badoiu-Clarkson: step towards the farthest point; converges to the smallest sphere
        far = points[np.argmax(np.linalg.norm(points - centre, axis=1))]
        centre = centre + (far - centre) / (i + 1)
    return centre, float(np.linalg.norm(points - centre, axis=1).max())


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
    return merge_parts(parts)


def marker_part(size, rgb) -> tuple:
    """A post with a sign board on top, facing +z; `size` is its (width, height, depth)."""
    w, h, d = (float(v) for v in size)
    rgb = np.asarray(rgb, float)
    board_h = 0.25 * h
    return merge_parts([box_part((0.35 * w, h - board_h / 2, 0.35 * d), (0, (h - board_h / 2) / 2, 0), rgb * 0.8),
                   box_part((1.8 * w, board_h, 0.15 * d), (0, h - board_h / 2, 0), rgb),
                   box_part((1.8 * w + 0.01, 0.18 * board_h, 0.15 * d + 0.01), (0, h - board_h / 2, 0), (0.1, 0.1, 0.1)),
                   box_part((1.2 * w, 0.06 * h, 1.2 * d), (0, 0.03 * h, 0), (0.35, 0.35, 0.35))])


def static_part(scene) -> tuple:
    """Every prop of the scene plus a large ground plane (unless the scene has none), in world coordinates,
    as one part; None when there is nothing.

    Drawn in one call in index order, so the highest surfaces come first: the depth test then
    rejects the hidden fragments of the road and ground under them before they are shaded (software
    GL spends most of a frame shading these big surfaces)."""
    parts = []
    for p in sorted(scene.props, key=lambda p: -(p.position[1] + p.size[1] / 2)):
        m = trimesh.creation.box(extents=p.size)
        m.apply_transform(geometry.rigid(geometry.rot_y(np.radians(p.heading_deg)), p.position))
        parts.append(_part(m, p.color, False))
    if scene.ground is not None:
        parts.append(box_part((400.0, 0.02, 400.0), (0, -0.035, 0), scene.ground))
    return merge_parts(parts) if parts else None
