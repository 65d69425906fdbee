"""Frames and clips: a `ClipRenderer` draws the scene with a posed character, the main view and the
face close-up (a second pass into a scissor rectangle of the same frame), and `render_clip` encodes
them to an MP4.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Iterator

import numpy as np

from gazeiga.anim.gaze import GazeResult, animate
from gazeiga.anim.motion import Motion
from gazeiga.errors import RenderError
from gazeiga.formats.curves_csv import write_curves
from gazeiga.fsio import atomic_output
from gazeiga.render import backend, video
from gazeiga.render.bodies import Body
from gazeiga.render.graph import closeup_poses, in_view, nodes_back_facing, rigid_node_spheres, scene_graph
from gazeiga.render.overlay import draw_gaze, gaze_lines
from gazeiga.render.settings import RenderSettings
from gazeiga.render.view import View

INSET_BORDER = (250, 250, 250)


class ClipRenderer:
    """Renders frames of `scene` with a posed character. Cheap to create: the GL context and the scene
    graph are cached per process. `pipeline` other than "ours" is for the benchmark (see PIPELINES);
    their pixels differ from ours, and RenderSettings.key() describes "ours" only. body: what to draw
    for the character (a `gazeiga.render.bodies.Body`); None: the scene's own (`body_for(scene)`)."""

    def __init__(self, scene, settings: RenderSettings = RenderSettings(), *, pipeline: str = "ours",
                 body: Body | None = None):
        if pipeline not in backend.PIPELINES:
            raise RenderError(f"unknown render pipeline {pipeline!r}; choose one of {', '.join(backend.PIPELINES)}")
        self.scene, self.settings, self.pipeline = scene, settings, pipeline
        self._offscreen = backend.renderer(settings, pipeline)
        self._graph = scene_graph(scene, settings, pipeline, self._offscreen.pyrender, body, self._offscreen.batches)

    def render_frames(self, motion: Motion, gaze: GazeResult | None = None) -> Iterator[np.ndarray]:
        """Yield one (H, W, 3) uint8 RGB frame per time of `motion` (the character's posed motion).
        `gaze` (the GazeResult that made the motion) is needed by the gaze overlay only."""
        g, settings = self._graph, self.settings
        g.body.check(motion)
        lines = _overlay_lines(settings, motion, gaze)
        body = g.body.pose(motion, motion.world())
        others = g.target_poses(np.asarray(motion.times, float))
        if g.static is not None:
            others = [*others, (g.static, np.broadcast_to(np.eye(4), (len(motion.times), 4, 4)))]
        dynamic = [(node, body.poses[:, m]) for m, node in enumerate(g.body_nodes)] + others
        spheres = body.spheres if not others else np.concatenate([body.spheres, rigid_node_spheres(others, g.spheres)], axis=1)
        main_lod = np.array([n in g.main_only or n is g.static for n, _ in dynamic])   # main view only: his
        # light face, and the ground and props (the close-up shows his head against the sky, alone)
        closeup_lod = np.array([n in g.closeup_only for n, _ in dynamic])   # his fine face: close-up only
        main = self.scene.camera_poses(motion.times)                     # a follow camera moves with him
        views = [View(main, g.main_focal, g.main_centre, g.view_rect, g.main_camera,
                      in_view(spheres, main, g.main_tan) & ~closeup_lod & ~nodes_back_facing(dynamic, g.cones, spheres, main),
                      None if g.chunks is None else g.chunks.seen(main, g.main_tan))]   # the set: main view only
        if settings.inset and self.scene.camera.closeup != "off":
            inset = closeup_poses(self.scene, motion, body.head, g.inset_distance)
            left, top, w, h = rect = g.inset_rect
            views.append(View(inset, g.inset_focal, (left + w / 2, top + h / 2), rect, g.inset_camera,
                              in_view(spheres, inset, g.inset_tan) & ~main_lod))
        bars = None if g.view_rect == g.main_rect else _bars(
            (settings.height, settings.width), g.main_rect, g.view_rect, views[1].rect if len(views) > 1 else None)
        for k in range(len(motion.times)):
            for m, positions, normals in body.vertices(k):
                self._offscreen.write_vertices(g.dynamic_primitives[m], positions, normals)
            frame = self._frame(k, dynamic, views, bars)
            if lines is not None and lines[1][k]:
                for view in views:
                    draw_gaze(frame, view, k, lines[0][k], settings.border_px())
            yield frame

    def _frame(self, k: int, dynamic: list, views: list, bars: np.ndarray | None) -> np.ndarray:
        """Frame k: pose the dynamic nodes, then draw each view (the first fills the frame, a later one
        is drawn over it into its rectangle) with the nodes it sees; black where `bars` (H, W) says."""
        g, gl = self._graph.graph, self._offscreen
        for node, poses in dynamic:
            g.set_pose(node, poses[k])
        colour = None
        try:
            for view in views:
                g.set_pose(view.camera, view.poses[k])
                g.main_camera_node = view.camera
                for (node, _), visible in zip(dynamic, view.seen[k]):
                    node.mesh.is_visible = bool(visible)
                with gl.scissor(view.rect):
                    colour = gl.draw(g, self._graph.batches, None if view.chunks is None else view.chunks[k])
        finally:
            for node, _ in dynamic:
                node.mesh.is_visible = True
        frame = np.ascontiguousarray(gl.read_colour() if colour is None else colour)
        if bars is not None:
            frame[bars] = 0
        if len(views) > 1:
            _draw_border(frame, self.settings, self._graph.inset_rect)
        return frame


def _bars(shape: tuple, area: tuple, view: tuple, keep: tuple | None) -> np.ndarray:
    """(H, W) bool of a frame of `shape`: the bars over the main view's `area` outside its letterboxed `view`
    (the main pass never draws there), but for the close-up's rectangle `keep` drawn over them; made once
    a clip (the rectangles do not change)."""
    bars = np.zeros(shape, bool)
    bars[area[1]:area[1] + area[3], area[0]:area[0] + area[2]] = True
    bars[view[1]:view[1] + view[3], view[0]:view[0] + view[2]] = False
    if keep is not None:
        bars[keep[1]:keep[1] + keep[3], keep[0]:keep[0] + keep[2]] = False
    return bars


def _draw_border(frame: np.ndarray, settings: RenderSettings, rect: tuple) -> None:
    """A light line along the close-up's inner edges (those not on the frame's edge), outside it."""
    left, top, iw, ih = rect
    b, height, width = settings.border_px(), frame.shape[0], frame.shape[1]
    y0, y1, x0, x1 = max(top - b, 0), min(top + ih + b, height), max(left - b, 0), min(left + iw + b, width)
    if top > 0:
        frame[top - b:top, x0:x1] = INSET_BORDER
    if top + ih < height:
        frame[top + ih:top + ih + b, x0:x1] = INSET_BORDER
    if left > 0:
        frame[y0:y1, left - b:left] = INSET_BORDER
    if left + iw < width:
        frame[y0:y1, left + iw:left + iw + b] = INSET_BORDER


def _overlay_lines(settings: RenderSettings, motion: Motion, gaze: GazeResult | None):
    """(segments (T, 2, 3), drawn (T,)) of the gaze overlay, or None when it is off."""
    if settings.overlay == "none":
        return None
    if gaze is None or len(gaze.times) != len(motion.times):
        raise RenderError("the gaze overlay needs the gaze of the motion (render_clip(..., gaze=result) with the "
                          "GazeResult of gazeiga.anim.gaze.animate)")
    return gaze_lines(gaze.eye_position, gaze.gaze_point, gaze.weight)


def render_clip(scene, motion: Motion, settings: RenderSettings, out_path, *, gaze: GazeResult | None = None) -> Path:
    """Render every frame of `motion` and write an H.264 MP4 at `out_path` (atomically). `gaze`: the
    GazeResult that made the motion, needed by the gaze overlay only."""
    n = scene.n_frames(settings.fps)
    if len(motion.times) != n:
        raise RenderError(f"the motion has {len(motion.times)} frames but {scene.name} at {settings.fps:g} fps "
                          f"needs {n}; sample it at scene.frame_times({settings.fps:g})")
    frames = ClipRenderer(scene, settings).render_frames(motion, gaze)
    return video.write_clip(out_path, frames, settings.fps, size=(settings.width, settings.height),
                            expected_frames=n)


def render_frame(scene, motion: Motion, settings: RenderSettings, frame_index: int, *,
                 gaze: GazeResult | None = None) -> np.ndarray:
    """One (H, W, 3) uint8 frame of `motion` (for docs and contact sheets)."""
    if not 0 <= frame_index < len(motion.times):
        raise RenderError(f"frame {frame_index} is outside the motion's 0..{len(motion.times) - 1}")
    k = slice(frame_index, frame_index + 1)
    one = motion.frames(k)
    if gaze is not None:
        gaze = dataclasses.replace(gaze, times=gaze.times[k], weight=gaze.weight[k], gaze_point=gaze.gaze_point[k],
                                   eye_position=gaze.eye_position[k])
    return next(ClipRenderer(scene, settings).render_frames(one, gaze))


def snapshot(scene, motion: Motion, settings: RenderSettings, frame_index: int, out_png, *,
             gaze: GazeResult | None = None) -> Path:
    """Write frame `frame_index` as a PNG at `out_png` (atomically) and return the path."""
    from PIL import Image

    frame = render_frame(scene, motion, settings, frame_index, gaze=gaze)
    out_png = Path(out_png)
    with atomic_output(out_png) as tmp:
        Image.fromarray(frame).save(tmp, format="PNG")
    return out_png


def preview(scene, genome, settings: RenderSettings, *, out=None, curves=None) -> list:
    """Animate one genome; write its curves CSV (no GL needed) and/or render its MP4. Returns the paths."""
    if (why := scene.too_short(settings.fps)) is not None:
        raise RenderError(*why)
    result = animate(scene, genome, settings.fps)
    written = []
    if curves is not None:
        written.append(write_curves(curves, result))
    if out is not None:
        written.append(render_clip(scene, result.motion, settings, Path(out), gaze=result))
    return written
