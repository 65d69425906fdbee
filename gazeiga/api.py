"""Library entry points behind the CLI: each takes plain arguments, returns plain values."""

from __future__ import annotations

from pathlib import Path

from gazeiga.curves import write_curves
from gazeiga.gaze import animate
from gazeiga.genome import GenomeSpace, load_genome
from gazeiga.scene import load_scene


def preview(scene_path, genome_path, *, out=None, curves=None, size=(480, 360), fps=30, inset=True,
            gl="osmesa") -> list:
    """Animate one genome; write its curves CSV and/or render its MP4. Returns the paths written."""
    scene = load_scene(scene_path)
    genome = load_genome(genome_path, GenomeSpace.from_scene(scene))
    result = animate(scene, genome, fps)
    written = []
    if curves is not None:
        written.append(write_curves(curves, result))
    if out is not None:
        from gazeiga import render  # GL only when a video is asked for

        settings = render.RenderSettings(width=size[0], height=size[1], fps=fps, inset=inset, gl=gl)
        written.append(render.render_clip(scene, result.motion, settings, Path(out)))
    return written
