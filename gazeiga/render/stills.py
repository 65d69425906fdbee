"""Stills: frames at chosen times as one PNG, to check a framing without encoding a clip
(`gazeiga preview --stills 1.0,3.0 -o frames.png`), and the contact sheet of a take with its mapped
gaze joints marked (`gazeiga motion FILE.bvh --sheet out.png`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gazeiga.anim.camera import screen_points
from gazeiga.anim.motion import Motion
from gazeiga.anim.placed import PlacedScene
from gazeiga.anim.scene import Camera
from gazeiga.errors import Option, RenderError
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.compose import contact_sheet
from gazeiga.render.graph import closeup_corner, closeup_poses, inset_distance_m, main_view
from gazeiga.render.meshes import EYE_RADIUS_M, HEAD_SCALE, head_sphere
from gazeiga.render.settings import RenderSettings
from gazeiga.render.skinned import scene_body
from gazeiga.render.view import View

# Marks of the mapped joints on a take's sheet (RGB): chest, neck, head, eyes.
MARKS = {"chest": (230, 40, 40), "neck": (250, 160, 0), "head": (30, 90, 250), "eye_l": (0, 200, 80),
         "eye_r": (0, 200, 80)}


def frame_indices(motion: Motion, times_s) -> np.ndarray:
    """The frame of `motion` nearest each time (s); RenderError for a time outside it."""
    times = np.asarray(times_s, float)
    last = motion.times[-1]
    outside = [f"{t:g}" for t in times if t < -1e-9 or t > last + 1e-9]
    if outside:
        raise RenderError(Option("stills"), f" {', '.join(outside)}: outside the clip's 0-{last:g} s")
    return np.abs(motion.times[None, :] - times[:, None]).argmin(axis=1)


def write_stills(scene: PlacedScene, motion: Motion, settings: RenderSettings, times_s, out_png, *, gaze=None,
                 marks: bool = False) -> Path:
    """The frames of `motion` at `times_s` side by side in one PNG (4 a row), labelled with their times."""
    k = frame_indices(motion, times_s)
    frames = list(ClipRenderer(scene, settings).render_frames(motion.frames(k), _gaze_frames(gaze, k)))
    if marks:
        area = settings.main_rect(closeup_corner(scene, settings), scene.camera.closeup_size)
        rect, focal, centre = main_view(scene, settings, area)
        view = View(scene.camera_poses(motion.times[k]), focal, centre, rect)
        world = motion.frames(k).world()
        for i, frame in enumerate(frames):
            _mark_joints(frame, view, i, motion, world[i])
    return contact_sheet(frames, out_png, labels=[f"t={motion.times[i]:.2f}s" for i in k])


def _gaze_frames(gaze, k):
    if gaze is None:
        return None
    import dataclasses

    return dataclasses.replace(gaze, times=gaze.times[k], weight=gaze.weight[k], gaze_point=gaze.gaze_point[k],
                               eye_position=gaze.eye_position[k], eye_forward=gaze.eye_forward[k])


def _mark_joints(frame: np.ndarray, view: View, k: int, motion: Motion, world: np.ndarray) -> None:
    """A square of MARKS' colour on each mapped joint (world (J, 4, 4) of view's frame k), in place."""
    rig = motion.gaze_rig
    for role, rgb in MARKS.items():
        if role not in rig.joints:
            continue
        (u, v), depth = (a[0] for a in view.project(world[None, rig.index(role), :3, 3], k))
        if depth <= 0 or not (np.isfinite(u) and np.isfinite(v)):
            continue
        r = max(2, frame.shape[1] // 160)
        x0, y0 = int(round(u)), int(round(v))
        frame[max(0, y0 - r):max(0, y0 + r + 1), max(0, x0 - r):max(0, x0 + r + 1)] = rgb


def take_sheet(scene: PlacedScene, out_png, *, count: int = 8, size=(320, 240)) -> Path:
    """`count` frames spread over the rest of the take after the window's start (a bare take's scene,
    `gazeiga.anim.scene.take_scene`), its mapped gaze joints marked (MARKS), as one PNG."""
    take, placement = scene.character.take, scene.character.placement
    times = np.linspace(0.0, take.duration_s - placement.start_s, count)
    motion = scene.sample(times)
    settings = RenderSettings(width=size[0], height=size[1], fps=30, inset=False)
    return write_stills(scene, motion, settings, times, out_png, marks=True)


IRIS_SEEN_DEG = 70.0    # an iris turned further than this from the close-up camera is hard to read: at
                        # 320x240 both irises then show ~70 px in the close-up, ~390 px facing it
                        # (coded renders; any pixel at all shows up to ~100 deg: bench_framing.py --check)


def _in_main_view(scene: PlacedScene, settings: RenderSettings, times: np.ndarray) -> np.ndarray:
    """(T, N) bool: the group's points (`gazeiga.anim.camera.group`) inside the main view and, when
    the close-up is drawn over it, not under it."""
    corner = closeup_corner(scene, settings)
    main_width = settings.main_rect(corner, scene.camera.closeup_size)[2]
    uv, _, inside = screen_points(scene, times, main_width / settings.height)
    if settings.inset and scene.camera.closeup not in ("off", "beside"):
        left, top, w, h = settings.inset_rect(corner, scene.camera.closeup_size)
        u, v = uv[..., 0] * settings.width, uv[..., 1] * settings.height
        inside = inside & ~((u >= left) & (u <= left + w) & (v >= top) & (v <= top + h))
    return inside


def eyes_seen(scene: PlacedScene, motion: Motion) -> np.ndarray | None:
    """(T,) bool: both his irises face the face close-up's camera (each within IRIS_SEEN_DEG of the
    line to it, on the side of his head it sees); None for a body without gazeiga's eyeballs."""
    body = scene_body(scene)
    face = getattr(body, "face", None)
    if face is None:
        return None
    world = motion.world()
    pose = body.pose(motion, world)
    camera = closeup_poses(scene, motion, pose.head, inset_distance_m(body.head_radius_m))[:, :3, 3]
    eyes = face.poses(motion, world)[:, [i for i, m in enumerate(face.meshes) if m.name.startswith("eye")][-2:]]
    radius = EYE_RADIUS_M * HEAD_SCALE * face.head_sphere[1] / head_sphere(1.0)[1]     # his eyeball's (m)
    iris = eyes[..., :3, 3] + radius * eyes[..., :3, 2]
    to_camera = camera[:, None] - iris
    to_camera /= np.linalg.norm(to_camera, axis=-1, keepdims=True)
    facing = (to_camera * eyes[..., :3, 2]).sum(axis=-1) > np.cos(np.radians(IRIS_SEEN_DEG))
    return facing.all(axis=1)


def keep_framing(scene: PlacedScene, settings: RenderSettings, gaze, genome) -> dict:
    """The keep phases' figures of one clip (gaze: its `gazeiga.anim.gaze.GazeResult`, genome: its
    Genome): {"frames": keep-phase frames, "target": share of them with the shift's target (its
    middle) in the main view and clear of the close-up, "eyes": share with both his irises facing the
    close-up (nan: no close-up, or no eyeballs of ours)}."""
    times = np.asarray(gaze.times, float)
    names = scene.target_names
    shown = np.full(len(times), -1)
    for s in genome.shifts:                     # each keep phase: the frames its target is held
        shown[(times >= s.t_in) & (times <= s.t_out)] = names.index(s.target)
    keep = shown >= 0
    if not keep.any():
        return {"frames": 0, "target": float("nan"), "eyes": float("nan")}
    inside = _in_main_view(scene, settings, times[keep])
    target = float(inside[np.arange(keep.sum()), 4 + shown[keep]].mean())
    eyes = eyes_seen(scene, gaze.motion) if settings.inset and scene.camera.closeup != "off" else None
    return {"frames": int(keep.sum()), "target": target,
            "eyes": float("nan") if eyes is None else float(eyes[keep].mean())}


def framing(scene: PlacedScene, settings: RenderSettings, fps: float = 10.0) -> dict:
    """How the scene's main view frames him and the targets over the clip (from the scene alone):
    {"him": share of frames with his head and chest in view, "size": his median height as a share of
    the frame's, "targets": {name: share of frames in view}}. In view: inside the frame and, when the
    close-up is drawn, not under it."""
    times = scene.frame_times(fps) if scene.n_frames(fps) >= 2 else np.array([0.0, scene.duration_s])
    _, size, _ = screen_points(scene, times, settings.main_rect(closeup_corner(scene, settings),
                                                                 scene.camera.closeup_size)[2] / settings.height)
    inside = _in_main_view(scene, settings, times)
    return {"him": float((inside[:, 1] & inside[:, 2]).mean()), "size": float(np.median(size)),
            "targets": {t.name: float(inside[:, 4 + i].mean()) for i, t in enumerate(scene.targets)}}


def framing_lines(scene: PlacedScene, settings: RenderSettings, gaze=None, genome=None) -> list:
    """The framing report as printed: him in view, his size, each target in view; given the clip's
    gaze (`gazeiga.anim.gaze.GazeResult`) and genome, its keep phases' figures (`keep_framing`)."""
    f = framing(scene, settings)
    targets = ", ".join(f"{name} {share:.0%}" for name, share in f["targets"].items())
    lines = [f"framing ({scene.camera.mode} camera{', close-up ' + closeup_corner(scene, settings) if settings.inset and scene.camera.closeup != 'off' else ''}): "
             f"him in view {f['him']:.0%} of frames, {f['size']:.0%} of the frame's height (median)"
             + (f"; targets in view: {targets}" if targets else "")]
    if gaze is not None and genome is not None:
        k = keep_framing(scene, settings, gaze, genome)
        gazed = " then ".join(dict.fromkeys(s.target for s in genome.shifts))
        eyes = "" if k["eyes"] != k["eyes"] else f", both his eyes in the close-up {k['eyes']:.0%}"
        lines.append(f"keep phase ({k['frames']} frames at {settings.fps:g} fps): the gazed target ({gazed}) in view "
                     f"{k['target']:.0%} of them{eyes}" if k["frames"] else
                     "keep phase: none in this genome (t_in = t_out)")
    return lines


SIDES = (("front", 0.0), ("left", 90.0), ("back", 180.0), ("right", 270.0))


def character_sheet(scene: PlacedScene, out_png, *, size=(320, 240)) -> Path:
    """A mesh character (a scene with its mesh, at rest, no targets) from four sides, front, its left,
    back, its right, with its mapped gaze joints marked (MARKS), as one PNG."""
    source = scene.motion_source
    motion = source.sample([0.0])
    height = source.height_m
    settings = RenderSettings(width=size[0], height=size[1], fps=30, inset=False)
    frames = []
    for _, deg in SIDES:
        a = np.radians(deg)
        distance = 1.6 * height + 0.6
        eye = np.array([distance * np.sin(a), 0.65 * height, distance * np.cos(a)])
        camera = Camera(eye, np.array([0.0, 0.5 * height, 0.0]), 45.0, "follow", closeup="off")
        seen = scene.replaced(camera=camera, targets=(), props=(), digest="")
        frame = next(iter(ClipRenderer(seen, settings).render_frames(motion)))
        focal = (settings.height / 2) / np.tan(np.radians(camera.yfov_deg) / 2)
        view = View(seen.camera_poses(motion.times), focal, (settings.width / 2, settings.height / 2),
                    (0, 0, settings.width, settings.height))
        _mark_joints(frame, view, 0, motion, motion.world()[0])
        frames.append(frame)
    return contact_sheet(frames, out_png, labels=[name for name, _ in SIDES])
