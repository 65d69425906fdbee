"""The pyrender scene graph of one Scene at one frame size: meshes uploaded once, node poses set per
frame; the face close-up camera and the visibility test that lets its pass skip unseen nodes.

It receives the `pyrender` module from `gazeiga.render.backend` and never imports GL itself.
"""

from __future__ import annotations

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.camera import auto_corner, closeup_forward, letterbox, screen_points
from gazeiga.anim.motion import REFERENCE_HEIGHT_M, Motion, humanoid, pedestrian_motion
from gazeiga.anim.scene import NodeCharacter
from gazeiga.render.backend import Batch
from gazeiga.render.bodies import Body, BodyMesh, local_sphere, rigid_spheres
from gazeiga.render.chunks import chunks, normal_cone
from gazeiga.render.meshes import (
    DEFAULT_COLORS,
    box_part,
    car_part,
    head_sphere,
    humanoid_parts,
    marker_part,
    merge_parts,
    static_part,
)
from gazeiga.render.settings import RenderSettings
from gazeiga.render.skinned import scene_body

SKY = (0.72, 0.82, 0.93)
AMBIENT = (0.36, 0.36, 0.39)
SUN_FROM = (4.0, 9.0, 7.0)    # the directional light shines from here towards the origin
SUN_INTENSITY = 0.90          # Lambert: a face lit head-on gets AMBIENT + this (before gamma)
INSET_DISTANCE_M = 1.2        # face close-up camera: this far in front of the head (1.75 m man), along the
                              # body's forward, so a head turn shows as a turn (not a lens distortion);
                              # for any body, as many head radii away (`inset_distance_m`)
INSET_MARGIN_PX = 2           # between the head's bounding sphere and the close-up's edge
CORNER_HZ = 5.0               # closeup = "auto": the corner is chosen from the main view at this many frames a second
AUTO_CORNERS = ("bottom-right", "bottom-left", "top-right", "top-left")
REFERENCE_HEAD_RADIUS_M = head_sphere(1.0)[1]   # the 1.75 m procedural man's head sphere (m)
_GRAPHS: dict = {}            # (scene digest, width, height, inset, pipeline) -> SceneGraph
_MAX_GRAPHS = 4


class SceneGraph:
    """The pyrender scene for one Scene at one frame size: nodes made once, posed per frame."""

    def __init__(self, scene, settings: RenderSettings, pyrender, body: Body | None = None, batches: bool = False):
        self.scene = scene
        self.body = scene_body(scene) if body is None else body     # what is drawn for the character
        self.pr = pyrender
        self.graph = pyrender.Scene(bg_color=(*SKY, 1.0), ambient_light=AMBIENT)
        self.material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=(1.0, 1.0, 1.0, 1.0), metallicFactor=0.0, roughnessFactor=0.9, alphaMode="OPAQUE")
        cam = scene.camera
        corner = closeup_corner(scene, settings)
        self.main_rect = settings.main_rect(corner, cam.closeup_size)   # narrower than the frame: close-up beside
        self.view_rect, self.main_focal, self.main_centre = main_view(scene, settings, self.main_rect)
        near, far = cam.depth_m
        if self.view_rect == (0, 0, settings.width, settings.height):
            main = pyrender.PerspectiveCamera(yfov=np.radians(cam.yfov_deg), znear=near, zfar=far)
        else:                               # the same vertical field of view, centred in the narrower view
            main = pyrender.IntrinsicsCamera(fx=self.main_focal, fy=self.main_focal, cx=self.main_centre[0],
                                             cy=self.main_centre[1], znear=near, zfar=far)
        self.main_camera = self.graph.add(main, pose=scene.camera_poses([0.0])[0])
        self.inset_distance = inset_distance_m(self.body.head_radius_m)
        self.inset_rect = settings.inset_rect(corner, cam.closeup_size)
        left, top, iw, ih = self.inset_rect
        f = self.inset_focal = inset_focal_px(min(iw, ih), self.body.head_radius_m, self.inset_distance)
        self.inset_camera = self.graph.add(
            pyrender.IntrinsicsCamera(fx=f, fy=f, cx=left + iw / 2, cy=top + ih / 2, znear=0.05, zfar=300.0),
            pose=np.eye(4))
        self.graph.add(pyrender.DirectionalLight(color=np.ones(3), intensity=SUN_INTENSITY),
                       pose=geometry.look_at(SUN_FROM, (0.0, 0.0, 0.0)))
        self.graph.main_camera_node = self.main_camera
        self.spheres = {}                   # node -> (centre (3,) in its frame, radius m)
        self.inset_tan = ((iw / 2) / f, (ih / 2) / f)
        static = static_part(scene)
        self.static = None if static is None else self._add(static)  # ground, road, props: the main view's only
        # The character's meshes, a node each, in the body's order; dynamic ones take new vertices per frame.
        self._textured = {}                 # Texture -> its pyrender material (a texture shared is uploaded once)
        self.body_nodes = [self._add(m.part, m.uv, m.texture) for m in self.body.meshes]
        self.dynamic_primitives = {i: node.mesh.primitives[0] for i, (node, m) in
                                   enumerate(zip(self.body_nodes, self.body.meshes)) if m.dynamic}
        self.main_only = {n for n, m in zip(self.body_nodes, self.body.meshes) if m.lod == "main"}
        self.closeup_only = {n for n, m in zip(self.body_nodes, self.body.meshes) if m.lod == "closeup"}
        tan = np.tan(np.radians(cam.yfov_deg) / 2)
        self.main_tan = (tan * self.view_rect[2] / self.view_rect[3], tan)
        self.rigid = []                     # (node, target)
        self.people = []                    # (target, skeleton, {joint: node})
        self.batches = {}                   # batch node -> backend.Batch of the set's chunks (with `batches`)
        self.chunks = None                  # with batches: the set's still chunks as arrays (`Chunks`), no node each
        self.cones = {}                     # without: a set chunk's node -> (axis (3,), half angle rad) of its normals
        self.set_static, self.set_moving = self._add_set(scene.set, scene.character, batches)
        for t in scene.targets:
            if t.body == "node":            # drawn by the set
                continue
            if t.body == "person":
                h = float(t.size[1])
                parts = humanoid_parts(h / REFERENCE_HEIGHT_M, {**DEFAULT_COLORS, "shirt": tuple(t.color),
                                                  "hair": (0.30, 0.20, 0.10)}, eyes_in_head=True, detail=0)
                self.people.append((t, humanoid(h), {j: self._add(p) for j, p in parts.items()}))
            else:
                part = {"car": car_part, "marker": marker_part}.get(t.body)
                part = part(t.size, t.color) if part else box_part(t.size, (0, t.size[1] / 2, 0), t.color)
                self.rigid.append((self._add(part), t))
        self._times_key, self._target_poses = None, []

    def _add(self, part, uv=None, texture=None):
        """A node of one mesh: part (positions, normals, colours, faces), its colours multiplied by `texture`
        (a `gazeiga.anim.skin.Texture`) sampled at uv (V, 2) in glTF's convention (None: no texture)."""
        positions, normals, rgb, faces = part
        colors = rgb if rgb.shape[1] == 4 else np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1)
        material, texcoord = self.material, None
        if texture is not None:
            material = self._textured.get(texture)
            if material is None:
                material = self._textured[texture] = textured_material(self.pr, texture)
            texcoord = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])   # pyrender uploads the image bottom row first
        primitive = self.pr.Primitive(positions=positions, normals=normals, color_0=colors, texcoord_0=texcoord,
                                      indices=faces, material=material, mode=4)
        node = self.graph.add(self.pr.Mesh([primitive]))
        self.spheres[node] = local_sphere(part)
        return node

    def _add_set(self, shot, character, batches: bool) -> tuple:
        """([nodes] of the set's still meshes, main view only: baked at their t = 0 world pose, merged by
        texture and split in space and by facing (`chunks`), so the views skip what they cannot see or see
        only the back of; [(node, set node index)] of its moving meshes, posed per frame). Textures are drawn
        as the character's are. batches: no node a chunk but a node a texture (`self.batches`, its chunks in
        `self.chunks`), which the renderer draws in one call over the chunks the main view sees. A character
        inside the set (`NodeCharacter`) is drawn as the character, not here."""
        if shot is None:
            return [], []
        inside = isinstance(character, NodeCharacter)
        his = set(character.set_nodes) if inside else set()              # set positions (a rigid part's joint)
        his_files = set(character.mesh.node_index) if inside else set()  # file indices (a skinned part's node)
        f = shot.file
        moving, still, world = set(f.animated()), [], f.worlds([0.0])
        out = []
        for p in f.mesh.rigid:
            if p.joint in his:
                continue
            part = (p.positions, p.normals, p.colors.astype(float) / 255.0, p.faces)
            if p.joint in moving:
                out.append((self._add(part, p.uv, p.texture), p.joint))
            else:
                still.append(BodyMesh(_posed(part, world[0, p.joint]), lod="main", uv=p.uv, texture=p.texture))
        for p in (p for p in f.mesh.skinned if p.node not in his_files):   # others stand as their skin has them at t = 0
            positions, normals = f.skinned(p, world)
            still.append(BodyMesh((positions[0], normals[0], p.colors.astype(float) / 255.0, p.faces), lod="main",
                                  uv=p.uv, texture=p.texture))
        parts = chunks(still)
        if not batches:
            nodes = [self._add(m.part, m.uv, m.texture) for m in parts]
            self.cones = {n: cone for n, m in zip(nodes, parts) if (cone := normal_cone(m.part))[1] < np.pi / 2}
            self.main_only.update(nodes)    # as the ground: the close-up shows his head against the sky
            return nodes, out
        self.chunks = Chunks(parts)
        start = 0
        for end in range(1, len(parts) + 1):        # chunks() keeps a texture's chunks together
            if end == len(parts) or parts[end].texture is not parts[start].texture:
                group = parts[start:end]
                node = self._add(merge_parts([m.part for m in group]), _concat([m.uv for m in group]), group[0].texture)
                self.batches[node] = Batch(start, [len(m.part[3]) for m in group], self.chunks.spheres[start:end, :3])
                start = end
        return [], out

    def target_poses(self, times: np.ndarray) -> list:
        """[(node, (T, 4, 4) world poses)] of every target node and set mesh at these times (cached per times)."""
        key = times.tobytes()
        if key != self._times_key:
            out = [(node, t.pose(times)) for node, t in self.rigid]
            if self.set_moving:
                world = self.scene.set.file.worlds(times)
                out.extend((node, world[:, j]) for node, j in self.set_moving)
            still = np.broadcast_to(np.eye(4), (len(times), 4, 4))
            out.extend((node, still) for node in self.set_static)
            for i, (t, skeleton, nodes) in enumerate(self.people):
                world = pedestrian_motion(t, times, i).world()
                out.extend((node, world[:, skeleton.index(j)]) for j, node in nodes.items())
            self._times_key, self._target_poses = key, out
        return self._target_poses


class Chunks:
    """A set's still chunks (BodyMesh, world metres, main view only) as arrays for the views' tests: spheres
    (N, 4) (centre, radius m), and the axis (N, 3) and half angle (N,) rad of their faces' normal cones (pi:
    none)."""

    def __init__(self, parts: list):
        spheres = [local_sphere(m.part) for m in parts]
        cones = [normal_cone(m.part) for m in parts]
        self.spheres = np.array([[*c, r] for c, r in spheres], float).reshape(-1, 4)
        self.axis = np.array([a for a, _ in cones], float).reshape(-1, 3)
        self.half = np.array([h for _, h in cones], float)

    def seen(self, cameras: np.ndarray, tan_xy: tuple) -> np.ndarray:
        """(T, N) bool: the chunks camera poses (T, 4, 4) draw (in view, and not only their backs seen)."""
        spheres = np.broadcast_to(self.spheres, (len(cameras), *self.spheres.shape))
        return in_view(spheres, cameras, tan_xy) & ~back_facing(self.axis, self.half, spheres, cameras)


def _concat(arrays: list):
    return None if arrays[0] is None else np.concatenate(arrays)


def _posed(part: tuple, world: np.ndarray) -> tuple:
    """A part (positions, normals, colours, faces) moved by one (4, 4) transform (normals by its inverse
    transpose, so a scaled node keeps them true)."""
    positions, normals, colors, faces = part
    normal = np.linalg.inv(world[:3, :3]).T
    n = normals @ normal.T
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return geometry.apply(world, positions.astype(float)), n, colors, faces


def textured_material(pyrender, texture):
    """The pyrender material of a base colour texture (`gazeiga.anim.skin.Texture`): its image and sampler;
    pyrender builds its mipmaps, and a filter the file leaves open is linear (trilinear when minifying)."""
    sampler = pyrender.Sampler(magFilter=texture.mag_filter, minFilter=texture.min_filter, wrapS=texture.wrap[0],
                               wrapT=texture.wrap[1])
    image = pyrender.Texture(source=texture.image, source_channels="RGBA", sampler=sampler)
    return pyrender.MetallicRoughnessMaterial(baseColorFactor=(1.0, 1.0, 1.0, 1.0), baseColorTexture=image,
                                              metallicFactor=0.0, roughnessFactor=0.9, alphaMode="OPAQUE")


def scene_graph(scene, settings: RenderSettings, pipeline: str, pyrender, body: Body | None = None,
                batches: bool = False) -> SceneGraph:
    """The graph of the (placed) `scene` at this size and pipeline, kept per process by the scene's
    digest (the sha256 of its files: equal digests draw the same graph); body: draw this one instead of
    the scene's own (`gazeiga.render.skinned.scene_body`), and a scene without a digest (a take's or a
    character's bare scene): a graph of their own, not kept. batches: the renderer draws batches (its
    `Offscreen.batches`; the same for every graph of a pipeline)."""
    if body is not None or not scene.digest:
        return SceneGraph(scene, settings, pyrender, body, batches)
    key = (scene.digest, settings.width, settings.height, settings.inset, pipeline)
    g = _GRAPHS.get(key)
    if g is None:
        while len(_GRAPHS) >= _MAX_GRAPHS:
            _GRAPHS.pop(next(iter(_GRAPHS)))
        g = _GRAPHS[key] = SceneGraph(scene, settings, pyrender, body, batches)
    return g


def main_view(scene, settings: RenderSettings, area: tuple) -> tuple:
    """(rect (left, top, w, h) px, focal px, centre (x, y) px) of the main view inside its `area` of the
    frame (`RenderSettings.main_rect`): the area itself, or a file camera's view of another aspect
    letterboxed into it (`gazeiga.anim.camera.letterbox`: bars, never stretched), its focal length from
    its yfov over the view's exact height."""
    left, top, w, h = area
    wide, tall = letterbox(scene.camera.view_aspect(w / h), w / h)
    vw, vh = (w if wide == 1.0 else 2 * round(w * wide / 2)), (h if tall == 1.0 else 2 * round(h * tall / 2))
    rect = (left + (w - vw) // 2, top + (h - vh) // 2, vw, vh)
    focal = (h * tall / 2) / np.tan(np.radians(scene.camera.yfov_deg) / 2)
    return rect, focal, (left + w / 2, top + h / 2)


def closeup_corner(scene, settings: RenderSettings) -> str:
    """The close-up's corner: the scene's, or for closeup = "auto" the one (chosen once for the scene,
    every clip alike) that hides the least of him and the targets in the main view over the clip
    (his points weigh as much as all the targets together; under the auto camera the corner it composed
    the shot around; "off": bottom-right, unused; "beside" as given)."""
    corner = scene.camera.closeup
    if corner == "off":
        return "bottom-right"
    if corner != "auto":
        return corner
    if scene.camera.mode == "auto":       # the auto camera composed the shot around its corner
        return auto_corner(scene)
    times = np.linspace(0.0, scene.duration_s, max(2, int(round(scene.duration_s * CORNER_HZ)) + 1))
    uv, _, inside = screen_points(scene, times, settings.width / settings.height)
    n_his = 4
    weight = np.ones(uv.shape[1])
    if uv.shape[1] > n_his:
        weight[n_his:] = n_his / (uv.shape[1] - n_his)
    hidden = {}
    for name in AUTO_CORNERS:
        left, top, w, h = settings.inset_rect(name, scene.camera.closeup_size)
        u, v = uv[..., 0] * settings.width, uv[..., 1] * settings.height
        covered = inside & (u >= left) & (u <= left + w) & (v >= top) & (v <= top + h)
        hidden[name] = float((covered * weight).sum())
    return min(AUTO_CORNERS, key=lambda name: hidden[name])   # ties: the first (bottom-right)


def inset_distance_m(head_radius_m: float) -> float:
    """How far (m) the face close-up camera sits from the centre of a head sphere of head_radius_m: as many
    radii as INSET_DISTANCE_M is for the 1.75 m man's head, so the head sphere fills the close-up at the
    same angle and with the same perspective for every body (a big-headed character is seen from farther,
    not closer to its face; the procedural man of any height is where INSET_DISTANCE_M scaled by his
    height puts him)."""
    return INSET_DISTANCE_M * head_radius_m / REFERENCE_HEAD_RADIUS_M


def inset_focal_px(side_px: int, radius_m: float, distance_m: float) -> float:
    """Focal length (px) that fits a sphere of radius_m seen from distance_m into side_px, with a margin."""
    return (side_px / 2 - INSET_MARGIN_PX) / np.tan(np.arcsin(radius_m / distance_m))


def inset_camera_poses(motion: Motion, head: np.ndarray, distance_m: float, forward: np.ndarray | None = None) -> np.ndarray:
    """(T, 4, 4) face close-up camera: distance_m in front of the head's world bounding sphere (head (T, 4):
    centre, radius; a body's `BodyPose.head`) along `forward` (T, 3) (the scene's
    `gazeiga.anim.camera.face_forward`; default the body's (root's) horizontal forward), looking back at
    it. It follows the head wherever the chest and neck carry it, but not its turns, so turns show."""
    if forward is None:
        forward = motion.root[:, :3, 2] * np.array([1.0, 0.0, 1.0])
        forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    return np.stack([geometry.look_at(c + distance_m * f, c) for c, f in zip(head[:, :3], forward)])


def closeup_poses(scene, motion: Motion, head: np.ndarray, distance_m: float) -> np.ndarray:
    """(T, 4, 4) the face close-up of `scene` for the posed `motion` (head (T, 4): its head spheres),
    as the renderer draws it and the framing report measures it."""
    return inset_camera_poses(motion, head, distance_m, closeup_forward(scene, motion))


def rigid_node_spheres(dynamic: list, spheres: dict) -> np.ndarray:
    """(T, N, 4) world spheres of rigid nodes: dynamic [(node, (T, 4, 4) poses)], spheres {node: (centre in
    its frame, radius)}."""
    return rigid_spheres([spheres[n] for n, _ in dynamic], np.stack([poses for _, poses in dynamic], axis=1))


def in_view(spheres: np.ndarray, cameras: np.ndarray, tan_xy: tuple) -> np.ndarray:
    """(T, N) bool: does camera pose cameras[t] (T, 4, 4) see world sphere spheres[t, n] (T, N, 4: centre,
    radius)? A conservative sphere-frustum test (no far plane); skipping unseen nodes saves their draw calls."""
    centres, radii = spheres[..., :3], spheres[..., 3]
    view = np.linalg.inv(cameras)
    local = np.einsum("tij,tnj->tni", view[:, :3, :3], centres) + view[:, None, :3, 3]
    depth = -local[..., 2]
    ok = depth + radii > 0.0
    for axis, tan in enumerate(tan_xy):
        ok &= np.abs(local[..., axis]) <= depth * tan + radii * np.hypot(1.0, tan)
    return ok


def back_facing(axis: np.ndarray, half: np.ndarray, spheres: np.ndarray, cameras: np.ndarray) -> np.ndarray:
    """(T, N) bool: does camera pose cameras[t] (T, 4, 4) see only the back of mesh n (the axis (N, 3) and half
    angle (N,) rad of a cone holding its faces' normals, spheres (T, N, 4) its world spheres)? Every face of
    such a mesh is culled by GL (our materials are one-sided), so skipping its draw changes no pixel: for
    every point p of the sphere and normal n of the cone, n . (p - eye) >= |c - eye| cos(angle(axis, c - eye)
    + half) - radius > 0."""
    v = spheres[..., :3] - cameras[:, None, :3, 3]
    d = np.linalg.norm(v, axis=-1)
    angle = np.arccos(np.clip(np.einsum("tnj,nj->tn", v, axis) / np.maximum(d, 1e-12), -1.0, 1.0)) + half
    return (angle < np.pi / 2) & (d * np.cos(angle) > spheres[..., 3])


def nodes_back_facing(nodes: list, cones: dict, spheres: np.ndarray, cameras: np.ndarray) -> np.ndarray:
    """(T, N) bool `back_facing` of nodes [(node, ...)] with spheres (T, N, 4), for those with a cone in cones
    {node: (axis, half angle)}; False for the others."""
    out = np.zeros(spheres.shape[:2], bool)
    index = [i for i, (node, *_) in enumerate(nodes) if node in cones]
    if index:
        axis, half = (np.array([cones[nodes[i][0]][k] for i in index]) for k in (0, 1))
        out[:, index] = back_facing(axis, half, spheres[:, index], cameras)
    return out
