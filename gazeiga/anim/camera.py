"""The cameras a scene is seen through, computed from the scene alone (his base motion and every
target's path, never a genome), so both clips of a pair share them and raters compare gaze, not framing.

- `main_poses(scene, times)`: the main view. "static" and "follow" as the scene gives them, "file" its
  set's camera node's animated pose; "auto"
  composes the shot (after Cinemachine's group framing and composer): at SOLVE_HZ every view azimuth x
  his size in the frame is placed to keep him whole and the most targets in frame, and costed (a target
  out of frame, him under a third of the frame's height, a target over him, the close-up's corner over
  his head or chest, a view turned from behind his shoulder or from his front); the path of least cost
  over time (Viterbi, with costs for turning, zooming and moving) is smoothed (no jitter, no cut). Him
  whole and big enough come first: a target that cannot join him is left out.
- `face_forward(scene, times)`: the direction the face close-up looks back from: where his face points
  in the base motion, smoothed (a take that looks down keeps eyes and mouth in the close-up); for the
  procedural man his body's horizontal forward (his face's, by construction).
- `closeup_forward(scene, motion)`: the same turned with a share of his head's turn in the clip,
  so the close-up sees his eyes while he looks aside.
- `screen_points(scene, times, aspect)`: where he and each target are in the main view, for the
  close-up's corner and the framing report (a file camera's view letterboxed into the area: `letterbox`).

Frames: OpenGL camera poses (x right, y up, looking along -z); heading 0 faces +z, +x is his left.
`scene` here is a placed scene (`gazeiga.anim.placed.PlacedScene`: his motion source, the solve kept).
"""

from __future__ import annotations

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.motion import REFERENCE_HEIGHT_M
from gazeiga.anim.scene import WalkCharacter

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
# The composer's candidates and costs (one target out of the frame costs 1 a step of the grid)
AZIMUTHS_DEG = np.arange(0.0, 360.0, 10.0)    # view azimuths tried (world)
TURN_MOST_DEG = 120.0        # ... at most this far from the preferred view
PATH_SMOOTH_S = 0.4          # Gaussian sigma (s) smoothing the composed path's grid steps
SIZES = (0.6, 0.5, 0.42, 0.36, 0.3, 0.25, 0.22, 0.2, 0.16, 0.12, 0.09)   # his height shares tried (head top to hips x 1.3)
GOAL_SIZE = 1.0 / 3.0        # him at least this share of the frame's height where the targets allow
FLOOR_SIZE = 0.2             # ... and never much under this (a fifth: still readable)
MARGIN = 0.02                # a point this near the frame's edge (a share of it) is not counted in view
W_MISS, W_SMALL, W_BIG, W_OVER, W_TURNED = 1.0, 8.0, 0.15, 0.4, 0.3
W_SHRINK = 0.5               # him at FLOOR_SIZE rather than GOAL_SIZE: half a target (a target is worth it)
W_HIDDEN = 6.0               # his head or chest under the close-up
W_FRONT = 0.5                # the view from his front (from his side: half)
OUT_OF_REACH = 50.0          # him not whole in the frame, or the camera under the ground
W_STEP_TURN, W_STEP_ZOOM, W_STEP_MOVE = 0.03, 0.03, 0.5
CLOSEUP_SHARE = 0.6          # the close-up turns with this share of his head's turn from the base motion
                             # (the controller eases the turn in and out: no smoothing needed, and a frame
                             # without gaze weight is seen from the base motion's direction exactly)
CLOSEUP_BELOW_DEG = 20.0     # ... and it sinks at most this far below where the face points


def main_poses(scene, times) -> np.ndarray:
    """(T, 4, 4) main camera poses at times (T,) s (auto: framed for a frame ASPECT wide)."""
    times = np.asarray(times, float)
    camera = scene.camera
    if camera.mode == "file":             # the set's camera node: it looks down its -z, as OpenGL's does
        return camera.shot.rigid(camera.index, times)
    if camera.mode != "auto":
        ground = scene.motion_source.ground
        heading = ground.heading_deg(times) if camera.mode == "follow" else np.zeros(len(times))
        return camera.poses(ground.position(times), heading)
    grid, poses, _ = scene.camera_solve
    return _interpolate(grid, poses, times)


def solve(scene) -> tuple:
    """(grid times (K,), poses (K, 4, 4), the close-up's corner): the auto camera at SOLVE_HZ over the
    scene (its placed scene keeps it: `PlacedScene.camera_solve`)."""
    grid = np.linspace(0.0, scene.duration_s, max(2, int(round(scene.duration_s * SOLVE_HZ)) + 1))
    return (grid, *_auto(scene, grid))


def auto_corner(scene) -> str:
    """The face close-up's corner the auto camera composed the shot around (closeup = "auto")."""
    return scene.camera_solve[2]


def _interpolate(grid: np.ndarray, poses: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Poses at times: positions on a spline through the grid's, rotations slerped between them."""
    f = np.clip(np.interp(times, grid, np.arange(len(grid))), 0, len(grid) - 1)
    i0 = np.minimum(np.floor(f).astype(int), len(grid) - 2)
    frac = f - i0
    out = np.tile(np.eye(4), (len(times), 1, 1))
    out[:, :3, :3] = geometry.slerp(poses[i0, :3, :3], poses[i0 + 1, :3, :3], frac)
    out[:, :3, 3] = _catmull_rom(poses[:, :3, 3], i0, frac)
    return out


def _catmull_rom(points: np.ndarray, i0: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """(T, 3) points (K, 3) interpolated between i0 and i0 + 1 at frac (T,) by a Catmull-Rom spline:
    through every point with a continuous velocity (a lerp's corners would jolt the camera at each
    step of the grid); past the ends, straight on."""
    ends = np.concatenate([2 * points[:1] - points[1:2], points, 2 * points[-1:] - points[-2:-1]])   # run on
    p0, p1, p2, p3 = ends[i0], ends[i0 + 1], ends[i0 + 2], ends[i0 + 3]
    f = frac[:, None]
    return 0.5 * (2 * p1 + (p2 - p0) * f + (2 * p0 - 5 * p1 + 4 * p2 - p3) * f ** 2 + (3 * p1 - p0 - 3 * p2 + p3) * f ** 3)


def group(scene, times) -> tuple[np.ndarray, np.ndarray, int]:
    """(points (T, N, 3) m, radii (N,) m, n_his): the spheres to keep in view: his head top, head,
    chest and hips (the first n_his), then one per target (its middle, about its size)."""
    times = np.asarray(times, float)
    source = scene.motion_source
    s = source.height_m / REFERENCE_HEIGHT_M
    motion = scene.sample(times)
    world = motion.world()
    rig = motion.gaze_rig
    head = rig.look_frames(world, "head")[:, :3, 3]
    up = np.array([0.0, 1.0, 0.0])
    chest = world[:, rig.index("chest"), :3, 3] if "chest" in rig.joints else head - 0.3 * s * up
    hips = source.hips(times, world)       # a take's pelvis (the ground path lags it in a quick turn)
    his = [head + 0.14 * s * up, head, chest, hips]
    radii = [0.08 * s, 0.13 * s, 0.2 * s, 0.2 * s]
    own = scene.head_sphere                 # a mesh character's (fitted once)
    if own is not None:      # a mesh character: its own head (a voxel head twice a man's, a robot's helmet)
        centre, radius = own
        middle = geometry.apply(world[:, rig.index("head")], np.broadcast_to(centre, (len(times), 3)))
        his[:2], radii[:2] = [middle + 0.6 * radius * up, middle], [0.4 * radius, radius]
    for t in scene.targets:
        his.append(t.middle(times))
        radii.append(t.radius_m)
    return np.stack(his, axis=1), np.array(radii), 4


def auto_poses(scene, times) -> np.ndarray:
    """(T, 4, 4) the auto camera at times (T,) s."""
    return _auto(scene, times)[0]


def _auto(scene, times) -> tuple[np.ndarray, str]:
    """(poses (T, 4, 4), the close-up's corner): the composed path of least cost over the shoulders
    allowed ([camera] side) and the close-up's corners allowed ([camera] closeup: "auto" tries both
    bottom corners; the top of the frame is kept for heads and targets)."""
    camera = scene.camera
    sides = (1.0, -1.0) if camera.side == "auto" else ((1.0,) if camera.side == "left" else (-1.0,))
    corners = (("bottom-right", "bottom-left") if camera.closeup == "auto"
               else (None,) if camera.closeup in ("off", "beside") else (camera.closeup,))
    found = [(cost, poses, corner) for sign in sides for cost, poses, corner in _composed(scene, times, sign, corners)]
    _, poses, corner = min(found, key=lambda f: f[0])
    return poses, corner or "bottom-right"


def _view_azimuths(scene, times, points: np.ndarray, n_his: int, sign: float) -> np.ndarray:
    """(T,) rad: the preferred view heading: his (smoothed) heading turned towards the targets' mean
    direction from him (at most TURN_LIMIT_DEG; none when they are all around him), then SHOULDER_DEG across him, to his right when the camera is behind his
    left shoulder (sign +1) and to his left from behind his right (sign -1); smoothed over SMOOTH_S."""
    heading = np.radians(scene.motion_source.ground.heading_deg(times))
    if points.shape[1] > n_his:
        d = (points[:, n_his:] - points[:, 1:2]) * np.array([1.0, 0.0, 1.0])
        d = (d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-6)).mean(axis=1)   # each alike, near or far
        towards = np.arctan2(d[:, 0], d[:, 2])
        far = np.hypot(d[:, 0], d[:, 2]) > 0.2
        turn = np.where(far, np.angle(np.exp(1j * (towards - heading))), 0.0)
        heading = heading + np.clip(turn, -np.radians(TURN_LIMIT_DEG), np.radians(TURN_LIMIT_DEG))
    azimuth = np.unwrap(heading) - sign * np.radians(SHOULDER_DEG)
    return _smooth(azimuth[:, None], times)[:, 0]


def _composed(scene, times, sign: float, corners: tuple) -> list:
    """[(cost, (T, 4, 4) poses, corner)] for each close-up corner (None: no close-up over the view):
    the composer. At each time every candidate camera (a view azimuth of AZIMUTHS_DEG x a size he is
    shown at, SIZES) is placed to keep him whole and as many targets as it can (`_place`) and costed
    (`_state_costs`, `_hidden_costs`); the cheapest path through them, where turning, zooming and
    moving cost too (`_path`), is smoothed over PATH_SMOOTH_S."""
    camera = scene.camera
    points, radii, n_his = group(scene, times)
    preferred = _view_azimuths(scene, times, points, n_his, sign)
    heading = _smooth(np.unwrap(np.radians(scene.motion_source.ground.heading_deg(times)))[:, None], times)[:, 0]
    azimuths = np.radians(AZIMUTHS_DEG)
    tan_half = np.tan(np.radians(camera.yfov_deg) / 2)
    tilt = np.radians(TILTS_DEG[camera.height])
    # the frame the group goes in: the main view's (narrower beside a close-up strip), its top REGION
    # when a close-up corner sits below (its bottom REGION under a top corner); the group is fitted about
    # an axis `tilt` down and the camera looks further down (up) by `lower`, so that axis shows at the
    # middle of that region
    aspect = camera.main_aspect(ASPECT)
    region = REGION if corners != (None,) else 1.0
    above = corners != (None,) and all(c.startswith("top") for c in corners)
    lower = np.arctan((1.0 - region) * tan_half) * (-1.0 if above else 1.0)
    sizes = np.asarray(SIZES) / camera.distance
    # his head top to hips (x 1.3 for his legs) over the clip: steady, so the camera does not dolly
    # with a crouch, a hop or a bow
    extent = float(np.median(np.linalg.norm(points[:, 0] - points[:, 3], axis=1))) * 1.3
    rots = np.stack([geometry.look_at(np.zeros(3), _direction(a, tilt))[:3, :3] for a in azimuths])   # (A, 3, 3)
    looks = np.stack([geometry.look_at(np.zeros(3), _direction(a, tilt + lower))[:3, :3] for a in azimuths])
    n_a, n_s = len(azimuths), len(sizes)
    eyes = np.empty((len(times), n_a, n_s, 3))
    costs = np.empty((len(times), n_a, n_s))
    hidden = np.zeros((len(corners), len(times), n_a, n_s))
    for k in range(len(times)):
        q = np.einsum("nj,aji->ani", points[k], rots)                                  # (A, N, 3)
        eyes[k] = np.einsum("asj,aij->asi", _place(q, radii, n_his, sizes, tan_half, (aspect, region), extent), rots)
        poses = np.tile(np.eye(4), (n_a, n_s, 1, 1))
        poses[..., :3, :3] = looks[:, None]
        poses[..., :3, 3] = eyes[k]
        turned = np.angle(np.exp(1j * (azimuths - preferred[k])))                    # (A,)
        costs[k], u, v = _state_costs(points[k], n_his, poses, eyes[k], camera.yfov_deg, aspect, turned, extent,
                                      1.0 / max(1.0, camera.distance))
        for c, corner in enumerate(corners):
            hidden[c, k] = _hidden_costs(u, v, n_his, corner, camera.closeup_size, aspect)
        costs[k] += W_FRONT * ((1.0 - np.cos(azimuths - heading[k])) / 2.0)[:, None]   # behind him 0, his front 1
        if camera.side != "auto":          # the side asked for: the camera stays on it all clip
            left = np.array([np.cos(heading[k]), 0.0, -np.sin(heading[k])])
            costs[k] += np.where(sign * ((eyes[k] - points[k, 1]) @ left) > 0.0, 0.0, OUT_OF_REACH)
    height = scene.motion_source.height_m
    paths = []
    for c, corner in enumerate(corners):
        total, chosen = _path((costs + hidden[c]).reshape(len(times), -1), eyes.reshape(len(times), -1, 3) / height,
                              azimuths, n_s)
        a_i, s_i = np.divmod(chosen, n_s)
        picked = eyes[np.arange(len(times)), a_i, s_i]
        azimuth = _smooth(np.unwrap(azimuths[a_i])[:, None], times, PATH_SMOOTH_S)[:, 0]
        paths.append((total, _looking(_smooth(picked, times, PATH_SMOOTH_S), azimuth, tilt + lower), corner))
    return paths


def _hidden_costs(u: np.ndarray, v: np.ndarray, n_his: int, corner: str | None, share: float,
                  aspect: float) -> np.ndarray:
    """(A, S) what a close-up in `corner` (a square `share` of the frame's height, at most half its
    width, MARGIN wider) hides of the group seen at u, v (A, S, N): his head or chest W_HIDDEN each, his hips a
    quarter of it, a target W_MISS."""
    if corner is None:
        return np.zeros(u.shape[:-1])
    width = min(share / aspect, 0.5)
    vertical, horizontal = corner.split("-")
    across = u >= 1.0 - width - MARGIN if horizontal == "right" else u <= width + MARGIN
    down = v >= 1.0 - share - MARGIN if vertical == "bottom" else v <= share + MARGIN
    under = across & down
    weights = np.array([0.0, W_HIDDEN, W_HIDDEN, 0.25 * W_HIDDEN] + [W_MISS] * (u.shape[-1] - n_his))
    return (under * weights).sum(axis=-1)


def _looking(eyes: np.ndarray, azimuths: np.ndarray, tilt: float) -> np.ndarray:
    """(M, 4, 4) cameras at eyes (M, 3) looking along azimuths (M,) rad, `tilt` rad down."""
    return np.stack([geometry.look_at(e, e + _direction(a, tilt)) for e, a in zip(eyes, azimuths)])


def _direction(azimuth: float, tilt: float) -> np.ndarray:
    """(3,) unit view direction at `azimuth` (rad, 0: +z), `tilt` rad below the horizon."""
    return np.array([np.cos(tilt) * np.sin(azimuth), -np.sin(tilt), np.cos(tilt) * np.cos(azimuth)])


def _place(q: np.ndarray, radii: np.ndarray, n_his: int, sizes: np.ndarray, tan_half: float, frame: tuple,
           extent: float) -> np.ndarray:
    """(A, S, 3) the camera (in each view's axes: right, up, back) for each size he is shown at: as far
    back from his head as shows `extent` m at that share of the frame's height, then across
    and up where the most targets fit in the frame with all of him (`_stab`). q (A, N, 3): the group
    in each view's axes (his spheres first); tan_half: of half the vertical field of view; frame: (the
    view's width / height, the share of its height the group goes in)."""
    forward = -q[..., 2]                                                          # (A, N)
    w_cam = forward[:, 1:2] - extent / (2.0 * tan_half * sizes)                 # (A, S)
    tx, ty = FILL * frame[0] * tan_half, FILL * frame[1] * tan_half
    x, x_in = _stab(q[..., 0], forward, radii, n_his, w_cam, tx, np.ones(q.shape[1]))
    y, _ = _stab(q[..., 1], forward, radii, n_his, w_cam, ty, np.where(x_in, 1.0, 0.25))
    return np.stack([x, y, -w_cam], axis=-1)


def _stab(u: np.ndarray, forward: np.ndarray, radii: np.ndarray, n_his: int, w_cam: np.ndarray, t: float,
          weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Along one axis, for cameras at depths w_cam (A, S) of views where the group is at u, forward
    (A, N): the position (A, S) that keeps every one of his spheres inside the half-angle atan(t) and
    the most weight of targets (weights (N,) or (A, S, N)), the middle of the best positions (his
    middle when he cannot be kept whole), and which spheres it keeps ((A, S, N) bool)."""
    half = t * (forward[:, None, :] - w_cam[..., None]) - radii * np.sqrt(1.0 + t * t)   # (A, S, N)
    lo, hi = u[:, None, :] - half, u[:, None, :] + half
    his_lo, his_hi = lo[..., :n_his].max(axis=-1), hi[..., :n_his].min(axis=-1)
    whole = his_lo <= his_hi
    centre = np.broadcast_to(u[:, None, :n_his].mean(axis=-1), whole.shape)
    his_lo, his_hi = np.where(whole, his_lo, centre), np.where(whole, his_hi, centre)
    # the best positions form runs whose ends are ends of the targets' spans: try those (in his span)
    grid = np.concatenate([his_lo[..., None], his_hi[..., None],
                           np.clip(lo[..., n_his:], his_lo[..., None], his_hi[..., None]),
                           np.clip(hi[..., n_his:], his_lo[..., None], his_hi[..., None])], axis=-1)   # (A, S, G)
    inside = ((grid[..., None] >= lo[..., None, :] - 1e-9) & (grid[..., None] <= hi[..., None, :] + 1e-9)
              & (half[..., None, :] > 0))                                                  # (A, S, G, N)
    weights = np.broadcast_to(weights, half.shape)[..., None, n_his:]
    score = (inside[..., n_his:] * weights).sum(axis=-1)                                  # (A, S, G)
    best = score >= score.max(axis=-1, keepdims=True) - 1e-9
    position = (grid * best).sum(axis=-1) / best.sum(axis=-1)
    keeps = (position[..., None] >= lo) & (position[..., None] <= hi) & (half > 0)
    return position, keeps


def _state_costs(points: np.ndarray, n_his: int, poses: np.ndarray, eyes: np.ndarray, yfov_deg: float,
                 aspect: float, turned: np.ndarray, extent: float, scale: float = 1.0) -> tuple:
    """(cost (A, S), u, v (A, S, N)): the cost of each candidate camera poses (A, S, 4, 4) at one time, from where it shows the
    group points (N, 3): a target out of the frame W_MISS; him smaller than GOAL_SIZE: up to W_SHRINK at
    FLOOR_SIZE (linearly: half a target, so a target is worth shrinking him to a fifth), below it W_SMALL
    x the shortfall's share squared (both sizes x `scale`: [camera] distance > 1 shows him smaller)
    (larger, up to W_BIG); a target over him on screen up to W_OVER; the view turned (A,) rad from the
    preferred one up to W_TURNED at 90 degrees (his size: `extent` m at his head's depth); him not whole, the camera under the ground or the view
    turned more than TURN_MOST_DEG: OUT_OF_REACH."""
    u, v, depth = project(poses, points, yfov_deg, aspect)                          # (A, S, N)
    inside = (depth > 0.1) & (u >= MARGIN) & (u <= 1 - MARGIN) & (v >= MARGIN) & (v <= 1 - MARGIN)
    size = extent / (2.0 * np.tan(np.radians(yfov_deg) / 2) * np.maximum(depth[..., 1], 1e-3))   # his share
    goal, floor = GOAL_SIZE * scale, FLOOR_SIZE * scale
    cost = W_SHRINK * np.clip((goal - size) / (goal - floor), 0.0, 1.0)            # to a fifth: cheaper than a target
    cost += W_SMALL * np.clip((floor - size) / floor, 0.0, 1.0) ** 2               # under it: dear
    cost += W_BIG * np.clip((size - goal) / goal, 0.0, 1.0)
    cost += W_TURNED * (1.0 - np.cos(turned))[:, None]
    reach = inside[..., :n_his].all(axis=-1) & (eyes[..., 1] > 0.15) & (np.abs(turned) <= np.radians(TURN_MOST_DEG))[:, None]
    cost += np.where(reach, 0.0, OUT_OF_REACH)
    targets = inside[..., n_his:]
    cost += W_MISS * (~targets).sum(axis=-1)
    gap = np.clip(np.abs(u[..., n_his:] - u[..., :n_his].mean(axis=-1, keepdims=True)) / APART, 0.0, 1.0)
    return cost + W_OVER * (targets * (1.0 - gap)).sum(axis=-1), u, v


def _path(costs: np.ndarray, eyes: np.ndarray, azimuths: np.ndarray, n_s: int) -> tuple[float, np.ndarray]:
    """(total cost, (T,) state index): the cheapest sequence of candidate cameras (Viterbi), where a
    step also costs the turn (W_STEP_TURN per AZIMUTHS_DEG step, squared), the zoom (W_STEP_ZOOM per
    SIZES step, squared) and the move (W_STEP_MOVE per his height, squared). costs (T, M); eyes (T, M, 3)
    in his heights."""
    a_i, s_i = np.divmod(np.arange(costs.shape[1]), n_s)
    step = np.radians(AZIMUTHS_DEG[1] - AZIMUTHS_DEG[0])
    turn = np.angle(np.exp(1j * (azimuths[a_i][:, None] - azimuths[a_i][None, :])))
    fixed = W_STEP_TURN * (turn / step) ** 2 + W_STEP_ZOOM * (s_i[:, None] - s_i[None, :]) ** 2
    total = costs[0].copy()
    back = np.zeros(costs.shape, int)
    for k in range(1, len(costs)):
        a, b = eyes[k - 1], eyes[k]
        moved = (a * a).sum(axis=1)[:, None] + (b * b).sum(axis=1)[None, :] - 2.0 * a @ b.T
        through = total[:, None] + fixed + W_STEP_MOVE * moved                 # (from, to)
        back[k] = np.argmin(through, axis=0)
        total = through[back[k], np.arange(costs.shape[1])] + costs[k]
    chosen = np.empty(len(costs), int)
    chosen[-1] = int(np.argmin(total))
    for k in range(len(costs) - 1, 0, -1):
        chosen[k - 1] = back[k, chosen[k]]
    return float(total.min()), chosen


def project(poses: np.ndarray, points: np.ndarray, yfov_deg: float, aspect: float):
    """(u, v, depth), each (..., N): points (..., N, 3) seen by cameras poses (..., 4, 4): u, v in
    frame units from the top-left, depth along the view (m)."""
    view = np.linalg.inv(poses)
    local = np.einsum("...ij,...nj->...ni", view[..., :3, :3], np.broadcast_to(points, poses.shape[:-2] + points.shape[-2:]))
    local = local + view[..., None, :3, 3]
    depth = -local[..., 2]
    ty = np.tan(np.radians(yfov_deg) / 2)
    safe = np.where(depth > 1e-6, depth, 1e-6)
    return 0.5 + local[..., 0] / (safe * ty * aspect) / 2, 0.5 - local[..., 1] / (safe * ty) / 2, depth


def screen_points(scene, times, aspect: float = ASPECT, poses: np.ndarray | None = None):
    """Where the group (`group`) is in the main view at times (T,): (uv (T, N, 2) in frame units, 0..1
    from the top-left; his height share (T,): head top to hips as a share of the frame's height, x 1.3
    for his legs; inside (T, N) bool: the point is in front of the camera and inside the frame)."""
    times = np.asarray(times, float)
    poses = main_poses(scene, times) if poses is None else poses
    points, _, _ = group(scene, times)
    view = scene.camera.view_aspect(aspect)
    u, v, depth = project(poses, points, scene.camera.yfov_deg, view)
    inside = (depth > 0.05) & (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1)
    wide, tall = letterbox(view, aspect)        # a view of another aspect sits inside the area, bars around it
    u, v = 0.5 + (u - 0.5) * wide, 0.5 + (v - 0.5) * tall
    size = np.abs(v[:, 3] - v[:, 0]) * 1.3
    return np.stack([u, v], axis=-1), size, inside


def letterbox(view_aspect: float, area_aspect: float) -> tuple[float, float]:
    """(width, height) shares of an area `area_aspect` wide (width / height) that a view `view_aspect` wide
    fills, centred and never stretched: bars above and below a wider view, beside a narrower one."""
    return min(1.0, view_aspect / area_aspect), min(1.0, area_aspect / view_aspect)


def face_forward(scene, times) -> np.ndarray:
    """(T, 3) unit vectors: where the close-up camera sits from his head. The procedural man: his
    body's horizontal forward (root +z). A take or a mesh character: his head's forward in the base
    motion, smoothed over SMOOTH_S on the SOLVE_HZ grid (every genome alike)."""
    times = np.asarray(times, float)
    if isinstance(scene.character, WalkCharacter):
        forward = scene.sample(times).root[:, :3, 2] * np.array([1.0, 0.0, 1.0])
        return forward / np.linalg.norm(forward, axis=1, keepdims=True)
    grid = np.linspace(0.0, scene.duration_s, max(2, int(round(scene.duration_s * SOLVE_HZ)) + 1))
    motion = scene.sample(grid)
    head = motion.gaze_rig.look_frames(motion.world(), "head")[:, :3, 2]
    smooth = _smooth(head, grid)
    out = np.stack([np.interp(times, grid, smooth[:, i]) for i in range(3)], axis=1)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def closeup_forward(scene, motion) -> np.ndarray:
    """(T, 3) unit vectors: where the close-up camera sits from his head in the posed `motion` (a
    clip's, gaze and all): `face_forward` turned by CLOSEUP_SHARE of the turn taking the base motion's
    head forward to the clip's (about their common perpendicular), and never more than CLOSEUP_BELOW_DEG
    further below his face than `face_forward` is (from low down his chest comes between the camera and
    his face). The same rule for every clip: it follows most of a head turn, so his eyes stay in the
    close-up while he looks aside, and not all of it, so the turn still shows as a turn; where the gaze
    has no weight it is `face_forward`."""
    times = np.asarray(motion.times, float)
    base = scene.sample(times)
    before, after = (m.gaze_rig.look_frames(m.world(), "head")[:, :3, 2] for m in (base, motion))
    axis = np.cross(before, after)
    norm = np.linalg.norm(axis, axis=1, keepdims=True)
    angle = CLOSEUP_SHARE * np.arctan2(norm[:, 0], (before * after).sum(axis=1))[:, None]
    axis = axis / np.maximum(norm, 1e-12)
    face = face_forward(scene, times)
    turned = (face * np.cos(angle) + np.cross(axis, face) * np.sin(angle)
              + axis * (axis * face).sum(axis=1, keepdims=True) * (1.0 - np.cos(angle)))   # Rodrigues
    yaw, pitch = _yaw_pitch(turned)
    pitch = np.maximum(pitch, np.minimum(_yaw_pitch(face)[1], 0.0) - np.radians(CLOSEUP_BELOW_DEG))
    return np.stack([np.cos(pitch) * np.sin(yaw), np.sin(pitch), np.cos(pitch) * np.cos(yaw)], axis=1)


def _yaw_pitch(forward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(yaw, pitch) rad of unit vectors (T, 3): yaw about up from +z towards +x, pitch up from the horizon."""
    return np.arctan2(forward[:, 0], forward[:, 2]), np.arcsin(np.clip(forward[:, 1], -1.0, 1.0))


def _smooth(values: np.ndarray, times: np.ndarray, sigma_s: float = SMOOTH_S) -> np.ndarray:
    """(T, D) values smoothed with a Gaussian of sigma_s over time (times (T,), evenly spaced), the
    ends held (zero-phase: the whole clip is known, so there is no lag)."""
    if len(times) < 3:
        return values
    dt = (times[-1] - times[0]) / (len(times) - 1)
    half = int(np.ceil(3 * sigma_s / dt))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) * dt / sigma_s) ** 2)
    k /= k.sum()
    padded = np.concatenate([np.repeat(values[:1], half, 0), values, np.repeat(values[-1:], half, 0)])
    return np.stack([np.convolve(padded[:, d], k, mode="valid") for d in range(values.shape[1])], axis=1)
