"""Frames and clips: a `ClipRenderer` draws the scene with a posed character, the main view and the
face close-up (a second pass into a scissor rectangle of the same frame), and `render_clip` encodes
them to an MP4.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from gazeiga.anim.gaze import animate
from gazeiga.anim.motion import Motion
from gazeiga.errors import RenderError
from gazeiga.formats.curves_csv import write_curves
from gazeiga.fsio import atomic_output
from gazeiga.render import backend, video
from gazeiga.render.graph import in_view, inset_camera_poses, scene_graph
from gazeiga.render.settings import RenderSettings

INSET_BORDER = (250, 250, 250)


class ClipRenderer:
    """Renders frames of `scene` with a posed character. Cheap to create: the GL context and the scene
    graph are cached per process. `pipeline` other than "ours" is for the benchmark (see PIPELINES);
    their pixels differ from ours, and RenderSettings.key() describes "ours" only."""

    def __init__(self, scene, settings: RenderSettings = RenderSettings(), *, pipeline: str = "ours"):
        if pipeline not in backend.PIPELINES:
            raise RenderError(f"unknown render pipeline {pipeline!r}; choose one of {', '.join(backend.PIPELINES)}")
        self.scene, self.settings, self.pipeline = scene, settings, pipeline
        self._offscreen = backend.renderer(settings, pipeline)
        self._graph = scene_graph(scene, settings, pipeline, backend.current().pyrender)

    def render_frames(self, motion: Motion) -> Iterator[np.ndarray]:
        """Yield one (H, W, 3) uint8 RGB frame per time of `motion` (the character's posed motion)."""
        _check_motion(motion, self._graph.character)
        world = motion.world()
        sk = motion.skeleton
        main = self.scene.camera_poses(motion.times)        # (T, 4, 4): a follow camera moves with him
        dynamic = [(node, world[:, sk.index(j)]) for j, node in self._graph.character.items()]
        dynamic += self._graph.target_poses(np.asarray(motion.times, float))
        inset = inset_camera_poses(motion, world) if self.settings.inset else None
        seen = None if inset is None else in_view(dynamic, self._graph.spheres, inset, self._graph.inset_tan)
        for k in range(len(motion.times)):
            yield self._frame(k, main[k], dynamic, None if inset is None else (inset[k], seen[k]))

    def _frame(self, k: int, main: np.ndarray, dynamic: list, inset) -> np.ndarray:
        """Frame k: pose the nodes and the main camera (main: (4, 4) pose), draw the main view, then the
        inset (inset = (camera pose (4, 4), (N,) bool: which dynamic nodes the inset camera can see)) into
        its scissor rectangle."""
        b, g, r = backend.current(), self._graph.graph, self._offscreen
        for node, poses in dynamic:
            g.set_pose(node, poses[k])
        g.set_pose(self._graph.main_camera, main)
        g.main_camera_node = self._graph.main_camera
        colour = self._pass(r, g)
        if inset is not None:
            left, top, iw, ih = self.settings.inset_rect()
            g.set_pose(self._graph.inset_camera, inset[0])
            g.main_camera_node = self._graph.inset_camera
            for (node, _), visible in zip(dynamic, inset[1]):
                node.mesh.is_visible = bool(visible)
            r._platform.make_current()
            b.GL.glEnable(b.GL.GL_SCISSOR_TEST)
            b.GL.glScissor(left, self.settings.height - top - ih, iw, ih)
            try:
                colour = self._pass(r, g)
            finally:
                r._platform.make_current()
                b.GL.glDisable(b.GL.GL_SCISSOR_TEST)
                for node, _ in dynamic:
                    node.mesh.is_visible = True
        if colour is None:
            colour = r._renderer.read_color_buf()
        frame = np.ascontiguousarray(colour)
        if inset is not None:
            _draw_border(frame, self.settings)
        return frame

    def _pass(self, r, g):
        """One forward pass; returns the colour buffer if the backend read it back, else None."""
        flags = backend.current().pyrender.RenderFlags
        if self.pipeline == "stock":
            return r.render(g)[0]          # pyrender as installed: reads colour and depth back
        r._platform.make_current()
        if r._platform.supports_framebuffers():     # EGL: render into pyrender's FBO and read it
            return r._renderer.render(g, flags.OFFSCREEN)[0]
        r._renderer.render(g, flags.NONE)           # OSMesa: draw; the caller reads colour once
        return None



def _draw_border(frame: np.ndarray, settings: RenderSettings) -> None:
    left, top, iw, ih = settings.inset_rect()
    b = settings.border_px()
    frame[top:top + ih + b, max(left - b, 0):left] = INSET_BORDER
    frame[top + ih:top + ih + b, max(left - b, 0):left + iw] = INSET_BORDER


def _check_motion(motion: Motion, joints: dict) -> None:
    missing = [j for j in joints if j not in motion.skeleton.names]
    if missing:
        raise RenderError(f"the motion's skeleton has no joint(s) {', '.join(missing)}; "
                          "render a motion made from gazeiga.anim.motion.humanoid()")
    if len(motion.times) == 0:
        raise RenderError("the motion has no frames to render")


def render_clip(scene, motion: Motion, settings: RenderSettings, out_path) -> Path:
    """Render every frame of `motion` and write an H.264 MP4 at `out_path` (atomically)."""
    n = scene.n_frames(settings.fps)
    if len(motion.times) != n:
        raise RenderError(f"the motion has {len(motion.times)} frames but {scene.name} at {settings.fps:g} fps "
                          f"needs {n}; sample it at scene.frame_times({settings.fps:g})")
    frames = ClipRenderer(scene, settings).render_frames(motion)
    return video.write_clip(out_path, frames, settings.fps, size=(settings.width, settings.height),
                            expected_frames=n)


def render_frame(scene, motion: Motion, settings: RenderSettings, frame_index: int) -> np.ndarray:
    """One (H, W, 3) uint8 frame of `motion` (for docs and contact sheets)."""
    if not 0 <= frame_index < len(motion.times):
        raise RenderError(f"frame {frame_index} is outside the motion's 0..{len(motion.times) - 1}")
    one = Motion(motion.skeleton, motion.times[frame_index:frame_index + 1],
                 motion.root[frame_index:frame_index + 1], motion.local[frame_index:frame_index + 1])
    return next(ClipRenderer(scene, settings).render_frames(one))


def snapshot(scene, motion: Motion, settings: RenderSettings, frame_index: int, out_png) -> Path:
    """Write frame `frame_index` as a PNG at `out_png` (atomically) and return the path."""
    from PIL import Image

    frame = render_frame(scene, motion, settings, frame_index)
    out_png = Path(out_png)
    with atomic_output(out_png) as tmp:
        Image.fromarray(frame).save(tmp, format="PNG")
    return out_png


def preview(scene, genome, settings: RenderSettings, *, out=None, curves=None) -> list:
    """Animate one genome; write its curves CSV (no GL needed) and/or render its MP4. Returns the paths."""
    result = animate(scene, genome, settings.fps)
    written = []
    if curves is not None:
        written.append(write_curves(curves, result))
    if out is not None:
        written.append(render_clip(scene, result.motion, settings, Path(out)))
    return written
