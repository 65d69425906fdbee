"""The cameras a scene is seen through, computed from the scene alone (his base motion and every
target's path, never a genome), so both clips of a pair share them and raters compare gaze, not framing.

- `main_poses(scene, times)`: the main view. "static" and "follow" as the scene gives them; "auto"
  frames a group (after Cinemachine's group framing and composer): his head and upper body and every
  target, seen from behind his shoulder, looking across him towards where the targets are, as close as
  keeps them all in frame, smoothed over time (no jitter, no cut).
- `face_forward(scene, times)`: the direction the face close-up looks back from: where his face points
  in the base motion, smoothed (a take that looks down keeps eyes and mouth in the close-up); for the
  procedural man his body's horizontal forward (his face's, by construction).
- `screen_points(scene, times, aspect)`: where he and each target are in the main view, for the
  close-up's corner and the framing report.

Frames: OpenGL camera poses (x right, y up, looking along -z); heading 0 faces +z, +x is his left.
"""

from __future__ import annotations

import weakref

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.base import base_motion, motion_source

SOLVE_HZ = 10.0              # the auto camera is solved on this grid (s^-1), then interpolated: any fps alike
SMOOTH_S = 0.6               # Gaussian sigma (s) of the auto camera's damping, and of the face's direction
ASPECT = 4.0 / 3.0           # the frame's width / height the auto camera frames for (gazeiga's sizes)
FILL = 0.85                  # the group fills at most this share of its region (a margin at the edges)
REGION = 0.6                 # ... the top REGION of the frame's height, the whole width: the close-up's
                             # corner below it sees the ground near the camera, as in the crossing
SHOULDER_DEG = 28.0          # the view looks this far across him, so he does not hide what is ahead
TURN_LIMIT_DEG = 65.0        # ... and at most this far from his heading towards the targets (stays behind him)
APART = 0.15                 # a target this far from him across the frame (a share of its width) is clear of him
TILTS_DEG = {"low": 2.0, "medium": 8.0, "high": 20.0}   # [camera] height: how far down the view looks
_SOLVED: dict = {}           # id(scene) -> (grid times, poses): one solve per scene


def main_poses(scene, times) -> np.ndarray:
    """(T, 4, 4) main camera poses at times (T,) s (auto: framed for a frame ASPECT wide)."""
    times = np.asarray(times, float)
    camera = scene.camera
    if camera.mode != "auto":
        ground = motion_source(scene).ground
        heading = ground.heading_deg(times) if camera.mode == "follow" else np.zeros(len(times))
        return camera.poses(ground.position(times), heading)
    grid, poses = _solved(scene)
    return _interpolate(grid, poses, times)


def _solved(scene):
    key = id(scene)
    if key not in _SOLVED:
        grid = np.linspace(0.0, scene.duration_s, max(2, int(round(scene.duration_s * SOLVE_HZ)) + 1))
        _SOLVED[key] = (grid, auto_poses(scene, grid))
        weakref.finalize(scene, _SOLVED.pop, key, None)
    return _SOLVED[key]


def _interpolate(grid: np.ndarray, poses: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Poses at times: positions lerped, rotations slerped between the grid's."""
    f = np.clip(np.interp(times, grid, np.arange(len(grid))), 0, len(grid) - 1)
    i0 = np.minimum(np.floor(f).astype(int), len(grid) - 2)
    frac = f - i0
    out = np.tile(np.eye(4), (len(times), 1, 1))
    out[:, :3, :3] = geometry.slerp(poses[i0, :3, :3], poses[i0 + 1, :3, :3], frac)
    out[:, :3, 3] = poses[i0, :3, 3] + frac[:, None] * (poses[i0 + 1, :3, 3] - poses[i0, :3, 3])
    return out


def group(scene, times) -> tuple[np.ndarray, np.ndarray, int]:
    """(points (T, N, 3) m, radii (N,) m, n_his): the spheres to keep in view: his head top, head,
    chest and hips (the first n_his), then one per target (its middle, about its size)."""
    times = np.asarray(times, float)
    source = motion_source(scene)
    s = source.height_m / 1.75
    motion = base_motion(scene, times=times)
    world = motion.world()
    rig = motion.gaze_rig
    head = rig.look_frames(world, "head")[:, :3, 3]
    up = np.array([0.0, 1.0, 0.0])
    chest = world[:, rig.index("chest"), :3, 3] if "chest" in rig.joints else head - 0.3 * s * up
    hips = source.ground.position(times) + 0.52 * source.height_m * up
    his = [head + 0.14 * s * up, head, chest, hips]
    radii = [0.08 * s, 0.13 * s, 0.2 * s, 0.2 * s]
    for t in scene.targets:
        middle = geometry.apply(t.pose(times), np.broadcast_to([0.0, t.size[1] / 2, 0.0], (len(times), 3)))
        his.append(middle)
        radii.append(0.5 * float(np.linalg.norm(t.size)))
    return np.stack(his, axis=1), np.array(radii), 4


def auto_poses(scene, times) -> np.ndarray:
    """(T, 4, 4) the auto camera at times (T,) s: both shoulders tried, the one that sees more kept."""
    side = scene.camera.side
    sides = (1.0, -1.0) if side == "auto" else ((1.0,) if side == "left" else (-1.0,))
    best, best_score = None, -np.inf
    for sign in sides:
        poses = _framed(scene, times, sign)
        score = _score(scene, poses, times)
        if score > best_score + 1e-9:
            best, best_score = poses, score
    return best


def _view_azimuths(scene, times, points: np.ndarray, n_his: int, sign: float) -> np.ndarray:
    """(T,) rad: the view's heading: his (smoothed) heading turned towards the targets' middle (at most
    TURN_LIMIT_DEG), then SHOULDER_DEG across him, to his right when the camera is behind his left
    shoulder (sign +1) and to his left from behind his right (sign -1); smoothed over SMOOTH_S."""
    heading = np.radians(motion_source(scene).ground.heading_deg(times))
    if points.shape[1] > n_his:
        d = points[:, n_his:].mean(axis=1) - points[:, 1]
        towards = np.arctan2(d[:, 0], d[:, 2])
        far = np.hypot(d[:, 0], d[:, 2]) > 0.5
        turn = np.where(far, np.angle(np.exp(1j * (towards - heading))), 0.0)
        heading = heading + np.clip(turn, -np.radians(TURN_LIMIT_DEG), np.radians(TURN_LIMIT_DEG))
    azimuth = np.unwrap(heading) - sign * np.radians(SHOULDER_DEG)
    return _smooth(azimuth[:, None], times)[:, 0]


def _framed(scene, times, sign: float) -> np.ndarray:
    """(T, 4, 4) the tightest camera per time that keeps every group sphere within FILL of the frame,
    looking along the smoothed view azimuth, tilted by [camera] height; positions smoothed after."""
    camera = scene.camera
    points, radii, n_his = group(scene, times)
    azimuth = _view_azimuths(scene, times, points, n_his, sign)
    tan_half = np.tan(np.radians(camera.yfov_deg) / 2)
    ty, tx = FILL * REGION * tan_half, FILL * ASPECT * tan_half
    tilt = np.radians(TILTS_DEG[camera.height])
    # the group is fitted about an axis `tilt` down; the camera looks further down by `lower`, so that
    # axis shows at the middle of the top REGION of the frame
    lower = np.arctan((1.0 - REGION) * tan_half)
    eyes = []
    for k in range(len(times)):
        rot = geometry.look_at(np.zeros(3), _direction(azimuth[k], tilt))[:3, :3]   # columns: right, up, back
        q = points[k] @ rot                                             # (N, 3) in the camera's axes
        eyes.append(rot @ _fit(q[:, 0], q[:, 1], -q[:, 2], radii, tx, ty, q[1, 2], camera.distance))
    eyes = _smooth(np.array(eyes), times)
    return np.stack([geometry.look_at(e, e + _direction(a, tilt + lower)) for e, a in zip(eyes, azimuth)])


def _direction(azimuth: float, tilt: float) -> np.ndarray:
    """(3,) unit view direction at `azimuth` (rad, 0: +z), `tilt` rad below the horizon."""
    return np.array([np.cos(tilt) * np.sin(azimuth), -np.sin(tilt), np.cos(tilt) * np.cos(azimuth)])


def _fit(x, y, w, r, tx: float, ty: float, his_back: float, distance: float) -> np.ndarray:
    """The camera (in its own axes: right, up, back) nearest the points (x, y right/up, w forward) that
    keeps every sphere (radius r) inside the half-angles atan(tx), atan(ty): for each axis the apex of
    the wedge the points allow (closed form), the nearer of the two; then `distance` times as far from
    his head (his_back: its back coordinate)."""
    out = np.zeros(3)
    best_w = np.inf
    centre = []
    for u, t in ((x, tx), (y, ty)):
        pad = r * np.sqrt(1.0 + t * t) / t
        a, b = np.min(w - u / t - pad), np.min(w + u / t - pad)
        best_w = min(best_w, (a + b) / 2)
        centre.append(t * (b - a) / 2)
    out[0], out[1] = centre
    head_w = -his_back
    w_cam = head_w - distance * (head_w - best_w)
    out[2] = -w_cam
    return out


def _score(scene, poses: np.ndarray, times) -> float:
    """How well a camera sees the group: per frame and target, how far apart he and the target are on
    screen against their sizes (1: apart, 0: overlapping), plus his height share (up to a third)."""
    uv, size, inside = screen_points(scene, times, ASPECT, poses)
    his = uv[:, :4, 0].mean(axis=1)                               # his middle, across the frame (0..1)
    score = np.clip(size / (1.0 / 3.0), 0.0, 1.0).mean() + inside.mean()
    if uv.shape[1] > 4:     # a target within APART of him across the frame may be behind him
        gap = np.abs(uv[:, 4:, 0] - his[:, None]) / APART
        score += 2.0 * np.clip(gap, 0.0, 1.0).mean()
    return float(score)


def screen_points(scene, times, aspect: float = ASPECT, poses: np.ndarray | None = None):
    """Where the group (`group`) is in the main view at times (T,): (uv (T, N, 2) in frame units, 0..1
    from the top-left; his height share (T,): head top to hips as a share of the frame's height, x 1.3
    for his legs; inside (T, N) bool: the point is in front of the camera and inside the frame)."""
    times = np.asarray(times, float)
    poses = main_poses(scene, times) if poses is None else poses
    points, _, _ = group(scene, times)
    view = np.linalg.inv(poses)
    local = np.einsum("tij,tnj->tni", view[:, :3, :3], points) + view[:, None, :3, 3]
    depth = -local[..., 2]
    ty = np.tan(np.radians(scene.camera.yfov_deg) / 2)
    safe = np.where(depth > 1e-6, depth, 1e-6)
    u = 0.5 + local[..., 0] / (safe * ty * aspect) / 2
    v = 0.5 - local[..., 1] / (safe * ty) / 2
    uv = np.stack([u, v], axis=-1)
    inside = (depth > 0.05) & (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1)
    size = np.abs(v[:, 3] - v[:, 0]) * 1.3
    return uv, size, inside


def face_forward(scene, times) -> np.ndarray:
    """(T, 3) unit vectors: where the close-up camera sits from his head. The procedural man: his
    body's horizontal forward (root +z). A take or a mesh character: his head's forward in the base
    motion, smoothed over SMOOTH_S on the SOLVE_HZ grid (every genome alike)."""
    times = np.asarray(times, float)
    if scene.character.take is None and scene.character.mesh is None:
        forward = base_motion(scene, times=times).root[:, :3, 2] * np.array([1.0, 0.0, 1.0])
        return forward / np.linalg.norm(forward, axis=1, keepdims=True)
    grid = np.linspace(0.0, scene.duration_s, max(2, int(round(scene.duration_s * SOLVE_HZ)) + 1))
    motion = base_motion(scene, times=grid)
    head = motion.gaze_rig.look_frames(motion.world(), "head")[:, :3, 2]
    smooth = _smooth(head, grid)
    out = np.stack([np.interp(times, grid, smooth[:, i]) for i in range(3)], axis=1)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _smooth(values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(T, D) values smoothed with a Gaussian of SMOOTH_S over time (times (T,), evenly spaced), the
    ends held (zero-phase: the whole clip is known, so there is no lag)."""
    if len(times) < 3:
        return values
    dt = (times[-1] - times[0]) / (len(times) - 1)
    half = int(np.ceil(3 * SMOOTH_S / dt))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) * dt / SMOOTH_S) ** 2)
    k /= k.sum()
    padded = np.concatenate([np.repeat(values[:1], half, 0), values, np.repeat(values[-1:], half, 0)])
    return np.stack([np.convolve(padded[:, d], k, mode="valid") for d in range(values.shape[1])], axis=1)
