"""A gaze sequence's timeline: where the gaze point is and how strongly the gaze acts at each frame,
from K shifts ordered in time. Pure numpy; the gaze controller (`gazeiga.anim.gaze`) layers the
result on the base motion exactly as it layers one shift.

Order (checked for hand-written genomes by `gazeiga.ga.space.GenomeSpace.validate`, built into the
GA's encoding): within a shift `t_start <= t_in <= t_out <= t_end`; between shift k and k + 1,
`t_out[k] <= t_start[k+1]` and `t_end[k] <= t_in[k+1]`: the next switch starts once the previous keep
is over and is complete once the previous removal is. So at most two shifts act at any time: the
removal of k and the switch of k + 1.

- Weight: `W = w_k + w_{k+1}` with each shift's own minimum-jerk timeline weight. The order above
  keeps it <= 1: the next switch ramp runs no faster than the previous removal ramp falls.
- Separated shifts (`t_end[k] <= t_start[k+1]`): W falls to 0 and the character returns to the base
  motion's own direction before the next switch begins.
- Overlapping (`t_start[k+1] < t_end[k]`): a direct shift. The gaze point swings from target k's point
  to target k + 1's about the head (the direction turns on the great circle, the distance changes
  linearly), by the share `w_{k+1} / W`: the eyes and head move from one thing to the next without
  looking ahead in between. When the switch takes exactly the removal's interval, W stays 1; a later
  switch lets W dip towards the base motion, continuously, until a switch that starts as the removal
  ends is the separated case.
Both weights are C2 (minimum jerk), and so are W and the share where they act: no frame jumps.
"""

from __future__ import annotations

import numpy as np

_PARALLEL = 1e-9   # sin of the angle between two directions below which they count as (anti)parallel


def current_shift(times: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """`(T,) int`: at each time the last shift whose switch has begun (`t_start < t`), or shift 0
    before every switch. `starts (K,)` ascending."""
    return np.maximum(np.searchsorted(np.asarray(starts, float), np.asarray(times, float), side="left") - 1, 0)


def track(times: np.ndarray, starts: np.ndarray, weights: np.ndarray, points: np.ndarray,
          centre: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(gaze point (T, 3), weight (T,)) of a sequence of K shifts at `times (T,)`.

    `starts (K,)`: each shift's t_start; `weights (K, T)`: each shift's own timeline weight;
    `points (K, T, 3)`: each shift's gaze point (world, m); `centre (T, 3)`: the point the gaze
    swings about in a direct shift (the base motion's head), unused (may be None) for one shift.
    One shift is returned as it is: the paper's controller exactly. Where no shift acts (W = 0) the
    point is the current shift's (`current_shift`), which the weight makes invisible."""
    points, weights = np.asarray(points, float), np.asarray(weights, float)
    if len(points) == 1:
        return points[0], weights[0]
    frames = np.arange(len(times))
    now = current_shift(times, starts)
    before = np.maximum(now - 1, 0)
    point = points[now, frames].copy()
    w_now, w_before = weights[now, frames], np.where(now > 0, weights[before, frames], 0.0)
    direct = (w_now > 0.0) & (w_before > 0.0)
    if np.any(direct):
        share = w_now[direct] / (w_now[direct] + w_before[direct])
        point[direct] = swing(np.asarray(centre, float)[direct], points[before, frames][direct],
                              points[now, frames][direct], share)
    return point, np.minimum(weights.sum(axis=0), 1.0)


def swing(centre: np.ndarray, a: np.ndarray, b: np.ndarray, share: np.ndarray) -> np.ndarray:
    """`(n, 3)` points between `a` and `b (n, 3)` as seen from `centre (n, 3)`: the direction turns
    from a's to b's on the great circle by `share (n,)` in [0, 1] of the angle, the distance goes
    linearly. Opposite directions turn through the horizontal (about world up, or x if vertical)."""
    da, db = a - centre, b - centre
    ra = np.maximum(np.linalg.norm(da, axis=1), 1e-12)
    rb = np.maximum(np.linalg.norm(db, axis=1), 1e-12)
    ua, ub = da / ra[:, None], db / rb[:, None]
    cos = np.clip(np.sum(ua * ub, axis=1), -1.0, 1.0)
    angle = np.arccos(cos)
    sin = np.sin(angle)
    s = np.asarray(share, float)
    general = sin > _PARALLEL
    direction = np.empty_like(ua)
    g = general
    direction[g] = (np.sin((1.0 - s[g]) * angle[g])[:, None] * ua[g]
                    + np.sin(s[g] * angle[g])[:, None] * ub[g]) / sin[g][:, None]
    same = ~general & (cos > 0)
    direction[same] = ua[same]
    opposite = ~general & (cos <= 0)
    if np.any(opposite):  # half a turn: about a perpendicular axis, through the horizontal
        side = np.cross(ua[opposite], [0.0, 1.0, 0.0])
        flat = np.linalg.norm(side, axis=1) < _PARALLEL
        side[flat] = np.cross(ua[opposite][flat], [1.0, 0.0, 0.0])
        side /= np.linalg.norm(side, axis=1, keepdims=True)
        turn = np.pi * s[opposite]
        direction[opposite] = np.cos(turn)[:, None] * ua[opposite] + np.sin(turn)[:, None] * side
    return centre + direction * ((1.0 - s) * ra + s * rb)[:, None]
