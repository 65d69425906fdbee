"""The operators' gaze overlay (`--overlay gaze`, off by default): a thin line from between his eyes to
the gaze point, and a dot on the point, in every view, while the gaze has weight. Drawn over the finished
frame (never hidden by the scene), so an operator can check where the controller aims; raters see clips
without it. Pure numpy: it projects into each `View` of the frame.
"""

from __future__ import annotations

import numpy as np

from gazeiga.render.view import View

GAZE_RGB = (255, 0, 200)      # magenta: no scene colour is near it
NEAR_M = 0.05                 # the line is cut where it passes behind this plane of the camera


def gaze_lines(eye_position: np.ndarray, gaze_point: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2, 3) segments from the midpoint of the eyes (eye_position (T, 2, 3)) to the gaze point (T, 3),
    and (T,) bool: drawn (the gaze has weight then)."""
    return np.stack([eye_position.mean(axis=1), gaze_point], axis=1), np.asarray(weight) > 0


def draw_gaze(frame: np.ndarray, view: View, k: int, segment: np.ndarray, width_px: int, rgb=GAZE_RGB) -> None:
    """Draw the segment (2, 3) world, eyes first, into `frame` (H, W, 3) uint8, frame k of the clip,
    within view.rect, in place: the part of it in front of the camera, and a dot on its end (the gaze
    point) if visible."""
    a, b = np.asarray(segment, float)
    (ua, ub), (da, db) = view.project(np.stack([a, b]), k)
    if da < NEAR_M and db < NEAR_M:
        return
    if da < NEAR_M or db < NEAR_M:                       # cut it at the near plane, keep the front part
        t = (NEAR_M - da) / (db - da)
        cut = a + t * (b - a)
        a, b = (cut, b) if da < NEAR_M else (a, cut)
        (ua, ub), _ = view.project(np.stack([a, b]), k)
    _line(frame, ua, ub, view.rect, width_px, rgb)
    if db >= NEAR_M:
        _line(frame, ub, ub, view.rect, 2 * width_px + 1, rgb)


def _line(frame: np.ndarray, p0: np.ndarray, p1: np.ndarray, rect: tuple, width_px: int, rgb) -> None:
    """A line width_px wide from p0 to p1 (frame pixels), clipped to rect (left, top, w, h)."""
    left, top, w, h = rect
    clipped = _clip(p0, p1, np.array([left - width_px, top - width_px], float),
                    np.array([left + w + width_px, top + h + width_px], float))
    if clipped is None:
        return
    p0, p1 = clipped
    t = np.linspace(0.0, 1.0, int(np.abs(p1 - p0).max()) + 1)[:, None]     # one sample per pixel
    points = np.round(p0 + t * (p1 - p0)).astype(int)
    offsets = np.arange(width_px) - (width_px - 1) // 2
    xs = points[:, 0, None, None] + offsets[None, :, None]
    ys = points[:, 1, None, None] + offsets[None, None, :]
    xs, ys = np.broadcast_arrays(xs, ys)
    keep = (xs >= left) & (xs < left + w) & (ys >= top) & (ys < top + h)
    frame[ys[keep], xs[keep]] = rgb


def _clip(p0: np.ndarray, p1: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """The part (q0, q1) of segment p0-p1 inside the box [lo, hi] (Liang-Barsky), or None."""
    if not (np.isfinite(p0).all() and np.isfinite(p1).all()):
        return None
    d = p1 - p0
    t0, t1 = 0.0, 1.0
    for axis in range(2):
        for bound, sign in ((lo[axis], -1.0), (hi[axis], 1.0)):
            q, r = sign * d[axis], sign * (bound - p0[axis])     # inside where q * t <= r
            if q == 0.0:
                if r < 0.0:
                    return None
            elif q > 0.0:
                t1 = min(t1, r / q)
            else:
                t0 = max(t0, r / q)
    return None if t0 > t1 else (p0 + t0 * d, p0 + t1 * d)
