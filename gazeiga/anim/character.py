"""A user's own character (a glTF/VRM file) as a source of base motion: its node tree as a skeleton in
metres, its clips sampled (looped) at any times, its gaze rig and its surface. Pure numpy; the reader
(`gazeiga.formats.gltf_reader`) hands this module a `CharacterFile`.

Axes: glTF's character faces +Z with +Y up (VRM 0.x faces -Z); the face's axes are that forward read in
the skin's bind pose, not the nodes' rest TRS (a glTF joint's rest rotation is not the world's, unlike
BVH's, and need not be the pose its skin shows), cross-checked against where the body faces there and
at the base motion's first frame (`gazeiga.anim.facing`). Units: metres by the spec; node scales (an armature scaled 100 over centimetre bones)
are baked into the skeleton's offsets, so the character lives in metres; the scene's `scale` multiplies.
Placement: the file's origin stands at the scene's `position`, its lowest rest vertex on the ground,
facing `heading_deg`. Driven by a BVH take instead (`[character] motion`), the take is retargeted onto
its nodes and placed as a take is (`gazeiga.anim.retarget.place_retargeted`), and its root nodes carry
that placement, so the same `placement` poses either.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from gazeiga.anim import facing, geometry, lookat
from gazeiga.anim.motion import (
    REFERENCE_HEIGHT_M,
    GazeRig,
    Motion,
    Skeleton,
    forward_kinematics,
    humanoid,
    standing_hips,
)
from gazeiga.anim.retarget import place_retargeted
from gazeiga.anim.rig import map_joints
from gazeiga.anim.skin import CharacterMesh, head_points, head_sphere, skin_positions
from gazeiga.anim.take import place_take
from gazeiga.anim.trajectory import Trajectory
from gazeiga.errors import MotionError, Need

HEIGHT_RANGE_M = (0.5, 2.5)
EYES = ("bones", "add", "none", "expressions")
EYE_DEPTH_M = 0.013          # eyes = "add": an eyeball's centre this far behind the head's surface (x height / REFERENCE_HEIGHT_M):
                             # half of gazeiga's eyeball (render.meshes.EYE_RADIUS_M) shows
VIRTUAL_EYES = ("gazeiga:eye_l", "gazeiga:eye_r")
SURFACE_VERTICES = 6         # the head's front surface at an eye: a plane through this many vertices nearest it


@dataclass(frozen=True)
class Node:
    """A node's rest pose: translation (3,) in its parent's frame, rotation (4,) (w, x, y, z), scale (3,)."""

    name: str
    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray


@dataclass(frozen=True)
class Clip:
    """One animation: channels of (node position, "translation" | "rotation" | "scale", interpolation,
    key times (K,) s, values (K, W) or (K, 3, W) for CUBICSPLINE (in-tangent, value, out-tangent));
    rotations as (w, x, y, z)."""

    name: str
    channels: tuple

    @property
    def duration_s(self) -> float:
        return max((float(c[3][-1]) for c in self.channels), default=0.0)

    def sample(self, times, rest: tuple) -> tuple:
        """(translations (T, N, 3), rotations (T, N, 4), scales (T, N, 3)) at times (T,) s, looped over
        the clip's length; rest: the nodes' (translations, rotations, scales) where no channel is."""
        times = np.asarray(times, float)
        d = self.duration_s
        t = np.mod(times, d) if d > 0 else np.zeros_like(times)
        out = [np.broadcast_to(r, (len(times),) + r.shape).copy() for r in rest]
        slot = {"translation": 0, "rotation": 1, "scale": 2}
        for node, path, kind, keys, values in self.channels:
            out[slot[path]][:, node] = sample_channel(keys, values, kind, t, path == "rotation")
        return tuple(out)


def sample_channel(keys: np.ndarray, values: np.ndarray, kind: str, t: np.ndarray, rotation: bool) -> np.ndarray:
    """(T, W) one channel at times t: STEP holds, LINEAR lerps (slerps a rotation), CUBICSPLINE is
    glTF's Hermite spline; before the first key and after the last, the end values."""
    v = values[:, 1] if kind == "CUBICSPLINE" else values
    if len(keys) == 1:
        return np.broadcast_to(v[0], (len(t), v.shape[-1])).copy()
    i = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 2)
    dt = keys[i + 1] - keys[i]
    s = np.clip((t - keys[i]) / np.where(dt > 0, dt, 1.0), 0.0, 1.0)[:, None]
    if kind == "STEP":
        out = np.where(s >= 1.0, v[i + 1], v[i])
    elif kind == "CUBICSPLINE":
        s2, s3, h = s * s, s * s * s, dt[:, None]
        out = ((2 * s3 - 3 * s2 + 1) * v[i] + (s3 - 2 * s2 + s) * h * values[i, 2]
               + (-2 * s3 + 3 * s2) * v[i + 1] + (s3 - s2) * h * values[i + 1, 0])
    elif rotation:
        out = _slerp(v[i], v[i + 1], s)
    else:
        out = v[i] + s * (v[i + 1] - v[i])
    if rotation:
        out = out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
    return out


def _slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    dot = np.sum(q0 * q1, axis=1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    angle = np.arccos(np.clip(dot, -1.0, 1.0))
    small = angle < 1e-6
    sin = np.where(small, 1.0, np.sin(angle))
    w0 = np.where(small, 1.0 - s, np.sin((1.0 - s) * angle) / sin)
    w1 = np.where(small, s, np.sin(s * angle) / sin)
    return w0 * q0 + w1 * q1


@dataclass(frozen=True)
class CharacterFile:
    """A glTF character as read: nodes in depth-first order (parents first), their rest poses, the
    surface (joints index these nodes; in the file's units), clips, the VRM humanoid map (role -> node
    name) and what the reader noticed. node_index: each node's index in the file's nodes[]."""

    path: str
    names: tuple
    parents: tuple
    nodes: tuple
    mesh: CharacterMesh
    clips: tuple
    vrm: dict
    warnings: tuple = ()
    digest: str = ""
    n_materials: int = 0
    n_skins: int = 0
    node_index: tuple = ()
    vrm_version: str = ""
    mesh_nodes: tuple = ()        # positions of the nodes that carry a mesh
    look_at: tuple = ("", None)   # a VRM's look-at: ("bone" | "expression" | "", `anim.lookat.EyeRanges` | None)
    look_expressions: tuple = ()  # ((lookLeft | lookRight | lookUp | lookDown, ((mesh, target, weight), ...)), ...)
    frame_node: int = -1          # a character inside a set: the root node whose own axes face as glTF's (-1: the file's)

    def clip(self, name: str | None) -> Clip | None:
        if name is None:
            return None
        for c in self.clips:
            if c.name == name:
                return c
        have = ", ".join(repr(c.name) for c in self.clips) or "none"
        raise MotionError(f"clip {name!r} is not in {self.path}; its clips are {have}")

    def rest(self) -> tuple:
        """The nodes' rest (translations (N, 3), rotations (N, 4), scales (N, 3))."""
        return (np.array([n.translation for n in self.nodes], float), np.array([n.rotation for n in self.nodes], float),
                np.array([n.scale for n in self.nodes], float))

    def bones(self) -> frozenset | None:
        """The nodes a role may map to: all but the mesh nodes that are no skin joint nor an ancestor of one
        (a rig may hang its skinned meshes as `Robot_Head`, `Robot_ArmLeft` beside the bones; empties such as
        IK targets stay); None (every node) without a skin, where the mesh nodes are what moves."""
        joints = set()
        for j in {int(j) for p in self.mesh.skinned for j in p.joint_index}:
            while j >= 0 and j not in joints:
                joints.add(j)
                j = self.parents[j]
        parts = set(self.mesh_nodes) - joints
        return frozenset(j for j in range(len(self.nodes)) if j not in parts) if joints else None

    def cumulative_scale(self) -> np.ndarray:
        """(N,) each node's world scale at rest (its own and its ancestors', each the mean of its axes)."""
        out = np.ones(len(self.nodes))
        for j, (node, p) in enumerate(zip(self.nodes, self.parents)):
            out[j] = (out[p] if p >= 0 else 1.0) * float(np.mean(node.scale))
        return out


@dataclass(frozen=True)
class CharacterSource:
    """A glTF character placed in a scene: sample(times) gives its base Motion (metres, scene axes)."""

    file: CharacterFile
    clip: Clip | None
    skeleton: Skeleton            # every node, in metres (scene scale and node scales baked), + virtual eyes
    rig: GazeRig
    mesh: CharacterMesh           # in metres: joints index `skeleton`
    scale: float                  # the scene's scale (1 unless given)
    scale_how: str
    height_m: float
    placement: np.ndarray         # (4, 4) the file's root frame (metres) -> scene world
    ground: Trajectory
    eyes: str                     # "bones" | "add" | "none"
    translation_scale: np.ndarray  # (N,) metres per file unit of each node's translation (parent's scale)
    take: object = None           # TakeSource | None: a BVH take retargeted onto the nodes (`anim.retarget`)
    bvh_take: object = None       # TakeSource | None: that take on its own skeleton, for the BVH export
    path: Trajectory | None = None  # the clip carried along it (`placement` then puts the file at its ground point)
    facing: object = None         # `gazeiga.anim.facing.Facing`: where its face points, checked against its body
    rest_pose: tuple | None = None  # the nodes' (translations, rotations, scales) where no channel is: a skin
                                    # joint's bind pose (None: the nodes' rest TRS)
    eye_shapes: object = None     # `anim.lookat.EyeShapes` when eyes = "expressions": eq. 1's eyes as morph weights

    def morph_weights(self, motion: Motion) -> list:
        """[(T, M) float32 weights or None] per skinned part: its morph targets' weights at the motion's
        frames (the eyes' looks as expressions; 0 otherwise; None: the part has no targets)."""
        parts = self.mesh.skinned
        out = [None if p.morph is None else np.zeros((len(motion.times), len(p.morph)), np.float32) for p in parts]
        if self.eye_shapes is None:
            return out
        eyes = [self.rig.index("eye_l"), self.rig.index("eye_r")]
        looks = lookat.eye_looks(motion.local[:, eyes], self.rig.look[eyes])
        for mesh, target, weight in self.eye_shapes.contributions(looks):
            for p, w in zip(parts, out):
                if p.mesh == mesh and w is not None and 0 <= target < w.shape[1]:
                    w[:, target] += weight
        return [None if w is None else np.clip(w, 0.0, 1.0) for w in out]

    @cached_property
    def head_sphere(self) -> tuple | None:
        """(centre (3,) in the head joint's frame, radius m) around its head's vertices at time 0, or None
        (`gazeiga.anim.skin.head_sphere`): what the auto camera keeps in frame and the close-up frames."""
        return head_sphere(self.mesh, self.skeleton, self.rig.index("head"), self.sample([0.0]).world()[0])

    def hips(self, times, world: np.ndarray) -> np.ndarray:
        """(T, 3) where a camera keeps its hips: above its ground point (`standing_hips`)."""
        return standing_hips(self.ground, self.height_m, times)

    @property
    def n_nodes(self) -> int:
        return len(self.file.nodes)

    def pose_arrays(self, times) -> tuple:
        """The base motion's (translations, rotations (w, x, y, z), scales) of every node at scene times
        (T,), in the file's units and root frame: its clip's, or the retargeted take's."""
        rest = self.file.rest() if self.rest_pose is None else self.rest_pose
        if self.take is not None:
            rot, trans = self._take_locals(np.asarray(times, float))
            return trans / self.translation_scale[None, :, None], geometry.quaternions(rot), \
                np.broadcast_to(rest[2], (len(times),) + rest[2].shape).copy()
        if self.clip is None:
            return tuple(np.broadcast_to(r, (len(times),) + r.shape).copy() for r in rest)
        return self.clip.sample(times, rest)

    def animated(self) -> set:
        """{(node, "translation" | "rotation" | "scale")} that the base motion moves."""
        if self.take is not None:     # the nodes whose pose differs from their rest pose at any frame
            take, rest_rotations = self.take.take, geometry.quaternion_matrix(self.file.rest()[1])
            turning = np.abs(take.rotations - rest_rotations).max(axis=(0, 2, 3)) > 1e-9
            moving = np.abs(take.translations - take.skeleton.offsets).max(axis=(0, 2)) > 1e-9
            roots = {j for j, p in enumerate(self.file.parents) if p < 0}    # they carry the placement
            return ({(int(j), "rotation") for j in set(np.flatnonzero(turning)) | roots}
                    | {(int(j), "translation") for j in set(np.flatnonzero(moving)) | roots})
        rebound = set()     # the nodes shown in their bind pose, not their rest TRS: an export must say so
        if self.rest_pose is not None:
            turned = np.abs(np.abs(np.sum(self.rest_pose[1] * self.file.rest()[1], axis=1)) - 1.0) > 1e-9
            rebound = {(int(j), "rotation") for j in np.flatnonzero(turned)}
        return rebound | (set() if self.clip is None else {(node, p) for node, p, *_ in self.clip.channels})

    def _take_locals(self, times: np.ndarray) -> tuple:
        """(rotations (T, N, 3, 3), translations (T, N, 3) metres) of the retargeted take at scene times,
        root nodes carried from the take's placement into this character's, so that posed by
        `placement` the nodes stand where the take stands in the scene."""
        rot, trans = self.take.take.at(self.take.start_s + times)
        carry = np.linalg.inv(self.placement) @ self.take.placement
        for j in (j for j, p in enumerate(self.file.parents) if p < 0):
            node = carry @ geometry.rigid(rot[:, j], trans[:, j])
            rot[:, j], trans[:, j] = node[:, :3, :3], node[:, :3, 3]
        return rot, trans

    def sample(self, times) -> Motion:
        times = np.asarray(times, float)
        if self.take is not None:
            rot, trans = self._take_locals(times)
        else:
            trans, quats, _ = self.pose_arrays(times)
            rot = geometry.quaternion_matrix(quats)
            trans = trans * self.translation_scale[None, :, None]
        n, extra = len(times), self.skeleton.n_joints - self.n_nodes
        if extra:   # the virtual eyes: fixed in the head, unturned
            rot = np.concatenate([rot, np.broadcast_to(np.eye(3), (n, extra, 3, 3))], axis=1)
            trans = np.concatenate([trans, np.broadcast_to(self.skeleton.offsets[-extra:], (n, extra, 3))], axis=1)
        if self.path is None:
            root = np.broadcast_to(self.placement, (n, 4, 4)).copy()
        else:     # a walk cycle in place, carried along the scene's path as the procedural man is
            root = self.path.transforms(times) @ self.placement
        return Motion(self.skeleton, times, root, rot, trans, self.rig)


def place_character(char: CharacterFile, *, clip: str | None = None, position=(0.0, 0.0, 0.0),
                    heading_deg: float = 0.0, scale: float | None = None, joints: dict | None = None,
                    eyes: str | None = None, eyes_offset_m=(0.0, 0.0, 0.0), take=None, start_s: float = 0.0,
                    duration_s: float | None = None, path: Trajectory | None = None,
                    face_forward=None, root_pose: np.ndarray | None = None) -> CharacterSource:
    """Map the character's gaze joints, find its axes and size, and place it in the scene. take: a BVH
    `Take` to drive it instead of a clip, retargeted onto its nodes (`gazeiga.anim.retarget`), its window
    [start_s, start_s + duration_s] placed at `position` facing `heading_deg`, the soles on the ground.
    eyes_offset_m: (out, up, forward) metres each added eye (eyes = "add") moves from where it is found.
    path: a `Trajectory` that carries its clip (a walk cycle in place), instead of `position` and `heading_deg`.
    face_forward: (3,) the face's forward in the head's frame, when the file's forward is not (`anim.facing`).
    root_pose: (4, 4) his root frame -> world as a set places him (his parent's world transform at t = 0, its
    scale his units), instead of `position`, `heading_deg` and `scale`: he stands where the set has him.
    MotionError (one line) when it cannot be used."""
    if not char.mesh.skinned and not char.mesh.rigid:
        raise MotionError(f"{char.path}: the file has no mesh, so there is nothing to draw; export the character "
                          "with its mesh")
    if not char.mesh.skinned and all(char.parents[p.joint] < 0 for p in char.mesh.rigid):
        raise MotionError(f"{char.path}: no skin and no mesh on a bone: the character cannot move; export it with its "
                          "armature (a skinned mesh)")
    chosen = char.clip(clip)
    c = char.cumulative_scale()
    parent_scale = np.array([c[p] if p >= 0 else 1.0 for p in char.parents])
    k = 1.0 if scale is None else float(scale)
    if root_pose is not None:
        k = float(np.mean(np.linalg.norm(root_pose[:3, :3], axis=0)))
    rest_t, rest_q, _ = char.rest()
    skeleton = Skeleton(char.names, char.parents, rest_t * (k * parent_scale)[:, None], bones=char.bones())
    mesh = _in_metres(char.mesh, k * c)
    reference, skin, _ = facing.reference_rotations(skeleton, geometry.quaternion_matrix(rest_q), mesh.skinned)
    rest_world = forward_kinematics(skeleton, np.eye(4)[None], reference[None])[0]    # the face's reference pose
    floor, top = _vertical_extent(mesh, rest_world)
    height = top - floor
    how = "given" if scale is not None else "metres (glTF's unit)"
    if not HEIGHT_RANGE_M[0] <= height <= HEIGHT_RANGE_M[1]:
        wanted = float(f"{REFERENCE_HEIGHT_M / (height / k):.4g}")
        need = Need("character.scale", f"[character] scale = {wanted:g}", value=wanted)
        raise MotionError(f"{char.path}: the character is {height:.3g} m tall {'with scale = %g' % k if scale else 'in metres'}"
                          f", outside {HEIGHT_RANGE_M[0]}-{HEIGHT_RANGE_M[1]} m; give ", need, " to make it 1.75 m tall")
    given = {**char.vrm, **(joints or {})}
    mapping, why = map_joints(skeleton, given)
    for role in char.vrm:
        if role not in (joints or {}):
            why[role] = "VRM humanoid map"
    found = {r: j for r, j in mapping.items() if j is not None}
    axes, look, faced = _face_axes(char, skeleton, rest_world, found, skin, face_forward)
    rig = GazeRig(found, look, how=why)
    shapes = _eye_shapes(char, mesh)
    eyes = _eyes_mode(eyes, rig, char, shapes)
    if eyes == "bones" and char.look_at[0] == "bone":
        rig = replace(rig, eye_ranges=char.look_at[1])
    offset = np.asarray(eyes_offset_m, float)
    if np.any(offset != 0) and eyes != "add":
        raise MotionError(f"{char.path}: eyes_offset_m moves gazeiga's added eyes, but its eyes are \"{eyes}\"; give "
                          "eyes = \"add\" or remove eyes_offset_m")
    if eyes != "bones":
        skeleton, rig = _virtual_eyes(skeleton, rig, mesh, rest_world, height, eyes, offset)
    if path is not None:      # the path is where it stands and which way it faces, at every time
        if take is not None:
            raise MotionError(f"{char.path}: a BVH take brings its own path; give [[character.path]] only with "
                              "its own clip (a walk cycle in place), or remove it")
        position, heading_deg = (0.0, 0.0, 0.0), 0.0
    if root_pose is None:
        align = geometry.rot_y(np.radians(heading_deg)) @ axes.T
        placement = geometry.rigid(align, np.asarray(position, float) - np.array([0.0, floor, 0.0]))
    else:
        placement, position, heading_deg = _set_placement(root_pose, k, axes, rest_world[found["head"], :3, 3], floor)
    ground = path if path is not None else Trajectory.build([0.0], [np.asarray(position, float)], [heading_deg])
    placed = alone = None
    if take is not None:
        nodes = Skeleton(char.names, char.parents, skeleton.offsets[:len(char.names)], bones=skeleton.bones)
        window = dict(duration_s=duration_s, start_s=start_s, position=position, heading_deg=heading_deg)
        placed = place_retargeted(take, nodes, geometry.quaternion_matrix(rest_q), sole_m=floor, joints=given or None,
                                  **window)
        alone, ground = place_take(take, **window), placed.ground
    source = CharacterSource(char, chosen, skeleton, rig, mesh, k, how, float(height), placement, ground, eyes,
                             k * parent_scale, placed, alone, path, faced,
                             (rest_t, geometry.quaternions(reference), char.rest()[2]),
                             shapes if eyes == "expressions" else None)
    return replace(source, facing=_first_frame_check(source, face_forward is not None))


def _set_placement(root_pose: np.ndarray, k: float, axes: np.ndarray, head: np.ndarray, floor: float) -> tuple:
    """(placement (4, 4) rigid, ground position (3,), heading deg) of a character a set places: his root frame
    is his parent's (its scale k already in his metres); his ground point is under his head at his soles'
    height, his heading his forward's (axes (3, 3) left, up, forward in the root frame) about up."""
    placement = root_pose.copy()
    placement[:3, :3] /= k
    ground = geometry.apply(placement, np.array([head[0], floor, head[2]]))
    forward = placement[:3, :3] @ axes[:, 2]
    return placement, ground, float(np.degrees(np.arctan2(forward[0], forward[2])))


def _face_axes(char: CharacterFile, skeleton: Skeleton, reference: np.ndarray, joints: dict, skin: set,
               face_forward) -> tuple:
    """(axes (3, 3) left, up, forward in the file's root frame, look (N, 3, 3) each joint's look axes in
    its own frame, `facing.Facing` at the reference pose (J, 4, 4)): the file's forward carried into each
    joint's frame (or the scene's face_forward in the head's), refused when it is not where the body faces."""
    head, rotations = joints["head"], reference[:, :3, :3]
    axes = _file_axes(char)
    declared = {"0": "-Z (VRM 0.x)", "1": "+Z (VRM 1.0)"}.get(char.vrm_version, "+Z (glTF's convention)")
    how = f"the file's forward {declared}"
    eyes = facing.eye_axes(reference, joints, axes)
    if eyes is not None:
        axes, how = eyes, f"its eye bones' left to right, within {facing.AGREE_DEG:.0f} deg of {how}"
    how += ", carried by " + ("the skin's bind pose" if head in skin else "its nodes' rest pose")
    if face_forward is not None:
        axes, head_look = facing.given_face_axes(face_forward, rotations[head], axes[:, 1])
        how = "[character] face_forward"
    look = np.swapaxes(rotations, 1, 2) @ axes
    if face_forward is not None:
        for j in {head} | {joints[e] for e in ("eye_l", "eye_r") if e in joints}:
            look[j] = rotations[j].T @ rotations[head] @ head_look
    forward = rotations[head] @ look[head][:, 2]
    cues = facing.body_cues(reference, skeleton, joints, axes[:, 1])
    angle = facing.angle_to_body(forward, cues, axes[:, 1])
    if face_forward is None and angle > facing.SQUARE_DEG:
        raise facing.refusal(f"{char.path}: its face (forward {facing.vector(forward)} in the file: {how}) is "
                             f"{angle:.0f} deg from where its body faces", cues,
                             rotations[head].T @ geometry.unit(sum(cues.values())),
                             "turn it the wrong way" if angle > facing.AGREE_DEG else f"miss by up to {angle:.0f} deg")
    return axes, look, facing.Facing(forward, how, cues, angle)


def _first_frame_check(source: CharacterSource, given: bool) -> facing.Facing:
    """The face at the base motion's first frame against the body's facing there: a look aside within a
    neck's reach is said; further is refused (unless the scene gave face_forward)."""
    world = source.sample([0.0]).world()[0]
    head, up = source.rig.index("head"), np.array([0.0, 1.0, 0.0])
    cues = facing.body_cues(world, source.skeleton, source.rig.joints, up)
    angle = facing.angle_to_body(world[head, :3, :3] @ source.rig.look[head][:, 2], cues, up)
    if not angle > facing.AGREE_DEG:
        return source.facing
    start = f"its base motion starts with the face turned {angle:.0f} deg from its body"
    if angle > facing.NECK_REACH_DEG and not given:
        raise facing.refusal(f"{source.file.path}: {start}, beyond a neck's reach", cues,
                             world[head, :3, :3].T @ geometry.unit(sum(cues.values())))
    note = f"{start}: a clip or take that looks aside (the face's axes are from {source.facing.how}, not that frame)"
    return replace(source.facing, notes=source.facing.notes + (note,))


def _file_axes(char: CharacterFile) -> np.ndarray:
    """(3, 3) columns (left, up, forward) of the character in its file's root frame: +X, +Y, +Z by glTF's
    spec; VRM 0.x faces -Z (Unity's convention, kept by its exporters); a character inside a set: those of
    his own node's frame (`frame_node`), turned as the set turns him."""
    base = np.diag([-1.0, 1.0, -1.0]) if char.vrm_version == "0" else np.eye(3)
    if char.frame_node >= 0:       # a character in a set faces +Z in his own node's frame (Blender's armature)
        return geometry.quaternion_matrix(char.nodes[char.frame_node].rotation) @ base
    return base


def _in_metres(mesh: CharacterMesh, scale: np.ndarray) -> CharacterMesh:
    """The surface with each node's world scale (N,) baked in: a skin joint's inverse bind gets its
    joint's scale, a rigid part's vertices its node's, so rigid world transforms pose them in metres."""
    skinned = []
    for p in mesh.skinned:
        s = np.broadcast_to(np.eye(4), p.inverse_bind.shape).copy()
        s[:, :3, :3] *= scale[p.joint_index][:, None, None]
        skinned.append(replace(p, inverse_bind=s @ p.inverse_bind))
    rigid = [replace(p, positions=(p.positions * scale[p.joint]).astype(np.float32)) for p in mesh.rigid]
    return CharacterMesh(tuple(skinned), tuple(rigid))


def rest_points(mesh: CharacterMesh, world: np.ndarray) -> list:
    """[(V, 3) each part's vertices posed by world transforms (J, 4, 4)], skinned then rigid."""
    out = [skin_positions(p, world) for p in mesh.skinned]
    return out + [geometry.apply(world[p.joint], p.positions) for p in mesh.rigid]


def _vertical_extent(mesh: CharacterMesh, world: np.ndarray) -> tuple[float, float]:
    ys = np.concatenate([pts[:, 1] for pts in rest_points(mesh, world) if len(pts)])
    return float(ys.min()), float(ys.max())


def _eye_shapes(char: CharacterFile, mesh: CharacterMesh) -> lookat.EyeShapes | None:
    """Its eyes by morph weights: a VRM's look-at expressions (weights by its range maps when it looks
    by expressions, else 90 deg -> 1), or ARKit eyeLook* shapes on its skinned parts; None."""
    if char.look_expressions:
        kind, ranges = char.look_at
        if kind != "expression" or ranges is None:
            full = lookat.RangeMap(90.0, 1.0)
            ranges = lookat.EyeRanges(full, full, full, full, source="VRM")
        return lookat.vrm_expressions(char.look_expressions, ranges, f"VRM {char.vrm_version}.x"
                                      if char.vrm_version == "0" else "VRM 1.0")
    return lookat.arkit_shapes(mesh.skinned)


def _eyes_mode(eyes: str | None, rig: GazeRig, char: CharacterFile, shapes) -> str:
    has = "eye_l" in rig.joints
    if eyes is None:
        return "bones" if has else "expressions" if shapes is not None else "add"
    if eyes == "expressions" and shapes is None:
        raise MotionError(f"{char.path}: eyes = \"expressions\" but it has no VRM look-at expressions (lookLeft, ...) "
                          "nor ARKit eye shapes (eyeLookInLeft, ...) on a skinned mesh; give eyes = \"add\" or \"none\"")
    if eyes == "bones" and not has:
        raise MotionError(f"{char.path}: eyes = \"bones\" but the character has no eye bones; give eyes = \"add\" "
                          "(gazeiga's eyeballs in its head), \"none\", or name them in joints = { eye_l = ..., eye_r = ... }")
    return eyes


def _virtual_eyes(skeleton: Skeleton, rig: GazeRig, mesh: CharacterMesh, world: np.ndarray, height: float,
                  eyes: str, offset: np.ndarray) -> tuple[Skeleton, GazeRig]:
    """Eye joints added in the head (where from the head's own vertices, in the face's axes; else where
    the procedural man's eyes are for this height), moved by `offset` (out, up, forward), looking where
    the head looks."""
    head = rig.index("head")
    face = world[head, :3, :3] @ rig.look[head]            # (3, 3) the face's axes in the root frame
    # the head joint and what hangs below it (its face and hair bones, a helmet): a head skinned to
    # several bones keeps its whole height
    pts = head_points(mesh, skeleton, head, world)
    if len(pts) >= 8:
        local = (pts - world[head, :3, 3]) @ face            # in the face's axes: left, up, forward
        sockets = _sockets(local, EYE_DEPTH_M * height / REFERENCE_HEIGHT_M)
    else:
        man = humanoid(height)
        sockets = man.offsets[man.indices("eye_l", "eye_r")]
    sockets = sockets + np.array([[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]]) * offset   # out: away from the middle
    offsets = sockets @ rig.look[head].T                     # the face's axes -> the head's own frame
    n = skeleton.n_joints
    sk = Skeleton(skeleton.names + VIRTUAL_EYES, skeleton.parents + (head, head),
                  np.concatenate([skeleton.offsets, offsets]), bones=skeleton.bones and skeleton.bones | {n, n + 1})
    look = np.concatenate([rig.look, rig.look[[head, head]]])
    how = {**(rig.how or {}), "eye_l": f"{eyes}: gazeiga's eyes in the head", "eye_r": f"{eyes}: gazeiga's eyes in the head"}
    return sk, GazeRig({**rig.joints, "eye_l": n, "eye_r": n + 1}, look, virtual_eyes=True, how=how)


def _sockets(local: np.ndarray, depth: float) -> np.ndarray:
    """(2, 3) the eyes' centres (left, right) from the head's vertices (P, 3) in the face's axes (left,
    up, forward): 0.6 of the head's height up, 0.2 of its width either side of its middle, `depth`
    behind its front surface there (a round head's front is further back at the eyes than at its nose),
    never behind the head's middle."""
    lo, hi = local.min(axis=0), local.max(axis=0)
    size = np.maximum(hi - lo, 1e-6)
    up = lo[1] + 0.6 * size[1]
    middle = (lo[2] + hi[2]) / 2
    front_half = local[local[:, 2] >= middle]
    across = (lo[0] + hi[0]) / 2 + np.array([0.2, -0.2]) * size[0]
    front = [_surface_at(front_half, x, up) for x in across]
    return np.array([[x, up, max(z - depth, middle)] for x, z in zip(across, front)])


def _surface_at(points: np.ndarray, x: float, y: float) -> float:
    """The depth (z) of the surface through `points` at (x, y): a plane fitted to the nearest few in
    (x, y), so neither the frontmost nor the mean of them (both off on a curved head), and never in front
    of the frontmost of them."""
    nearest = points[np.argsort(np.hypot(points[:, 0] - x, points[:, 1] - y))[:SURFACE_VERTICES]]
    design = np.column_stack([np.ones(len(nearest)), nearest[:, 0] - x, nearest[:, 1] - y])
    at = np.linalg.lstsq(design, nearest[:, 2], rcond=None)[0][0]
    return float(min(at, nearest[:, 2].max()))


def posed_mesh(source: CharacterSource, motion: Motion, frame: int) -> list:
    """[(V, 3)] the surface's vertices at one frame of a motion of this character, scene metres."""
    return rest_points(source.mesh, motion.world()[frame])
