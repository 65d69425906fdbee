"""A camera's view in a clip: where its pixels come from and which rectangle of the frame they fill.
Plain data and numpy; the clip renderer draws a view, the gaze overlay projects into it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class View:
    """One camera's view of a clip, in frame pixels: camera-to-world poses (T, 4, 4) (OpenGL: it looks
    down its -z), focal length, principal point (cx, cy), and the rectangle (left, top, w, h) of the
    frame it fills. For drawing it: the scene graph's camera node, and seen (T, N) bool, which of the
    clip's moving nodes it draws at each frame (those in its view, at its level of detail); chunks (T, N)
    bool, which of the set's still chunks it draws (drawn by batch, `gazeiga.render.graph.Chunks`), or None."""

    poses: np.ndarray
    focal_px: float
    centre_px: tuple
    rect: tuple
    camera: object = None
    seen: np.ndarray | None = None
    chunks: np.ndarray | None = None

    def project(self, points: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """At frame k: (N, 2) frame pixels (x right, y down) and (N,) depths in front of the camera of
        world points (N, 3)."""
        view = np.linalg.inv(self.poses[k])
        local = np.asarray(points, float) @ view[:3, :3].T + view[:3, 3]
        depth = -local[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([self.centre_px[0] + self.focal_px * local[:, 0] / depth,
                           self.centre_px[1] - self.focal_px * local[:, 1] / depth], axis=1)
        return uv, depth
