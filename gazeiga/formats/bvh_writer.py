"""BVH out, so a result can be taken into Blender, Maya or MotionBuilder.

- The procedural man (`motion_to_bvh`): centimetres, Zrotation Xrotation Yrotation (R = Rz Rx Ry) for
  every joint, the root (pelvis) with Xposition Yposition Zposition too; `bvh_to_motion` reads it back.
- A take (`take_to_bvh`, `scene_bvh`): the user's own file, HIERARCHY and every value as written, with
  only the mapped gaze joints' rotation values rewritten, each in its own Euler order.
- `resampled_bvh`: a take's window at another frame rate (how the bundled CMU take was trimmed).
"""

from __future__ import annotations

import re

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import Motion, Skeleton
from gazeiga.errors import GazeigaError
from gazeiga.formats.bvh_reader import load_bvh, take_of

CM_PER_M = 100.0


def _hierarchy(skeleton: Skeleton, j: int, kids: list, depth: int, root_offset) -> list:
    pad = "  " * depth
    offset = (root_offset if j == 0 else skeleton.offsets[j]) * CM_PER_M
    head = "ROOT" if j == 0 else "JOINT"
    channels = ("6 Xposition Yposition Zposition " if j == 0 else "3 ") + "Zrotation Xrotation Yrotation"
    lines = [f"{pad}{head} {skeleton.names[j]}", f"{pad}{{", f"{pad}  OFFSET {offset[0]:.4f} {offset[1]:.4f} {offset[2]:.4f}",
             f"{pad}  CHANNELS {channels}"]
    for k in kids[j]:
        lines += _hierarchy(skeleton, k, kids, depth + 1, root_offset)
    if not kids[j]:
        end = (np.zeros(3) if skeleton.ends is None else skeleton.ends[j]) * CM_PER_M
        lines += [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {end[0]:.4f} {end[1]:.4f} {end[2]:.4f}", f"{pad}  }}"]
    return lines + [f"{pad}}}"]


def motion_to_bvh(motion: Motion, fps: float) -> str:
    """BVH text of `motion`: the root channels carry the path (root transform @ pelvis offset)."""
    sk = motion.skeleton
    if sk.parents[0] != -1 or any(p < 0 for p in sk.parents[1:]):
        raise GazeigaError("BVH export needs a single root joint first in the skeleton")
    pelvis = motion.root @ geometry.rigid(motion.local[:, 0], np.broadcast_to(sk.offsets[0], (len(motion.times), 3)))
    columns = [pelvis[:, :3, 3] * CM_PER_M, geometry.euler_angles(pelvis[:, :3, :3], "ZXY")]
    columns += [geometry.euler_angles(motion.local[:, j], "ZXY") for j in range(1, sk.n_joints)]
    frames = np.concatenate(columns, axis=1)
    body = "\n".join(" ".join(f"{v:.5f}" for v in row) for row in frames)
    hierarchy = _hierarchy(sk, 0, sk.children(), 0, np.zeros(3))
    return "\n".join(["HIERARCHY", *hierarchy, "MOTION", f"Frames: {len(frames)}",
                      f"Frame Time: {1.0 / fps:.6f}", body]) + "\n"


# ------------------------------------------------------------------------------- a take's own BVH

DECIMALS = 6                   # rewritten values; every other value keeps the file's own text


def rewrite_rotations(bvh, frames: np.ndarray, joints: list, rotations: np.ndarray, changed: np.ndarray) -> str:
    """The BVH's text with the rotation values of `joints` (file joint indices) at `frames` (K,) replaced
    by `rotations` (K, len(joints), 3, 3), each in that joint's own Euler order and on the branch nearest
    its old values, where `changed` (K, len(joints)) is true. The HIERARCHY text, every other value and
    every other frame are the file's own characters."""
    lines = list(bvh.lines)
    for j_pos, j in enumerate(joints):
        order, cols = bvh.rotation_order(j), bvh.rotation_columns(j)
        rows = np.flatnonzero(changed[:, j_pos])
        if not len(rows) or not order:
            continue
        old = bvh.values[frames[rows]][:, cols]
        new = geometry.euler_angles(rotations[rows, j_pos], order, near_deg=old)
        for k, values in zip(frames[rows], new):
            words = lines[k].split() if isinstance(lines[k], str) else lines[k]
            for c, v in zip(cols, values):
                words[c] = f"{v:.{DECIMALS}f}"
            lines[k] = words
    return bvh.header + "".join((" ".join(line) if isinstance(line, list) else line) + end
                                for line, end in zip(lines, bvh.endings))


def take_to_bvh(bvh, base, gazed, frames: np.ndarray) -> tuple[str, list]:
    """(text, notes): the take's BVH with the gaze of `gazed` (a Motion at the take's own frames
    `frames`, made from `base`) written onto its mapped joints; notes say what was not written."""
    rig = gazed.gaze_rig
    roles = [r for r in ("chest", "head", "eye_l", "eye_r") if rig.index(r) < len(bvh.names)]
    joints = [rig.index(r) for r in roles]
    local = _writable_locals(bvh, base, gazed, joints)
    changed = np.any(local[:, joints] != base.local[:, joints], axis=(2, 3))
    notes = [] if not rig.virtual_eyes else ["the skeleton has no eye joints: the eyes' gaze is not in the BVH "
                                             "(only the chest and head turns are)"]
    notes += [f"joint {bvh.names[j]} ({r}) has no rotation channels: its turn is not in the BVH (the joints "
              "above it are written to look where they did)" for r, j in zip(roles, joints) if not bvh.rotation_order(j)]
    return rewrite_rotations(bvh, frames, joints, local[:, joints], changed), notes


def _writable_locals(bvh, base, gazed, joints: list) -> np.ndarray:
    """(T, J, 3, 3) the local rotations to write: the gazed ones; where a gaze joint has no rotation
    channels (CHANNELS 0: its turn cannot be written), each joint after it in the chain gets the local
    rotation that gives it its gazed world rotation on the unturned parent, so the head still looks
    where it did in the render instead of missing the target by the chest's turn."""
    if all(bvh.rotation_order(j) for j in joints):
        return gazed.local
    local, target = base.local.copy(), gazed.world()[..., :3, :3]
    for j in joints:
        if bvh.rotation_order(j):
            parent = base.with_local(local).world()[:, base.skeleton.parents[j], :3, :3]
            local[:, j] = np.swapaxes(parent, 1, 2) @ target[:, j]
    return local


def bvh_motion(scene, fps: float) -> Motion:
    """The base motion the BVH of the (placed) scene's character holds: a take's own frames in the scene's
    window; for a mesh character driven by a take, the take alone (placed as the scene says: its source's
    `bvh_take`); for the procedural man or a mesh character, the clip's frames."""
    take = scene.motion_source.bvh_take
    if take is None:
        return scene.base_motion(fps)
    return take.sample(take.native_times(scene.duration_s))


def scene_bvh(scene, base: Motion, gazed: Motion, fps: float) -> tuple[str, list]:
    """(BVH text, notes) of the gazed motion `gazed` (made from `base`, as `bvh_motion` chose it, of the
    placed `scene`): a take's own file with the gaze on its mapped joints at those frames (`take_to_bvh`);
    for the procedural man or a mesh character, its skeleton (`motion_to_bvh`)."""
    take = scene.motion_source.bvh_take
    if take is None:
        return motion_to_bvh(gazed, fps), []
    bvh = load_bvh(scene.character.motion_path)
    if bvh.digest != take.take.source_digest:
        raise GazeigaError(f"{bvh.path}: the motion file changed since the scene was read; run the command again")
    return take_to_bvh(bvh, base, gazed, take.frames_of(base.times))


def resampled_bvh(bvh, start_s: float, duration_s: float, fps: float) -> str:
    """The BVH's window [start_s, start_s + duration_s] resampled to `fps` (rotations slerped), with its
    HIERARCHY text as it is: to trim a long take to what a scene needs."""
    take = take_of(bvh)
    times = start_s + np.arange(int(round(duration_s * fps)) + 1) / fps
    rotations, translations = take.at(times)
    columns = np.empty((len(times), bvh.values.shape[1]))
    for j, channels in enumerate(bvh.channels):
        if bvh.rotation_order(j):
            near = bvh.values[np.round(take.frame_position(times)).astype(int)][:, bvh.rotation_columns(j)]
            columns[:, bvh.rotation_columns(j)] = geometry.euler_angles(rotations[:, j], bvh.rotation_order(j), near)
        for c, name in enumerate(channels):
            if name.endswith("position"):
                columns[:, bvh.columns[j] + c] = translations[:, j, "XYZ".index(name[0])]
    header = re.sub(r"Frames:\s*\d+", f"Frames: {len(times)}", bvh.header)
    header = re.sub(r"Frame Time:\s*\S+", f"Frame Time: {1.0 / fps:.7f}", header)
    end = bvh.endings[0] if bvh.endings[0] in ("\n", "\r\n") else "\n"
    return header + "".join(" ".join(f"{v:.4f}" for v in row) + end for row in columns)
