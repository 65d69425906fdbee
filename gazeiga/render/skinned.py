"""The skinned body: a user's character (`gazeiga.anim.skin.CharacterMesh`) drawn with linear blend
skinning every frame.

Each skinned part is one dynamic mesh: per frame, one BLAS product (in row blocks) blends the skin joints' matrices
per vertex, (V, S) weights @ (S, 12) top rows of world @ inverse_bind, and the blended 3x4 per vertex
moves its bind position and turns its normal (renormalised); the renderer writes both in place into
the part's GL vertex buffer. Measured here (20k vertices, 60 joints) that costs less than a new
primitive a frame or a skinning vertex shader under llvmpipe. Rigid parts hang off their joint as
rigid meshes. gazeiga's eyeballs (or whole face) may be worn as well (`GazeigaFace`). A part's morph
targets (eyes = "expressions": the eyes' looks as weights) move its bind vertices first, on the CPU.

Bounds without skinning every frame: a vertex is a convex blend of its skin joints' images
M_s v = W_j (B_s v), each within |L_j| |B_s v| of joint j's origin (B_s its inverse bind, L_j the
linear part of j's world transform, |L_j| its largest singular value), so each part lies in the union
of one ball per skin joint; the head's sphere is the one its placed scene fitted once, at the base motion's
first frame, in the head joint's frame (`gazeiga.anim.placed.PlacedScene.head_sphere`).
"""

from __future__ import annotations

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import REFERENCE_HEIGHT_M, Motion
from gazeiga.anim.scene import MeshCharacter
from gazeiga.anim.skin import CharacterMesh, SkinnedPart, dense_weights
from gazeiga.errors import RenderError
from gazeiga.render.bodies import (
    Body,
    BodyMesh,
    BodyPose,
    GazeigaFace,
    body_for,
    character_colors,
    enclosing_sphere,
    local_sphere,
    rigid_spheres,
)

# OpenBLAS splits a product over threads above M*N*K = 4 * 65536; on 2 shared cores, next to llvmpipe's
# threads, that made the (V, S) @ (S, 12) product 18 ms a frame for 10k vertices instead of 0.6 ms on one
# thread, so the product runs in row blocks under that size.
BLAS_ONE_THREAD = 4 * 65536 - 1


class SkinnedPose:
    """Per-vertex blending of one skinned part: dense weights (V, S) float32 and its bind vertices."""

    def __init__(self, part: SkinnedPart):
        V, S = len(part.positions), len(part.joint_index)
        weights = dense_weights(part)
        self.weights, self.part = weights, part
        self._blended = np.empty((V, 12), np.float32)
        step = max(64, BLAS_ONE_THREAD // (12 * S))
        self._blocks = [slice(a, a + step) for a in range(0, V, step)]
        self.positions = np.ascontiguousarray(part.positions, np.float32)
        self.normals = np.ascontiguousarray(part.normals, np.float32)
        bound = np.einsum("sab,vb->sva", part.inverse_bind[:, :3, :3], part.positions) + part.inverse_bind[:, None, :3, 3]
        distance = np.linalg.norm(bound, axis=2)                                              # (S, V)
        self.morph = None if part.morph is None else np.ascontiguousarray(part.morph, np.float32)
        if self.morph is not None:   # weights in [0, 1]: a vertex moves at most the sum of its offsets
            slack = np.linalg.norm(self.morph, axis=2).sum(axis=0)                              # (V,)
            distance = distance + np.linalg.norm(part.inverse_bind[:, :3, :3], ord=2, axis=(1, 2))[:, None] * slack
        reach = np.where(weights.T > 0, distance, 0.0)                                        # (S, V)
        self.used = weights.any(axis=0)      # (S,) skin joints that move a vertex
        self.reach = reach.max(axis=1)[self.used]   # their farthest vertex, in their joint's frame before scale

    def matrices(self, world: np.ndarray) -> np.ndarray:
        """(T, S, 12) float32: the top 3x4 of world (T, J, 4, 4) of each skin joint @ its inverse bind."""
        m = world[:, self.part.joint_index] @ self.part.inverse_bind
        return np.ascontiguousarray(m[:, :, :3, :].reshape(len(world), -1, 12), np.float32)

    def vertices(self, matrices: np.ndarray, morph: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Positions and unit normals (V, 3) float32 posed by one frame's matrices (S, 12), its morph
        targets first weighted by morph (M,) (None: its base shape; normals keep the base's)."""
        for rows in self._blocks:               # small enough that OpenBLAS runs each on one thread
            np.matmul(self.weights[rows], matrices, out=self._blended[rows])
        blended = self._blended.reshape(-1, 3, 4)                                             # (V, 3, 4)
        linear = blended[:, :, :3]
        shape = self.positions
        if morph is not None and self.morph is not None and np.any(morph):
            shape = shape + np.tensordot(morph.astype(np.float32), self.morph, axes=1)
        positions = np.einsum("vab,vb->va", linear, shape) + blended[:, :, 3]
        normals = np.einsum("vab,vb->va", linear, self.normals)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        return positions, normals

    def spheres(self, world: np.ndarray) -> np.ndarray:
        """(T, S, 4) one world ball per skin joint that holds every vertex it moves (see the module)."""
        joint = world[:, self.part.joint_index[self.used]]
        scale = np.linalg.norm(joint[..., :3, :3], ord=2, axis=(-2, -1))                       # (T, S)
        return np.concatenate([joint[..., :3, 3], (scale * self.reach)[..., None]], axis=2)


def _colours(rgba: np.ndarray) -> np.ndarray:
    return np.asarray(rgba, float) / (255.0 if np.asarray(rgba).dtype == np.uint8 else 1.0)


class SkinnedBody(Body):
    """A user's character: its skinned parts skinned every frame, its rigid parts on their joints, and
    optionally gazeiga's face (`face`, e.g. GazeigaFace(s, colors, head=False): eyeballs only).

    mesh: the character's surface; joints index `skeleton` (the Motion's); head: the skeleton joint
    of its head; head_sphere: (centre (3,) in the head joint's frame, radius m) around every vertex the
    head carries (`gazeiga.anim.skin.head_sphere`), or None when none does (then gazeiga's head in
    `face` is its head)."""

    def __init__(self, mesh: CharacterMesh, skeleton, head: int, head_sphere: tuple | None,
                 face: GazeigaFace | None = None, morph_weights=None):
        if not mesh.skinned and not mesh.rigid:
            raise RenderError("the character mesh has no parts to draw")
        self.skeleton, self.mesh, self.face = skeleton, mesh, face
        self.morph_weights = morph_weights     # motion -> [(T, M) or None] per skinned part (None: base shapes)
        self._skins = [SkinnedPose(p) for p in mesh.skinned]
        self._rigid_spheres = [local_sphere((p.positions,)) for p in mesh.rigid]
        self.meshes = (tuple(BodyMesh((p.positions, p.normals, _colours(p.colors), p.faces), dynamic=True, name=p.name,
                                      uv=p.uv, texture=p.texture) for p in mesh.skinned)
                       + tuple(BodyMesh((p.positions, p.normals, _colours(p.colors), p.faces), name=p.name, uv=p.uv,
                                        texture=p.texture) for p in mesh.rigid)
                       + (face.meshes if face is not None else ()))
        self._face_spheres = [] if face is None else [local_sphere(m.part) for m in face.meshes]
        self.head = head
        self._head_centre, self.head_radius_m = self._head(head_sphere)

    def _head(self, sphere: tuple | None) -> tuple:
        """(centre (3,) in the head joint's frame or None: gazeiga's head, radius m)."""
        if sphere is None:
            if self.face is None or "head" not in self.face.roles:
                raise RenderError("no vertex of the character mesh hangs on its head joint: nothing for the "
                                  "face close-up to frame")
            return None, self.face.head_sphere[1]        # gazeiga's head is the head: its sphere
        return sphere

    def check(self, motion: Motion) -> None:
        used = max([int(p.joint_index.max()) for p in self.mesh.skinned] + [p.joint for p in self.mesh.rigid])
        if motion.skeleton.n_joints <= max(used, self.head):
            raise RenderError(f"the character mesh moves joint {max(used, self.head)} but the motion's skeleton has "
                              f"{motion.skeleton.n_joints} joints; render the character's own motion")
        super().check(motion)

    def pose(self, motion: Motion, world: np.ndarray) -> BodyPose:
        T = len(world)
        eye = np.broadcast_to(np.eye(4), (T, len(self._skins), 4, 4))
        rigid = world[:, [p.joint for p in self.mesh.rigid]]
        parts = [eye, rigid]
        skins = [enclosing_sphere(s.spheres(world)) for s in self._skins]
        spheres = [np.stack(skins, axis=1) if skins else np.empty((T, 0, 4)), rigid_spheres(self._rigid_spheres, rigid)]
        if self.face is not None:
            face = self.face.poses(motion, world)
            parts.append(face)
            spheres.append(rigid_spheres(self._face_spheres, face))
        poses, spheres = np.concatenate(parts, axis=1), np.concatenate(spheres, axis=1)
        if self._head_centre is None:
            head = self.face.head_spheres(motion, world)
        else:
            centre = geometry.apply(world[:, self.head], np.broadcast_to(self._head_centre, (T, 3)))
            head = np.concatenate([centre, np.full((T, 1), self.head_radius_m)], axis=1)
        matrices = [s.matrices(world) for s in self._skins]
        morphs = self.morph_weights(motion) if self.morph_weights is not None else [None] * len(self._skins)

        def vertices(k: int) -> list:
            return [(m, *s.vertices(matrices[m][k], None if morphs[m] is None else morphs[m][k]))
                    for m, s in enumerate(self._skins)]

        return BodyPose(poses, spheres, enclosing_sphere(spheres), head, vertices)


def scene_body(scene) -> Body:
    """The body drawn for the (placed) scene's character: its own mesh when it has one (a glTF
    character, its `gazeiga.anim.character.CharacterSource`; gazeiga's eyeballs in the sockets its virtual
    eyes were placed in when eyes = "add"), else `gazeiga.render.bodies.body_for`."""
    if not isinstance(scene.character, MeshCharacter):
        return body_for(scene)
    source, face = scene.motion_source, None
    rig = source.rig
    if source.eyes == "add":
        sockets = source.skeleton.offsets[[rig.index("eye_l"), rig.index("eye_r")]] @ rig.look[rig.index("head")]
        face = GazeigaFace(source.height_m / REFERENCE_HEIGHT_M, character_colors(scene), head=False, sockets=sockets)
    return SkinnedBody(source.mesh, source.skeleton, rig.index("head"), scene.head_sphere, face=face,
                       morph_weights=source.morph_weights if source.eye_shapes is not None else None)
