"""gazeiga: character gaze behaviour tuned by an interactive genetic algorithm (Mori, Toyama, Shoji).

The package is grouped by pipeline stage: `anim` (scene, placing, motion, gaze), `ga` (the IGA), `formats`
(files), `render` (clips and pairs), `farm` (render jobs), `review` (run directories), `cli`.
`import gazeiga` is light: the main types below are imported on first use, and GL only when a clip
is rendered.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Scene": "gazeiga.anim.scene", "Genome": "gazeiga.anim.genome", "Motion": "gazeiga.anim.motion",
    "animate": "gazeiga.anim.gaze", "GenomeSpace": "gazeiga.ga.space", "IGAConfig": "gazeiga.ga.config",
    "SimulatedRater": "gazeiga.ga.rater", "load_scene": "gazeiga.formats.scene_toml",
    "load_genome": "gazeiga.formats.genome_json", "RenderSettings": "gazeiga.render.settings",
    "Run": "gazeiga.review.run", "RunOptions": "gazeiga.review.create", "create_run": "gazeiga.review.create",
    "simulate": "gazeiga.ga.simulate", "advance": "gazeiga.review.advance", "place": "gazeiga.anim.placed",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'gazeiga' has no attribute {name!r}")
