"""A synthetic skinned character on any skeleton, for the render benchmark: a tube around every bone
(two influences, blended along it from the bone's joint to its child) and a ball on the head, about
`triangles` triangles in all, bound at one posed frame (its world transforms are the bind pose)."""

from __future__ import annotations

import numpy as np
import trimesh

from gazeiga.anim import geometry
from gazeiga.anim.skin import CharacterMesh, SkinnedPart

AROUND = 16                   # vertices around each tube


def _tube(p0, p1, radius: float, along: int):
    """Vertices (along * AROUND, 3), normals, faces and the share (0..1) of the way from p0 to p1."""
    axis = p1 - p0
    z = axis / np.linalg.norm(axis)
    x = np.cross([0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    t = np.linspace(0.0, 1.0, along)
    phi = np.linspace(0.0, 2 * np.pi, AROUND, endpoint=False)
    ring = np.cos(phi)[:, None] * x + np.sin(phi)[:, None] * y                     # (AROUND, 3)
    normals = np.tile(ring, (along, 1))
    positions = (p0 + t[:, None, None] * axis + radius * ring[None]).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(along - 1), np.arange(AROUND), indexing="ij")
    a, b = i * AROUND + j, i * AROUND + (j + 1) % AROUND
    faces = np.concatenate([np.stack([a, b, a + AROUND], -1), np.stack([b, b + AROUND, a + AROUND], -1)]).reshape(-1, 3)
    return positions, normals, faces, np.repeat(t, AROUND)


def skin_character(skeleton, head: int, world: np.ndarray, height_m: float, triangles: int = 20000) -> CharacterMesh:
    """world (J, 4, 4): the frame the character is bound at (scene metres)."""
    bones = [(p, j) for j, p in enumerate(skeleton.parents)
             if p >= 0 and np.linalg.norm(world[j, :3, 3] - world[p, :3, 3]) > 0.01]
    ball = trimesh.creation.icosphere(subdivisions=4)                              # 5120 triangles
    along = max(2, round((triangles - len(ball.faces)) / (2 * AROUND * len(bones))) + 1)
    r = 0.04 * height_m / 1.75
    positions, normals, faces, joints, weights, start = [], [], [], [], [], 0
    for p, j in bones:
        v, n, f, t = _tube(world[p, :3, 3], world[j, :3, 3], r, along)
        positions.append(v)
        normals.append(n)
        faces.append(f + start)
        joints.append(np.tile([p, j, 0, 0], (len(v), 1)))
        weights.append(np.stack([1 - t, t, 0 * t, 0 * t], 1))
        start += len(v)
    centre = geometry.apply(world[head], np.array([0.0, 0.09, 0.0]) * height_m / 1.75)
    positions.append(centre + ball.vertices * 0.11 * height_m / 1.75)
    normals.append(ball.vertices)
    faces.append(ball.faces + start)
    joints.append(np.tile([head, 0, 0, 0], (len(ball.vertices), 1)))
    weights.append(np.tile([1.0, 0, 0, 0], (len(ball.vertices), 1)))
    positions = np.concatenate(positions)
    colors = np.tile(np.array([205, 160, 130, 255], np.uint8), (len(positions), 1))
    part = SkinnedPart(positions=positions.astype(np.float32), normals=np.concatenate(normals).astype(np.float32),
                       colors=colors, faces=np.concatenate(faces).astype(np.uint32), joints=np.concatenate(joints),
                       weights=np.concatenate(weights).astype(np.float32), joint_index=np.arange(skeleton.n_joints),
                       inverse_bind=np.linalg.inv(world), name="synthetic")
    return CharacterMesh(skinned=(part,))
