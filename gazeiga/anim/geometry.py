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


def unit(v: np.ndarray) -> np.ndarray:
    """(..., 3) vectors scaled to length 1 (a zero vector stays zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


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


# Euler angles as BVH writes them: the channels of a joint list its rotations in order, and the
# rotation is their product in that order (e.g. "Zrotation Xrotation Yrotation": R = Rz Rx Ry).
AXIS_ROTATIONS = {"X": rot_x, "Y": rot_y, "Z": rot_z}


def euler_matrix(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """(..., 3, 3) rotations R = R_order[0] R_order[1] ... of angles_deg (..., len(order)); order like "ZXY"."""
    a = np.radians(np.asarray(angles_deg, float))
    out = np.broadcast_to(np.eye(3), a.shape[:-1] + (3, 3)).copy()
    for k, axis in enumerate(order):
        out = out @ AXIS_ROTATIONS[axis](a[..., k])
    return out


def euler_angles(R: np.ndarray, order: str, near_deg: np.ndarray | None = None) -> np.ndarray:
    """(..., 3) angles in degrees with euler_matrix(angles, order) == R, for a Tait-Bryan order (three
    different axes). `near_deg` (..., 3): of the two solutions (each up to 360 degrees), the one nearest
    these angles, so a written curve keeps the branch and turn count of the curve it replaces."""
    i, j, k = ("XYZ".index(c) for c in order)
    sign = 1.0 if (j - i) % 3 == 1 else -1.0   # an even (cyclic) order or an odd one
    R = np.asarray(R, float)
    b = np.arcsin(np.clip(sign * R[..., i, k], -1.0, 1.0))
    a = np.arctan2(-sign * R[..., j, k], R[..., k, k])
    c = np.arctan2(-sign * R[..., i, j], R[..., i, i])
    first = np.degrees(np.stack([a, b, c], axis=-1))
    if near_deg is None:
        return first
    second = first + np.array([180.0, 0.0, 180.0])
    second[..., 1] = 180.0 * np.sign(first[..., 1] + 1e-300) - first[..., 1]
    near = np.asarray(near_deg, float)
    candidates = [near + (s - near + 180.0) % 360.0 - 180.0 for s in (first, second)]
    distance = [np.abs(c - near).sum(axis=-1, keepdims=True) for c in candidates]
    return np.where(distance[0] <= distance[1], candidates[0], candidates[1])


def quaternions(R: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) of rotations (..., 3, 3) (Shepperd's method, stable)."""
    R = np.asarray(R, float)
    m = np.stack([1.0 + R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2], 1.0 + R[..., 0, 0] - R[..., 1, 1] - R[..., 2, 2],
                  1.0 - R[..., 0, 0] + R[..., 1, 1] - R[..., 2, 2], 1.0 - R[..., 0, 0] - R[..., 1, 1] + R[..., 2, 2]],
                 axis=-1)
    big = np.argmax(m, axis=-1)[..., None]
    q = np.stack([
        np.stack([m[..., 0], R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1),
        np.stack([R[..., 2, 1] - R[..., 1, 2], m[..., 1], R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0]], -1),
        np.stack([R[..., 0, 2] - R[..., 2, 0], R[..., 0, 1] + R[..., 1, 0], m[..., 2], R[..., 1, 2] + R[..., 2, 1]], -1),
        np.stack([R[..., 1, 0] - R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1], m[..., 3]], -1),
    ], axis=-2)
    q = np.take_along_axis(q, big[..., None], axis=-2)[..., 0, :]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations of quaternions (..., 4) (w, x, y, z), normalised first."""
    q = np.asarray(q, float)
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def slerp(R0: np.ndarray, R1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(..., 3, 3) spherical interpolation from rotations R0 to R1 (..., 3, 3) at fractions s (...)."""
    q0, q1 = quaternions(R0), quaternions(R1)
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[..., None] < 0, -q1, q1)          # the short way round
    dot = np.abs(dot)
    s = np.asarray(s, float)[..., None]
    angle = np.arccos(np.clip(dot, -1.0, 1.0))[..., None]
    sin = np.sin(angle)
    small = sin < 1e-6                                   # nearly equal: linear is exact enough
    w0 = np.where(small, 1.0 - s, np.sin((1.0 - s) * angle) / np.where(small, 1.0, sin))
    w1 = np.where(small, s, np.sin(s * angle) / np.where(small, 1.0, sin))
    return quaternion_matrix(w0 * q0 + w1 * q1)


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """(3, 3) rotation nearest to M (an average of rotations), by SVD."""
    u, _, vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) the smallest rotation turning direction a (3,) to direction b (3,) (half a turn about
    an axis across a when they are opposite)."""
    a, b = unit(np.asarray(a, float)), unit(np.asarray(b, float))
    axis, cos = np.cross(a, b), float(a @ b)
    if np.linalg.norm(axis) < 1e-12:
        if cos > 0:
            return np.eye(3)
        across = unit(np.cross(a, np.eye(3)[np.argmin(np.abs(a))]))
        return 2.0 * np.outer(across, across) - np.eye(3)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + cos)


def bounding_sphere(points: np.ndarray) -> tuple:
    """(centre (3,), radius) around points (P, 3): the centre of their box, the farthest of them from it."""
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    return centre, float(np.linalg.norm(points - centre, axis=1).max())
