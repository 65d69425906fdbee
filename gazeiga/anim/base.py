"""The seam between scenes and base motions. A scene is plain data (what its file says); this module
builds the character's base-motion source from it on demand and caches it per character, so parsing a
scene places nothing, and every caller of one scene shares one placement:

- `motion_source(scene)`: a `WalkSource` (the procedural walk along the scene's path), a
  `gazeiga.anim.take.TakeSource` (a take placed in the scene) or a
  `gazeiga.anim.character.CharacterSource` (a character with its own mesh, placed). Each has `sample(times) -> Motion`,
  `ground` (a Trajectory: his ground position and heading), `height_m`, `skeleton` and `rig`.
- `base_motion(scene, fps | times)`: the base Motion at the clip's frame times (cached per scene
  and fps, its arrays read-only) or at any times.

A new kind of character is a source class with those members and a branch in `_build_source`. Everything that animates, renders, rates or exports a scene calls these two."""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from gazeiga.anim.character import place_character
from gazeiga.anim.motion import GazeRig, Motion, Skeleton, humanoid, named_rig, procedural_walk
from gazeiga.anim.take import placed
from gazeiga.anim.trajectory import Trajectory

_SOURCES: dict = {}        # id(character) -> {duration_s: source}
_MOTIONS: dict = {}        # id(character) -> {(duration_s, fps): Motion}
_MOTIONS_PER_CHARACTER = 4


@dataclass(frozen=True)
class WalkSource:
    """The procedural man walking along `ground` (the scene's path), `height_m` tall."""

    ground: Trajectory
    height_m: float

    @property
    def skeleton(self) -> Skeleton:
        return humanoid(self.height_m)

    @property
    def rig(self) -> GazeRig:
        return named_rig(self.skeleton)

    def sample(self, times) -> Motion:
        """The base Motion at scene times (T,) s."""
        return procedural_walk(self.skeleton, self.ground, np.asarray(times, float), height_m=self.height_m)


def motion_source(scene):
    """The base-motion source of the scene's character, built once per character and window (a
    scene made from another by `dataclasses.replace` with the same character shares it). Raises the
    source's own error (MotionError) when the take cannot be placed in the scene's window."""
    return character_source(scene.character, scene.duration_s)


def character_source(character, duration_s: float):
    """The base-motion source of `character` (a `gazeiga.anim.scene.Character`) over a window of
    duration_s, cached (see motion_source)."""
    per = _cache(_SOURCES, character)
    if duration_s not in per:
        per[duration_s] = _build_source(character, duration_s)
    return per[duration_s]


def _build_source(character, duration_s: float):
    p = character.placement
    if character.mesh is not None:
        return place_character(character.mesh, clip=p.clip, position=p.position, heading_deg=p.heading_deg,
                               scale=p.scale, joints=p.joints, eyes=p.eyes, eyes_offset_m=p.eyes_offset_m, path=p.path,
                               face_forward=p.face_forward,
                               take=character.take,
                               start_s=p.start_s, duration_s=duration_s)
    if character.take is not None:
        return placed(character.take, p, duration_s)
    return WalkSource(character.path, character.height_m)


def base_motion(scene, fps: float | None = None, times=None) -> Motion:
    """The scene character's base motion at the clip's frame times for `fps` (cached; read-only
    arrays: derive new motions with `Motion.with_local` / `dataclasses.replace`), or at `times` (T,) s."""
    if times is not None:
        return motion_source(scene).sample(np.asarray(times, float))
    per = _cache(_MOTIONS, scene.character)
    key = (scene.duration_s, float(fps))
    if key not in per:
        while len(per) >= _MOTIONS_PER_CHARACTER:
            per.pop(next(iter(per)))
        per[key] = _read_only(motion_source(scene).sample(scene.frame_times(fps)))
    return per[key]


def _cache(table: dict, character) -> dict:
    """This character's entry in `table`, dropped when the character is garbage-collected (keyed by
    identity: a Character holds arrays, so it has no value hash)."""
    key = id(character)
    if key not in table:
        table[key] = {}
        weakref.finalize(character, table.pop, key, None)
    return table[key]


def _read_only(motion: Motion) -> Motion:
    for a in (motion.times, motion.root, motion.local, motion.translation):
        if a is not None:
            a.flags.writeable = False
    return motion
