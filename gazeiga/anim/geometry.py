"""Small rigid-transform helpers over numpy arrays. Conventions used everywhere in gazeiga:

- world and character frames are right-handed, metres, y up;
- a character (or target) at heading 0 faces +z, so its +x is its LEFT;
- yaw is a rotation about local +y (positive turns toward local +x, the left);
- pitch is positive looking UP, i.e. a rotation of -pitch about local +x.
"""

from __future__ import annotations

import numpy as np


def rot_x(angle_rad: np.ndarray | float) -> np.ndarray:
    """(..., 3, 3) rotations about +x."""
    a = np.asarray(angle_rad, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1], out[..., 1, 2] = c, -s
    out[..., 2, 1], out[..., 2, 2] = s, c
    return out


def rot_y(angle_rad: np.ndarray | float) -> np.ndarray:
    """(..., 3, 3) rotations about +y."""
    a = np.asarray(angle_rad, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 1, 1] = 1.0
    out[..., 0, 0], out[..., 0, 2] = c, s
    out[..., 2, 0], out[..., 2, 2] = -s, c
    return out


def rot_z(angle_rad: np.ndarray | float) -> np.ndarray:
    """(..., 3, 3) rotations about +z."""
    a = np.asarray(angle_rad, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 2, 2] = 1.0
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    return out


def yaw_pitch_rotation(yaw_rad: np.ndarray, pitch_rad: np.ndarray) -> np.ndarray:
    """(..., 3, 3) local rotation that turns +z to the direction (yaw, pitch): yaw first, then pitch."""
    return rot_y(yaw_rad) @ rot_x(-np.asarray(pitch_rad, dtype=float))


def yaw_pitch_of(v_local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and vertical angle (rad) of local vectors (..., 3) from the local forward +z."""
    x, y, z = v_local[..., 0], v_local[..., 1], v_local[..., 2]
    return np.arctan2(x, z), np.arctan2(y, np.hypot(x, z))


def rigid(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(..., 4, 4) transforms from (..., 3, 3) rotations and (..., 3) translations."""
    rotation, translation = np.asarray(rotation, float), np.asarray(translation, float)
    shape = np.broadcast_shapes(rotation.shape[:-2], translation.shape[:-1])
    out = np.zeros(shape + (4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def apply(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply (..., 4, 4) transforms to (..., 3) points."""
    return np.einsum("...ij,...j->...i", transform[..., :3, :3], points) + transform[..., :3, 3]


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(4, 4) camera pose in the OpenGL convention (camera looks down its local -z)."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    if np.linalg.norm(right) < 1e-9:  # looking straight up/down: any perpendicular right will do
        right = np.cross((0.0, 0.0, 1.0), back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    return rigid(np.stack([right, true_up, back], axis=1), eye)
