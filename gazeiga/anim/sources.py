"""Where a character's base motion comes from: one source per kind of character (`gazeiga.anim.scene`),
each a `MotionSource`. `source_for(character, duration_s)` places the character in a window of the
scene once; `gazeiga.anim.placed.place` calls it and keeps what it gives:

- a `WalkCharacter`: a `WalkSource` (the procedural walk along the scene's path);
- a `TakeCharacter`: a `gazeiga.anim.take.TakeSource` (the take placed in the scene);
- a `MeshCharacter`: a `gazeiga.anim.character.CharacterSource` (its mesh placed, moved by its clip or
  by a take retargeted onto it); a `NodeCharacter` (one inside the set) the same, standing where the set has him.

A new kind of character is a plain-data kind in `gazeiga.anim.scene`, a source class with the protocol's
members, and a case in `source_for`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gazeiga.anim.character import place_character
from gazeiga.anim.motion import GazeRig, Motion, Skeleton, humanoid, named_rig, procedural_walk, standing_hips
from gazeiga.anim.scene import Character, MeshCharacter, NodeCharacter, TakeCharacter, WalkCharacter
from gazeiga.anim.take import TakeSource, placed
from gazeiga.anim.trajectory import Trajectory


class MotionSource(Protocol):
    """What every kind of character gives: its base motion at any times, where he stands, his size and
    his skeleton and gaze rig, and what the camera, the close-up and the BVH export need of him."""

    ground: Trajectory       # his ground position and heading over the scene's time
    height_m: float

    @property
    def skeleton(self) -> Skeleton: ...

    @property
    def rig(self) -> GazeRig: ...

    @property
    def head_sphere(self) -> tuple | None:
        """(centre (3,) in the head joint's frame, radius m) of a head of his own, or None: gazeiga's."""

    @property
    def bvh_take(self) -> TakeSource | None:
        """The take whose own file a BVH export rewrites, or None: a BVH of his skeleton."""

    def sample(self, times) -> Motion:
        """The base Motion at scene times (T,) s."""

    def hips(self, times, world: np.ndarray) -> np.ndarray:
        """(T, 3) where the camera keeps his hips at times (T,), his joints' world transforms (T, J, 4, 4)."""


@dataclass(frozen=True)
class WalkSource:
    """The procedural man walking along `ground` (the scene's path), `height_m` tall."""

    ground: Trajectory
    height_m: float
    head_sphere = None       # gazeiga's own head
    bvh_take = None          # his BVH is gazeiga's skeleton's

    @property
    def skeleton(self) -> Skeleton:
        return humanoid(self.height_m)

    @property
    def rig(self) -> GazeRig:
        return named_rig(self.skeleton)

    def sample(self, times) -> Motion:
        """The base Motion at scene times (T,) s."""
        return procedural_walk(self.skeleton, self.ground, np.asarray(times, float), height_m=self.height_m)

    def hips(self, times, world: np.ndarray) -> np.ndarray:
        return standing_hips(self.ground, self.height_m, times)


def source_for(character: Character, duration_s: float) -> MotionSource:
    """The base-motion source of `character` placed over a window of duration_s. Raises the source's own
    error (MotionError) when a take or a mesh cannot be placed in that window."""
    match character:
        case WalkCharacter():
            return WalkSource(character.path, character.height_m)
        case TakeCharacter():
            return placed(character.take, character.placement, duration_s)
        case MeshCharacter():       # a NodeCharacter too: `stand` is where the set has him
            p = character.placement
            return place_character(character.mesh, clip=p.clip, position=p.position, heading_deg=p.heading_deg,
                                   scale=p.scale, joints=p.joints, eyes=p.eyes, eyes_offset_m=p.eyes_offset_m,
                                   path=p.path, face_forward=p.face_forward, take=character.take, start_s=p.start_s,
                                   duration_s=duration_s,
                                   root_pose=character.stand if isinstance(character, NodeCharacter) else None)
    raise TypeError(f"not a kind of character: {type(character).__name__}")
