"""The skinned body (render/skinned.py) on a synthetic character made here: five bones with odd rest
axes, a skinned box body (torso, a bending arm, a head) in a bind space in centimetres, a rigid box
hanging off the forearm. Real OSMesa renders: the character's pixels are where `skin_positions` puts
its triangles, bending the elbow moves them there, and writing vertices in place into the GL buffer
draws exactly what a new primitive of the same vertices draws."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from gazeiga.anim import geometry
from gazeiga.anim.motion import Motion, Skeleton
from gazeiga.anim.placed import PlacedScene, place
from gazeiga.anim.scene import DEFAULT_LIMITS_DEG, Camera, Scene, Trajectory, WalkCharacter
from gazeiga.anim.skin import CharacterMesh, RigidPart, SkinnedPart, head_sphere, skin_positions
from gazeiga.errors import RenderError
from gazeiga.render.bodies import Body, BodyMesh, BodyPose, GazeigaFace
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.graph import SKY
from gazeiga.render.settings import RenderSettings
from gazeiga.render.skinned import SkinnedBody
from gazeiga.render.view import View

NAMES = ("hips", "chest", "head", "arm", "forearm")
PARENTS = (-1, 0, 1, 1, 3)
REST = np.array([[0, 0.9, 0], [0, 1.3, 0], [0, 1.55, 0], [0.18, 1.4, 0], [0.45, 1.4, 0]])   # world, m
CM = 100.0                                   # the bind space's unit: centimetres
SETTINGS = RenderSettings(width=96, height=72, fps=10, inset=False)
CAMERA = Camera(np.array([0.25, 1.25, 2.2]), np.array([0.25, 1.25, 0.0]), 40.0, "static", closeup="off")


def _odd(j: int) -> np.ndarray:
    """Each joint's rest orientation in the world: anything but the identity (glTF joints' are not)."""
    return geometry.rot_y(0.7 * j + 0.3) @ geometry.rot_x(0.4 - 0.3 * j)


ORIENT = np.stack([_odd(j) for j in range(len(NAMES))])
SKELETON = Skeleton(NAMES, PARENTS, np.stack([REST[0]] + [ORIENT[p].T @ (REST[j] - REST[p]) for j, p in
                                                           list(enumerate(PARENTS))[1:]]))


def motion(elbow_deg) -> Motion:
    """One frame per elbow angle: the rest pose with the forearm bent about the world's -z axis (upwards)."""
    T = len(elbow_deg)
    local = np.empty((T, len(NAMES), 3, 3))
    for j, p in enumerate(PARENTS):
        local[:, j] = ORIENT[j] if p < 0 else ORIENT[p].T @ ORIENT[j]
    for t, a in enumerate(elbow_deg):
        bend = geometry.rot_z(np.radians(a))                                    # in the world, about the elbow
        local[t, 4] = ORIENT[3].T @ bend @ ORIENT[4]
    return Motion(SKELETON, np.arange(T) / 10.0, np.broadcast_to(np.eye(4), (T, 4, 4)).copy(), local)


def _box(lo, hi, size: float) -> tuple:
    """A box from corner lo to hi (3,), its edges cut to `size`: vertices (V, 3), faces (F, 3), normals (V, 3)
    (rounded: from the box's centre, so shading is smooth)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    box = trimesh.creation.box(extents=hi - lo, transform=geometry.rigid(np.eye(3), (lo + hi) / 2))
    v, f = trimesh.remesh.subdivide_to_size(box.vertices, box.faces, max_edge=size)
    v, index = np.unique(v.round(9), axis=0, return_inverse=True)
    n = (v - (lo + hi) / 2) / (hi - lo)
    return v, index.ravel()[f], n / np.linalg.norm(n, axis=1, keepdims=True)


def character() -> CharacterMesh:
    """Torso (hips and chest), arm (arm and forearm, blended over the elbow) and head, one skinned part."""
    rest = motion([0.0]).world()[0]
    pieces = [(_box((-0.15, 0.85, -0.1), (0.15, 1.45, 0.1), 0.08), "torso"),
              (_box((0.15, 1.36, -0.04), (0.75, 1.44, 0.04), 0.03), "arm"),
              (_box((-0.09, 1.5, -0.09), (0.09, 1.72, 0.09), 0.06), "head")]
    positions, faces, normals, joints, weights, start = [], [], [], [], [], 0
    for (v, f, n), kind in pieces:
        if kind == "torso":
            up = np.clip((v[:, 1] - 1.0) / 0.3, 0, 1)
            j, w = [0, 1], np.stack([1 - up, up], 1)
        elif kind == "arm":
            fore = np.clip((v[:, 0] - 0.40) / 0.1, 0, 1)
            j, w = [3, 4], np.stack([1 - fore, fore], 1)
        else:
            j, w = [2, 2], np.stack([np.ones(len(v)), np.zeros(len(v))], 1)
        positions.append(v)
        normals.append(n)
        faces.append(f + start)
        joints.append(np.tile([*j, 0, 0], (len(v), 1)))
        weights.append(np.concatenate([w, np.zeros((len(v), 2))], 1))
        start += len(v)
    positions, normals = np.concatenate(positions), np.concatenate(normals)
    colors = np.tile(np.array([200, 120, 60, 255], np.uint8), (len(positions), 1))
    unit = np.diag([1 / CM, 1 / CM, 1 / CM, 1.0])
    skinned = SkinnedPart(positions=(positions * CM).astype(np.float32), normals=normals.astype(np.float32), colors=colors,
                          faces=np.concatenate(faces).astype(np.uint32), joints=np.concatenate(joints),
                          weights=np.concatenate(weights).astype(np.float32), joint_index=np.arange(len(NAMES)),
                          inverse_bind=np.linalg.inv(rest) @ unit, name="body")
    # A prop in the hand: a box hanging below the forearm's end, 28 cm out from the elbow.
    v, f, n = _box((0.70, 1.22, -0.03), (0.76, 1.42, 0.03), 0.05)
    to_joint = np.linalg.inv(rest[4])
    rigid = RigidPart(geometry.apply(to_joint, v), n @ to_joint[:3, :3].T, np.tile(np.array([40, 160, 60, 255], np.uint8),
                      (len(v), 1)), f.astype(np.uint32), joint=4, name="prop")
    return CharacterMesh(skinned=(skinned,), rigid=(rigid,))


def scene() -> PlacedScene:
    path = Trajectory.build([0.0, 10.0], np.zeros((2, 3)), [0.0, 0.0])
    walk = WalkCharacter(path, 1.75, dict(DEFAULT_LIMITS_DEG), {})
    return place(Scene(name="skinned", duration_s=1.0, camera=CAMERA, character=walk, targets=(), props=(), source="",
                       digest="", ground=None))


def body(mesh=None) -> SkinnedBody:
    mesh = mesh or character()
    head = NAMES.index("head")
    return SkinnedBody(mesh, SKELETON, head, head_sphere(mesh, SKELETON, head, motion([0.0]).world()[0]))


def _render(b: Body, m: Motion) -> np.ndarray:
    return np.stack(list(ClipRenderer(scene(), SETTINGS, body=b).render_frames(m)))


def _raster(points: np.ndarray, faces: np.ndarray, view: View) -> np.ndarray:
    """(H, W) bool: pixel centres covered by the world triangles points[faces] seen through view (frame 0)."""
    uv, _ = view.project(points, 0)
    mask = np.zeros((SETTINGS.height, SETTINGS.width), bool)
    yy, xx = np.mgrid[0:SETTINGS.height, 0:SETTINGS.width] + 0.5
    for a, b, c in uv[faces]:
        x0, x1 = int(max(0, np.floor(min(a[0], b[0], c[0])))), int(min(SETTINGS.width, np.ceil(max(a[0], b[0], c[0]))))
        y0, y1 = int(max(0, np.floor(min(a[1], b[1], c[1])))), int(min(SETTINGS.height, np.ceil(max(a[1], b[1], c[1]))))
        if x1 <= x0 or y1 <= y0:
            continue
        px, py = xx[y0:y1, x0:x1], yy[y0:y1, x0:x1]
        d = lambda p, q: (q[0] - p[0]) * (py - p[1]) - (q[1] - p[1]) * (px - p[0])   # noqa: E731
        e = np.stack([d(a, b), d(b, c), d(c, a)])
        mask[y0:y1, x0:x1] |= (e >= 0).all(axis=0) | (e <= 0).all(axis=0)
    return mask


def expected_mask(mesh: CharacterMesh, m: Motion, k: int) -> np.ndarray:
    world = m.world()[k]
    view = View(CAMERA.poses(np.zeros((1, 3))), (SETTINGS.height / 2) / np.tan(np.radians(CAMERA.yfov_deg) / 2),
                (SETTINGS.width / 2, SETTINGS.height / 2), (0, 0, SETTINGS.width, SETTINGS.height))
    skin = mesh.skinned[0]
    prop = mesh.rigid[0]
    return (_raster(skin_positions(skin, world), skin.faces, view)
            | _raster(geometry.apply(world[prop.joint], prop.positions), prop.faces, view))


def _iou(a, b) -> float:
    return (a & b).sum() / (a | b).sum()


def _drawn(frame: np.ndarray) -> np.ndarray:
    sky = np.round(255 * np.asarray(SKY)).astype(int)
    return np.abs(frame.astype(int) - sky).max(axis=-1) > 3


@pytest.mark.gl
def test_the_skinned_character_is_drawn_where_linear_blend_skinning_puts_it():
    mesh = character()
    m = motion([0.0, 90.0])
    frames = _render(body(mesh), m)
    straight, bent = (expected_mask(mesh, m, k) for k in (0, 1))
    moved = (straight ^ bent).sum()
    assert moved > 100                                         # the bend moves the forearm and the prop a lot
    for k, want in enumerate((straight, bent)):
        got = _drawn(frames[k])
        assert _iou(got, want) > 0.93, (k, _iou(got, want))
    assert _iou(_drawn(frames[1]), straight) < 0.85            # the bent frame is not the straight one


@pytest.mark.gl
def test_writing_vertices_in_place_draws_what_a_new_primitive_draws():
    """Frames 90 deg then 30 deg through one body (the second overwrites the first's buffer) against a
    body whose meshes are frame 30's skinned vertices, made anew."""
    mesh = character()
    m = motion([90.0, 30.0])
    in_place = _render(body(mesh), m)[1]
    posed = body(mesh).pose(m, m.world())
    (_, positions, normals), = posed.vertices(1)
    skin, prop = mesh.skinned[0], mesh.rigid[0]
    colours = skin.colors / 255.0
    baked = _Baked((BodyMesh((positions, normals, colours, skin.faces)),
                    BodyMesh((prop.positions, prop.normals, prop.colors / 255.0, prop.faces))), posed)
    fresh = _render(baked, m.frames(slice(1, 2)))[0]
    assert _drawn(in_place).sum() > 300 and np.array_equal(in_place, fresh)


class _Baked(Body):
    """Rigid meshes made once from one frame of a skinned body's vertices, posed as that frame's body."""

    def __init__(self, meshes, posed: BodyPose):
        self.meshes, self.posed, self.head_radius_m = meshes, posed, 0.1

    def pose(self, motion, world):
        p = self.posed
        return BodyPose(p.poses[1:2], p.spheres[1:2], p.whole[1:2], p.head[1:2], lambda k: [])


def test_skinning_equals_the_reference_and_the_bounds_hold_every_vertex():
    mesh = character()
    m = motion(np.linspace(0.0, 120.0, 7))
    world = m.world()
    b = body(mesh)
    pose = b.pose(m, world)
    assert [x.dynamic for x in b.meshes] == [True, False]
    head = mesh.skinned[0].weights[:, 0] * (mesh.skinned[0].joints[:, 0] == 2) > 0.5
    for k in range(len(world)):
        (index, positions, normals), = pose.vertices(k)
        want = skin_positions(mesh.skinned[0], world[k])
        assert index == 0 and np.allclose(positions, want, atol=1e-5)
        assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
        prop = geometry.apply(world[k, 4], mesh.rigid[0].positions)
        for points, sphere in ((want, pose.spheres[k, 0]), (prop, pose.spheres[k, 1]),
                               (np.concatenate([want, prop]), pose.whole[k]), (want[head], pose.head[k])):
            assert (np.linalg.norm(points - sphere[:3], axis=1) <= sphere[3] + 1e-6).all()
    assert 0.12 < b.head_radius_m < 0.2                            # the head box (18 x 22 x 18 cm), in metres


def test_the_skinned_body_may_wear_gazeigas_eyes_and_refuses_a_motion_too_small():
    mesh = character()
    eyes = GazeigaFace(1.0, {k: (0.5, 0.5, 0.5) for k in ("skin", "hair", "sclera", "iris", "pupil", "lips")},
                       head=False)
    b = SkinnedBody(mesh, SKELETON, 2, head_sphere(mesh, SKELETON, 2, motion([0.0]).world()[0]), face=eyes)
    assert [x.name for x in b.meshes][2:] == ["eye_l", "eye_r", "eye_l", "eye_r"]
    small = Motion(Skeleton(NAMES[:3], PARENTS[:3], SKELETON.offsets[:3]), np.zeros(1), np.eye(4)[None],
                   np.eye(3)[None, None].repeat(3, axis=1))
    with pytest.raises(RenderError, match="joint 4 but the motion's skeleton has 3 joints"):
        b.check(small)


@pytest.mark.gl
def test_the_close_up_frames_the_skinned_characters_head():
    """With the close-up on, every vertex of its head box projects into the close-up's rectangle, and the
    head fills most of its height, bent arm or not."""
    import dataclasses

    from gazeiga.render.graph import INSET_DISTANCE_M, inset_camera_poses, inset_focal_px
    settings = dataclasses.replace(SETTINGS, inset=True)
    mesh, m = character(), motion([0.0, 90.0])
    sc = scene().replaced(camera=dataclasses.replace(CAMERA, closeup="bottom-right"))
    b = body(mesh)
    frames = np.stack(list(ClipRenderer(sc, settings, body=b).render_frames(m)))
    pose = b.pose(m, m.world())
    left, top, w, h = rect = settings.inset_rect()
    cams = inset_camera_poses(m, pose.head, INSET_DISTANCE_M)
    view = View(cams, inset_focal_px(min(w, h), b.head_radius_m, INSET_DISTANCE_M), (left + w / 2, top + h / 2), rect)
    skin = mesh.skinned[0]
    head = (skin.joints[:, 0] == 2) & (skin.weights[:, 0] == 1)
    for k in range(2):
        uv, depth = view.project(skin_positions(skin, m.world()[k])[head], k)
        assert (depth > 0).all() and (uv[:, 0] >= left).all() and (uv[:, 0] <= left + w).all()
        assert (uv[:, 1] >= top).all() and (uv[:, 1] <= top + h).all() and np.ptp(uv[:, 1]) > 0.6 * h
        inset = _drawn(frames[k, top:top + h, left:left + w])
        assert inset.mean() > 0.3                                # the head is drawn there, large
