"""What is drawn for the character: the body interface and the two rigid bodies.

A `Body` lists its meshes once (the scene graph uploads each once) and, for a posed motion, says per
frame where each mesh is (a rigid world pose), which meshes take new vertices (a skinned mesh: world
positions and normals each frame, its pose the identity), and bounding spheres: of each mesh (the
views skip meshes they cannot see), of the whole character and of its head (the face close-up frames
the head sphere, whatever the body). Implementations: `ProceduralBody` (the procedural man),
`CapsuleBody` (capsules on a take's bones), `gazeiga.render.skinned.SkinnedBody` (a user's skinned
character). `GazeigaFace` is gazeiga's own head and eyes, an optional part any body may wear.
`body_for(scene)` picks the scene's body. Plain numpy: no GL here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import REFERENCE_HEIGHT_M, Motion, humanoid
from gazeiga.anim.scene import TakeCharacter
from gazeiga.errors import RenderError
from gazeiga.render.bone_capsules import body_parts
from gazeiga.render.meshes import DEFAULT_COLORS, face_parts, head_sphere, humanoid_parts

FACE = ("head", "eye_l", "eye_r")
LODS = ("all", "main", "closeup")


@dataclass(frozen=True)
class BodyMesh:
    """One mesh drawn for the character. part: positions (V, 3), normals (V, 3), colours (V, 3) RGB or
    (V, 4) RGBA in [0, 1], faces (F, 3), in its node's frame (world for a dynamic mesh, at its bind or
    first pose). lod: drawn in "all" views, the "main" view only or the "closeup" only. dynamic: its
    vertices change every frame (`BodyPose.vertices`) and its pose is the identity. texture: a base
    colour texture (`gazeiga.anim.skin.Texture`) sampled at uv (V, 2) (glTF's convention), or None."""

    part: tuple
    lod: str = "all"
    dynamic: bool = False
    name: str = ""
    uv: np.ndarray | None = None
    texture: object = None


@dataclass(frozen=True)
class BodyPose:
    """The body over a clip of T frames and M meshes: poses (T, M, 4, 4) each mesh's world pose;
    spheres (T, M, 4) each mesh's world bounding sphere (centre x, y, z, radius m); whole (T, 4) and
    head (T, 4) the spheres of the whole character and of its head; vertices(k): frame k's
    [(mesh index, positions (V, 3) float32, normals (V, 3) float32)] of the dynamic meshes, in world
    metres (empty for a rigid body)."""

    poses: np.ndarray
    spheres: np.ndarray
    whole: np.ndarray
    head: np.ndarray
    vertices: Callable[[int], list]


class Body:
    """What is drawn for the character. Subclasses set `meshes` (tuple of BodyMesh) and
    `head_radius_m` (the head sphere's radius, which sets the close-up's focal length) and implement
    `pose`; `check` refuses a motion the body cannot be drawn with."""

    meshes: tuple = ()
    head_radius_m: float = 0.0

    def check(self, motion: Motion) -> None:
        if len(motion.times) == 0:
            raise RenderError("the motion has no frames to render")

    def pose(self, motion: Motion, world: np.ndarray) -> BodyPose:
        """The body over `motion`; world: its (T, J, 4, 4) joint world transforms (motion.world())."""
        raise NotImplementedError


def local_sphere(part: tuple) -> tuple:
    """(centre (3,), radius m) around a part's positions: the centre of their box, the farthest point."""
    return geometry.bounding_sphere(part[0])


def rigid_spheres(spheres: list, poses: np.ndarray) -> np.ndarray:
    """(T, M, 4) world spheres of rigid meshes: spheres [(centre (3,) in its frame, radius)] per mesh,
    poses (T, M, 4, 4)."""
    T, M = poses.shape[:2]
    out = np.empty((T, M, 4))
    for m, (centre, radius) in enumerate(spheres):
        out[:, m, :3] = geometry.apply(poses[:, m], np.broadcast_to(centre, (T, 3)))
        out[:, m, 3] = radius
    return out


def enclosing_sphere(spheres: np.ndarray) -> np.ndarray:
    """(T, 4) a sphere around all of spheres (T, N, 4) each frame (around their boxes' centre)."""
    lo = (spheres[..., :3] - spheres[..., 3:]).min(axis=1)
    hi = (spheres[..., :3] + spheres[..., 3:]).max(axis=1)
    centre = 0.5 * (lo + hi)
    radius = (np.linalg.norm(spheres[..., :3] - centre[:, None], axis=2) + spheres[..., 3]).max(axis=1)
    return np.concatenate([centre, radius[:, None]], axis=1)


def _no_vertices(k: int) -> list:
    return []


class GazeigaFace:
    """gazeiga's own head and eyeballs (scaled by s = height / 1.75 m), in two levels of detail: a light
    one for the main view, a fine one for the close-up. Both ride on the rig's look frames: the head on
    the head's, each eyeball in its socket of our head, turning as the eye joint does (a virtual one when
    the skeleton has none). head=False: the eyeballs alone (for a character with a head of its own);
    sockets (2, 3): then where their centres sit in the head's look frame (m; default: our head's)."""

    def __init__(self, s: float, colors: dict, *, head: bool = True, sockets: np.ndarray | None = None):
        roles = FACE if head else FACE[1:]
        self.roles = roles
        self.meshes = tuple(BodyMesh(p, lod, name=role) for detail, lod in ((0, "main"), (1, "closeup"))
                            for role, p in face_parts(s, colors, detail=detail).items() if role in roles)
        man = humanoid(REFERENCE_HEIGHT_M * s)
        ours = man.offsets[man.indices("eye_l", "eye_r")]            # our eyes' centres in the head's look frame
        self.sockets = ours if sockets is None else np.asarray(sockets, float).reshape(2, 3)
        self.head_sphere = head_sphere(s)                           # (centre in the head's look frame, radius)

    def poses(self, motion: Motion, world: np.ndarray) -> np.ndarray:
        """(T, M, 4, 4) world poses of self.meshes."""
        rig = motion.gaze_rig
        head = rig.look_frames(world, "head")
        face = {"head": head}
        for k, eye in enumerate(("eye_l", "eye_r")):
            pose = rig.look_frames(world, eye)
            pose[:, :3, 3] = geometry.apply(head, np.broadcast_to(self.sockets[k], (len(head), 3)))
            face[eye] = pose
        return np.stack([face[m.name] for m in self.meshes], axis=1)

    def head_spheres(self, motion: Motion, world: np.ndarray) -> np.ndarray:
        """(T, 4) the world sphere around our head (its look frame carries it)."""
        head = motion.gaze_rig.look_frames(world, "head")
        centre = geometry.apply(head, np.broadcast_to(self.head_sphere[0], (len(head), 3)))
        return np.concatenate([centre, np.full((len(head), 1), self.head_sphere[1])], axis=1)


class RigidBody(Body):
    """Meshes that each hang off one joint (by name), wearing gazeiga's face."""

    def __init__(self, parts: dict, face: GazeigaFace):
        self.joints = tuple(parts)
        self.face = face
        self.meshes = tuple(BodyMesh(p, name=j) for j, p in parts.items()) + face.meshes
        self.head_radius_m = face.head_sphere[1]
        self._spheres = [local_sphere(m.part) for m in self.meshes]

    def check(self, motion: Motion) -> None:
        missing = [j for j in self.joints if j not in motion.skeleton.names]
        if missing:
            raise RenderError(f"the motion's skeleton has no joint(s) {', '.join(missing)}; "
                              "render the scene's own base motion (gazeiga.anim.placed.PlacedScene.base_motion)")
        super().check(motion)

    def pose(self, motion: Motion, world: np.ndarray) -> BodyPose:
        sk = motion.skeleton
        body = world[:, [sk.index(j) for j in self.joints]]
        poses = np.concatenate([body, self.face.poses(motion, world)], axis=1)
        spheres = rigid_spheres(self._spheres, poses)
        return BodyPose(poses, spheres, enclosing_sphere(spheres), self.face.head_spheres(motion, world), _no_vertices)


class ProceduralBody(RigidBody):
    """The procedural man (`gazeiga.anim.motion.humanoid`): a rigid part per joint, gazeiga's face."""

    def __init__(self, height_m: float, colors: dict):
        s = height_m / REFERENCE_HEIGHT_M
        parts = {j: p for j, p in humanoid_parts(s, colors).items() if j not in FACE}
        super().__init__(parts, GazeigaFace(s, colors))


class CapsuleBody(RigidBody):
    """Capsules on a take's bones (`gazeiga.render.bone_capsules.body_parts`), gazeiga's face on its head."""

    def __init__(self, skeleton, rig, height_m: float, colors: dict, mover: int = 0):
        s = height_m / REFERENCE_HEIGHT_M
        super().__init__(body_parts(skeleton, rig, s, colors, mover=mover), GazeigaFace(s, colors))


def character_colors(scene) -> dict:
    """The character's colours: the defaults, overridden by the scene's."""
    return {**DEFAULT_COLORS, **{k: tuple(v) for k, v in scene.character.colors.items()}}


def body_for(scene) -> Body:
    """The body drawn for the (placed) scene's character: capsules on a take's bones, else the procedural
    man. (A character with its own mesh: `gazeiga.render.skinned.scene_body`, which the renderer asks.)"""
    source, colors = scene.motion_source, character_colors(scene)
    if isinstance(scene.character, TakeCharacter):
        return CapsuleBody(source.skeleton, source.rig, source.height_m, colors, source.mover)
    return ProceduralBody(source.height_m, colors)
