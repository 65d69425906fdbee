"""A character's own surface as plain arrays: skinned parts that follow several joints (linear blend
skinning) and rigid parts that hang off one joint (a helmet, a prop). The glTF reader
(`gazeiga.formats`) fills these; the renderer's skinned body draws them; pure numpy here.

Joints are indices into the `Skeleton` of the character's `Motion`, so the per-frame world
transforms the gaze controller poses (`Motion.world()`, (T, J, 4, 4), scene metres) drive the surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim import geometry

REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT = 10497, 33071, 33648     # glTF's (OpenGL's) wrap modes
NEAREST, LINEAR = 9728, 9729                                       # and filters; the mipmapped ones:
MIN_FILTERS = (NEAREST, LINEAR, 9984, 9985, 9986, 9987)           # NEAREST/LINEAR_MIPMAP_NEAREST/LINEAR


@dataclass(frozen=True, eq=False)
class Texture:
    """A base colour texture as its file gives it: image (H, W, 4) uint8 sRGB, row 0 the image's top
    (glTF's v = 0); its sampler's wrap (s, t) and filters as glTF's enums (None where the file leaves
    the choice: linear magnification, trilinear mipmaps). eq=False: parts that use one texture share
    the object, so the renderer uploads it once."""

    image: np.ndarray
    wrap: tuple = (REPEAT, REPEAT)
    mag_filter: int | None = None
    min_filter: int | None = None
    name: str = ""


@dataclass(frozen=True)
class SkinnedPart:
    """One skinned primitive in its bind pose.

    positions, normals (V, 3) float32 in the bind space (the space `inverse_bind` maps into a joint's
    frame); colors (V, 4) uint8 (the material's base colour factor x COLOR_0); faces (F, 3) uint32;
    joints (V, 4) int indices into `joint_index`; weights (V, 4) float32 summing to 1 per vertex;
    joint_index (S,) int: the skeleton joint of each skin joint; inverse_bind (S, 4, 4) float (the
    file's). The skeleton's world transforms carry the placement (scale, heading, position), so
    world @ inverse_bind takes a bind-space vertex to scene metres. morph (M, V, 3) float32: its morph
    targets' position offsets in the bind space (None: none), applied before skinning; mesh, node: its
    mesh's and node's index in the file (its morph weights are the mesh's); target_names: the mesh's."""

    positions: np.ndarray
    normals: np.ndarray
    colors: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    weights: np.ndarray
    joint_index: np.ndarray
    inverse_bind: np.ndarray
    name: str = ""
    morph: np.ndarray | None = None
    mesh: int = -1
    node: int = -1
    target_names: tuple = ()
    uv: np.ndarray | None = None
    texture: Texture | None = None


@dataclass(frozen=True)
class RigidPart:
    """A primitive that moves with one joint: positions, normals (V, 3) in that joint's frame
    (scene metres), colors (V, 4) uint8, faces (F, 3) uint32; uv, texture as a SkinnedPart's."""

    positions: np.ndarray
    normals: np.ndarray
    colors: np.ndarray
    faces: np.ndarray
    joint: int
    name: str = ""
    uv: np.ndarray | None = None
    texture: Texture | None = None


@dataclass(frozen=True)
class CharacterMesh:
    """Everything drawn for a user's character: its skinned and rigid parts."""

    skinned: tuple = ()
    rigid: tuple = ()

    @property
    def n_triangles(self) -> int:
        return int(sum(len(p.faces) for p in (*self.skinned, *self.rigid)))


def skin_matrices(part: SkinnedPart, world: np.ndarray) -> np.ndarray:
    """(S, 4, 4) per skin joint: world (J, 4, 4) of the skeleton joint @ its inverse bind matrix."""
    return world[part.joint_index] @ part.inverse_bind


def skin_positions(part: SkinnedPart, world: np.ndarray) -> np.ndarray:
    """(V, 3) the part's vertices posed by one frame's joint world transforms (J, 4, 4): the
    reference linear blend skinning, sum_k w_k M_{j_k} v (the renderer may do it faster)."""
    m = skin_matrices(part, world)                                   # (S, 4, 4)
    blended = np.einsum("vk,vkab->vab", part.weights, m[part.joints])  # (V, 4, 4)
    return np.einsum("vab,vb->va", blended[:, :3, :3], part.positions) + blended[:, :3, 3]


HEAD_WEIGHT = 0.5            # a vertex belongs to the head when this share of its weight is on the head's joints


def dense_weights(part: SkinnedPart) -> np.ndarray:
    """(V, S) float32 each vertex's weight on each skin joint (a joint listed twice for a vertex adds up)."""
    V, S = len(part.positions), len(part.joint_index)
    weights = np.zeros((V, S), np.float32)
    np.add.at(weights, (np.repeat(np.arange(V), part.joints.shape[1]), part.joints.ravel()),
              part.weights.ravel().astype(np.float32))
    return weights


def head_points(mesh: CharacterMesh, skeleton, head: int, world: np.ndarray) -> np.ndarray:
    """(P, 3) the vertices the head carries, posed by `world` (J, 4, 4): skinned ones with HEAD_WEIGHT
    of their weight on the head joint or a joint below it (face, jaw, hair), and the rigid parts hung on
    those joints (a helmet, a hat). skeleton: a `gazeiga.anim.motion.Skeleton`."""
    below = sorted(j for j in range(skeleton.n_joints) if head in skeleton.ancestors(j))
    points = []
    for part in mesh.skinned:
        on_head = np.isin(part.joint_index, below)
        mine = dense_weights(part)[:, on_head].sum(axis=1) >= HEAD_WEIGHT
        if mine.any():
            points.append(skin_positions(part, world)[mine])
    points += [geometry.apply(world[p.joint], p.positions) for p in mesh.rigid if p.joint in below]
    return np.concatenate(points) if points else np.zeros((0, 3))


def head_sphere(mesh: CharacterMesh, skeleton, head: int, rest_world: np.ndarray) -> tuple | None:
    """(centre (3,) in the head joint's frame, radius m) around the head's vertices at rest (the centre of
    their box, the farthest of them from it), or None when no vertex hangs on the head."""
    points = head_points(mesh, skeleton, head, rest_world)
    if not len(points):
        return None
    centre, radius = geometry.bounding_sphere(points)
    return geometry.apply(np.linalg.inv(rest_world[head]), centre), radius
