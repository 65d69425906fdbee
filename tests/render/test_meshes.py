"""gazeiga.render.meshes and the close-up framing of gazeiga.render.graph: geometry only (numpy, no GL).

The face close-up must show the eyes, inside the head, at every head and chest turn the scene allows:
each check below poses the real skeleton at the corners of the scene's limits and looks through the
real close-up camera."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from gazeiga.anim import geometry
from gazeiga.anim.motion import Motion, humanoid
from gazeiga.render import meshes
from gazeiga.render.bodies import GazeigaFace
from gazeiga.render.graph import INSET_DISTANCE_M, inset_camera_poses, inset_focal_px
from gazeiga.render.settings import RenderSettings

SETTINGS = RenderSettings()


def skin_inside(points_head: np.ndarray, s: float = 1.0) -> np.ndarray:
    """(N,) the skin ellipsoid's implicit function (< 1 inside) at points in the head's frame."""
    centre, radii = (np.asarray(v) * s * meshes.HEAD_SCALE for v in meshes.SKIN)
    return (((points_head - centre) / radii) ** 2).sum(axis=-1)


def turned_motions(scene) -> Motion:
    """One frame of his base motion (standing at the kerb) per combination of chest, head and eye turns at
    the corners of the scene's limits (yaw and pitch, degrees): (T, ...) with T combinations."""
    base = scene.base_motion(10)
    k = int(np.argmin(np.abs(base.times - 3.5)))
    lim = scene.character.limits_deg
    corners = lambda L: [(0, 0), (L, 0), (-L, 0), (0, L), (0, -L), (L, L), (-L, -L), (L, -L), (-L, L)]  # noqa: E731
    combos = list(itertools.product(corners(lim["chest"])[:5], corners(lim["head"]), corners(lim["eye"])[:5]))
    sk = base.skeleton
    local = np.repeat(base.local[k:k + 1], len(combos), axis=0)
    for i, turns in enumerate(combos):
        for joints, (yaw, pitch) in zip((("chest",), ("head",), ("eye_l", "eye_r")), turns):
            for j in sk.indices(*joints):
                local[i, j] = local[i, j] @ geometry.yaw_pitch_rotation(np.radians(yaw), np.radians(pitch))
    return Motion(sk, np.full(len(combos), base.times[k]), np.repeat(base.root[k:k + 1], len(combos), axis=0), local)


def project(cameras: np.ndarray, points: np.ndarray, f: float, rect) -> np.ndarray:
    """(T, N, 2) pixel positions of world points (T, N, 3) seen by cameras (T, 4, 4) with focal f px,
    principal point at the centre of rect (left, top, w, h)."""
    view = np.linalg.inv(cameras)
    local = np.einsum("tij,tnj->tni", view[:, :3, :3], points) + view[:, None, :3, 3]
    depth = -local[..., 2]
    assert (depth > 0).all()
    left, top, w, h = rect
    return np.stack([left + w / 2 + f * local[..., 0] / depth, top + h / 2 - f * local[..., 1] / depth], axis=-1)


def in_world(world: np.ndarray, joint: int, points: np.ndarray) -> np.ndarray:
    """(T, N, 3): points (N, 3) in joint's frame, for each of the T poses."""
    return np.einsum("tij,nj->tni", world[:, joint, :3, :3], points) + world[:, joint, None, :3, 3]


@pytest.mark.parametrize("detail", [0, 1])
def test_eyeballs_and_sockets_are_inside_the_skin_at_any_eye_turn(detail):
    sk = humanoid()
    eyes = sk.offsets[sk.indices("eye_l", "eye_r")]
    face = meshes.face_parts(1.0, meshes.DEFAULT_COLORS, detail)
    eye = face["eye_l"][0]
    r = meshes.EYE_RADIUS_M * meshes.HEAD_SCALE
    assert np.allclose(np.linalg.norm(eye, axis=1), r)                       # a sphere: turning it moves colours only
    rng = np.random.default_rng(3)
    for centre in eyes:
        for yaw, pitch in rng.uniform(-60, 60, size=(20, 2)):               # beyond any eye limit
            turned = eye @ geometry.yaw_pitch_rotation(np.radians(yaw), np.radians(pitch)).T + centre
            assert skin_inside(turned).max() < 1.0
    socket = meshes._skin_with_sockets(meshes.HEAD_SCALE, (1, 1, 1), eyes, r, detail)[0]
    assert skin_inside(socket).max() < 1.0 + 1e-9                            # the lining too (the skin is on 1)


@pytest.mark.parametrize("s", [0.8, 1.0, 1.2])
def test_the_eye_openings_show_the_eyeball_and_nothing_else(s):
    """Each cut is one opening in front of its eye, wider than half the eyeball, its rim outside the
    eyeball; the socket lines every rim edge down into the eyeball, so no gap shows into the head."""
    sk = humanoid(1.75 * s)
    eyes = sk.offsets[sk.indices("eye_l", "eye_r")]
    hs = s * meshes.HEAD_SCALE
    r = meshes.EYE_RADIUS_M * hs
    positions, faces, axes = meshes._cut_skin(hs, eyes, 1)
    rim = positions[np.unique(meshes._boundary_edges(faces))]
    nearest = np.argmin(np.linalg.norm(rim[:, None] - eyes, axis=2), axis=1)
    assert set(nearest) == {0, 1}                                               # two openings, nothing else cut
    for i, (eye, axis) in enumerate(zip(eyes, axes)):
        mine = rim[nearest == i]
        assert len(mine) > 12                                                   # a real opening, not a pinhole
        rel = mine - eye
        assert (np.linalg.norm(rel, axis=1) > r).all() and (rel @ axis > 0).all()   # outside it, in front
        lateral = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
        assert lateral.min() > 0.5 * r
    lined = meshes._skin_with_sockets(hs, (1, 1, 1), eyes, r, 1)[3]
    assert len(lined) == len(faces) + 2 * len(meshes._boundary_edges(faces))   # two triangles per rim edge


def test_no_eye_is_outside_the_head_outline_at_any_allowed_turn(scene):
    """Through the close-up camera, at the corners of the scene's chest, head and eye limits, the ray to
    every eyeball vertex meets the skin: no eye sticks out past the head's outline."""
    motion = turned_motions(scene)
    world = motion.world()
    s = scene.motion_source.height_m / 1.75
    cams = inset_camera_poses(motion, GazeigaFace(s, meshes.DEFAULT_COLORS).head_spheres(motion, world), INSET_DISTANCE_M * s)
    head = world[:, motion.skeleton.index("head")]
    eye = meshes.face_parts(s, meshes.DEFAULT_COLORS, 1)["eye_l"][0]
    for joint in ("eye_l", "eye_r"):
        points = in_world(world, motion.skeleton.index(joint), eye)                          # (T, N, 3)
        to_head = np.linalg.inv(head)
        p = np.einsum("tij,tnj->tni", to_head[:, :3, :3], points) + to_head[:, None, :3, 3]    # head frame
        c = np.einsum("tij,tj->ti", to_head[:, :3, :3], cams[:, :3, 3]) + to_head[:, :3, 3]
        centre, radii = (np.asarray(v) * s * meshes.HEAD_SCALE for v in meshes.SKIN)
        o, d = (c[:, None] - centre) / radii, (p - c[:, None]) / radii                        # unit-sphere space
        closest = o - ((o * d).sum(-1) / (d * d).sum(-1))[..., None] * d                       # ray's nearest point
        assert (np.linalg.norm(closest, axis=-1) < 1.0).all()


def test_the_close_up_keeps_the_whole_head_in_frame_at_every_allowed_turn(scene):
    motion = turned_motions(scene)
    world = motion.world()
    s = scene.motion_source.height_m / 1.75
    sphere = meshes.head_sphere(s)
    cams = inset_camera_poses(motion, GazeigaFace(s, meshes.DEFAULT_COLORS).head_spheres(motion, world), INSET_DISTANCE_M * s)
    rect = SETTINGS.inset_rect()
    f = inset_focal_px(rect[2], sphere[1], INSET_DISTANCE_M * s)
    face = meshes.face_parts(s, meshes.DEFAULT_COLORS, 1)
    left, top, w, h = rect
    for joint, part in face.items():
        uv = project(cams, in_world(world, motion.skeleton.index(joint), part[0]), f, rect)
        assert uv[..., 0].min() >= left and uv[..., 0].max() <= left + w
        assert uv[..., 1].min() >= top and uv[..., 1].max() <= top + h
    # ...and fills it: at rest the head (hair to chin) is most of the close-up's height.
    uv = project(cams[:1], in_world(world[:1], motion.skeleton.index("head"), face["head"][0]), f, rect)
    assert np.ptp(uv[0, :, 1]) > 0.75 * h


def test_eyes_are_big_enough_that_a_20_degree_turn_moves_the_iris_several_pixels(scene):
    """In the default 480x360 close-up, the iris (a ring of IRIS_DEG on the eyeball) moves by more than
    a third of its own radius for a 20 degree eye turn, and is several pixels across."""
    s = scene.motion_source.height_m / 1.75
    sphere = meshes.head_sphere(s)
    px_per_m = inset_focal_px(SETTINGS.inset_rect()[2], sphere[1], INSET_DISTANCE_M * s) / (INSET_DISTANCE_M * s)
    r_px = meshes.EYE_RADIUS_M * meshes.HEAD_SCALE * s * px_per_m
    iris_px = r_px * np.sin(np.radians(meshes.IRIS_DEG))
    shift_px = r_px * np.sin(np.radians(20.0))
    assert iris_px > 10 and shift_px > 7 and shift_px > iris_px / 3
