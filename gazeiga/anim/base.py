"""The seam between scenes and base motions: one function gives the character's base motion for a
scene at any frame rate, whatever its source (the procedural walk along a keyframed path, or a take
read from a BVH). Everything that animates, renders, rates or exports a scene calls `base_motion`."""

from __future__ import annotations

import numpy as np

from gazeiga.anim.motion import Motion, humanoid, procedural_walk


def base_motion(scene, fps: float | None = None, times=None) -> Motion:
    """The scene character's base motion at the clip's frame times for `fps`, or at `times` (T,) s."""
    times = scene.frame_times(fps) if times is None else np.asarray(times, float)
    character = scene.character
    if character.take is not None:
        return character.take.sample(times)
    return procedural_walk(humanoid(character.height_m), character.path, times, height_m=character.height_m)
