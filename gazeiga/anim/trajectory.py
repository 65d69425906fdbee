"""Keyframed motion paths (character root, moving targets), as pure functions of time.

Positions and headings are interpolated linearly between keyframes, then box-filtered over
`[t - h, t + h]` (h = `smoothing_s`), evaluated exactly through the piecewise-quadratic integral.
The filter makes speed continuous, so a walker eases into a pause instead of stopping dead, while a
car at constant speed keeps exactly its keyframed position between its first and last keyframe.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim import geometry


def _integral(knots: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Integral from knots[0] to t of the piecewise-linear function through (knots, values) (K,) / (K, D),
    extended as a constant outside the knots. Returns (T, D)."""
    values = values.reshape(len(knots), -1)
    if len(knots) == 1:
        return (t - knots[0])[:, None] * values[0]
    dt = np.diff(knots)
    cumulative = np.concatenate([np.zeros((1, values.shape[1])),
                                 np.cumsum(0.5 * (values[1:] + values[:-1]) * dt[:, None], axis=0)])
    seg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    s = np.clip(t, knots[0], knots[-1]) - knots[seg]
    slope = (values[seg + 1] - values[seg]) / dt[seg, None]
    inside = cumulative[seg] + values[seg] * s[:, None] + 0.5 * slope * (s ** 2)[:, None]
    before = (np.minimum(t, knots[0]) - knots[0])[:, None] * values[0]
    after = (np.maximum(t, knots[-1]) - knots[-1])[:, None] * values[-1]
    return inside + before + after


def _linear(knots: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    values = values.reshape(len(knots), -1)
    return np.stack([np.interp(t, knots, values[:, d]) for d in range(values.shape[1])], axis=1)


def _smoothed(knots: np.ndarray, values: np.ndarray, t: np.ndarray, h: float) -> np.ndarray:
    if h <= 0:
        return _linear(knots, values, t)
    return (_integral(knots, values, t + h) - _integral(knots, values, t - h)) / (2.0 * h)


@dataclass(frozen=True)
class Trajectory:
    """times (K,) s ascending, positions (K, 3) m, headings_deg (K,) about +y (0 faces +z)."""

    times: np.ndarray
    positions: np.ndarray
    headings_deg: np.ndarray
    smoothing_s: float = 0.0

    @classmethod
    def build(cls, times, positions, headings_deg, smoothing_s: float = 0.0) -> "Trajectory":
        times = np.asarray(times, dtype=float)
        headings = np.unwrap(np.asarray(headings_deg, dtype=float), period=360.0)
        return cls(times, np.asarray(positions, dtype=float).reshape(-1, 3), headings, float(smoothing_s))

    def position(self, t) -> np.ndarray:
        """(T, 3) positions at times t (T,)."""
        return _smoothed(self.times, self.positions, np.atleast_1d(np.asarray(t, float)), self.smoothing_s)

    def heading_deg(self, t) -> np.ndarray:
        """(T,) headings in degrees."""
        t = np.atleast_1d(np.asarray(t, float))
        return _smoothed(self.times, self.headings_deg, t, self.smoothing_s)[:, 0]

    def _keyframe_distances(self) -> np.ndarray:
        steps = np.linalg.norm(np.diff(self.positions, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(steps)])

    def distance(self, t) -> np.ndarray:
        """(T,) distance travelled (m), smoothed like the position; drives the walk cycle."""
        t = np.atleast_1d(np.asarray(t, float))
        return _smoothed(self.times, self._keyframe_distances(), t, self.smoothing_s)[:, 0]

    def speed(self, t) -> np.ndarray:
        """(T,) speed (m/s), continuous when smoothing_s > 0."""
        t = np.atleast_1d(np.asarray(t, float))
        d = self._keyframe_distances()
        if self.smoothing_s > 0:
            h = self.smoothing_s
            return (_linear(self.times, d, t + h) - _linear(self.times, d, t - h))[:, 0] / (2 * h)
        eps = 1e-4
        return (_linear(self.times, d, t + eps) - _linear(self.times, d, t - eps))[:, 0] / (2 * eps)

    def transforms(self, t) -> np.ndarray:
        """(T, 4, 4) object-to-world poses: translation then heading about +y."""
        return geometry.rigid(geometry.rot_y(np.radians(self.heading_deg(t))), self.position(t))
