"""A real take rewritten in another convention, for the placement tests: CMU's 131_01 walk with a static
reference node at the origin above the hips, 6 channels on every joint, every joint's frame turned so its
bone lies along its local x (the rest pose says nothing about the face), resampled to 120 fps (written
`Frame Time: 0.0083333`). The rewrite is written here; gazeiga's reader only gives the source's frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gazeiga.formats.bvh_reader import load_bvh, take_of

WALK = Path(__file__).resolve().parents[1] / "scenes" / "motions" / "cmu-131_01-walk.bvh"
FPS = 120.0
FRAME_TIME = "0.0083333"


def _turn_to_x(bone: np.ndarray, twist_deg: float) -> np.ndarray:
    """(3, 3) C with C @ x = bone's direction (its columns: the joint's new axes), twisted about it."""
    x = bone / np.linalg.norm(bone)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    c = np.stack([x, y, np.cross(x, y)], axis=1)
    a = np.radians(twist_deg)
    twist = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    return c @ twist


def _zyx_deg(r: np.ndarray) -> np.ndarray:
    """(..., 3) Z, Y, X angles (deg) of R = Rz Ry Rx."""
    b = np.arcsin(np.clip(-r[..., 2, 0], -1.0, 1.0))
    a = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    c = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    return np.degrees(np.stack([a, b, c], axis=-1))


def static_root_walk(seconds: float | None = None, path: Path = WALK) -> str:
    """The BVH text of the rewritten walk (the first `seconds` of it, or all); `path`: another take
    rewritten the same way."""
    src = take_of(load_bvh(path))
    sk = src.skeleton
    duration = src.duration_s if seconds is None else min(seconds, src.duration_s)
    times = np.arange(int(np.floor(duration * FPS + 1e-9)) + 1) / FPS
    rot, trans = src.at(times)                                  # (T, J, 3, 3), (T, J, 3) in the source's frames
    kids = sk.children()
    turns = []
    for j in range(sk.n_joints):
        bones = [sk.offsets[k] for k in kids[j] if np.linalg.norm(sk.offsets[k]) > 1e-6]
        if not bones and sk.ends is not None and np.linalg.norm(sk.ends[j]) > 1e-6:
            bones = [sk.ends[j]]
        turns.append(_turn_to_x(bones[0] if bones else np.array([0.3, -0.5, 0.8]), 37.0 + 11.0 * j))
    turns = np.stack(turns)                                      # (J, 3, 3) C_j
    parent_turn = np.stack([np.eye(3) if p < 0 else turns[p] for p in sk.parents])
    local = np.swapaxes(parent_turn, 1, 2)[None] @ rot @ turns[None]       # C_p^T L_j C_j
    position = np.einsum("jba,tjb->tja", parent_turn, trans)                 # C_p^T t_j
    ends = None if sk.ends is None else np.einsum("jba,jb->ja", turns, sk.ends)
    names = ("Reference",) + sk.names
    parents = (-1,) + tuple(p + 1 for p in sk.parents)
    n = len(times)
    local = np.concatenate([np.broadcast_to(np.eye(3), (n, 1, 3, 3)), local], axis=1)
    position = np.concatenate([np.zeros((n, 1, 3)), position], axis=1)
    offsets = position[0]
    ends = np.concatenate([np.zeros((1, 3)), ends if ends is not None else np.zeros((sk.n_joints, 3))])
    return _text(names, parents, offsets, ends, position, _zyx_deg(local), n)


def _text(names, parents, offsets, ends, position, angles, n) -> str:
    kids = [[k for k, p in enumerate(parents) if p == j] for j in range(len(names))]
    out = ["HIERARCHY"]

    def joint(j, depth):
        pad = "\t" * depth
        out.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {names[j]}")
        out.append(pad + "{")
        out.append(f"{pad}\tOFFSET {' '.join(f'{v:.6f}' for v in offsets[j])}")
        out.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")
        for k in kids[j]:
            joint(k, depth + 1)
        if not kids[j]:
            out.extend([f"{pad}\tEnd Site", pad + "\t{", f"{pad}\t\tOFFSET {' '.join(f'{v:.6f}' for v in ends[j])}",
                        pad + "\t}"])
        out.append(pad + "}")

    joint(0, 0)
    out += ["MOTION", f"Frames: {n}", f"Frame Time: {FRAME_TIME}"]
    frames = np.concatenate([position, angles], axis=2).reshape(n, -1)
    out += [" ".join(f"{v:.6f}" for v in row) for row in frames]
    return "\n".join(out) + "\n"
