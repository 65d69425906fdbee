"""Parse, then place, once: `place(scene)` builds the `PlacedScene` that everything downstream takes
(the renderer, the exporters, `simulate`, a run and its server): the scene as its file says it, the
character's motion source placed in its window (`gazeiga.anim.sources.source_for`), and what is derived
from them on first use and kept: the base motion at a clip's frame rate, the auto camera's solve, the
head sphere a close-up frames. Nothing here is cached anywhere else: drop the placed scene and all of it
goes with it.

A take too short for the window, or a mapping that fails, is a SceneError naming the scene file, the
[character] key's line and the key, as the reader words its own errors."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from gazeiga.anim import camera
from gazeiga.anim.motion import Motion
from gazeiga.anim.scene import KeyLines, MeshCharacter, Scene, TakeCharacter
from gazeiga.anim.sources import MotionSource, source_for
from gazeiga.errors import GazeigaError, SceneError


@dataclass(frozen=True, eq=False)
class PlacedScene:
    """A scene (`scene`, plain data) with its character placed (`motion_source`); reads through to the
    scene's values (name, duration_s, camera, character, targets, ...)."""

    scene: Scene
    motion_source: MotionSource
    _motions: dict = field(default_factory=dict, init=False, repr=False)   # fps -> the base Motion

    name = property(lambda self: self.scene.name)
    duration_s = property(lambda self: self.scene.duration_s)
    camera = property(lambda self: self.scene.camera)
    character = property(lambda self: self.scene.character)
    targets = property(lambda self: self.scene.targets)
    props = property(lambda self: self.scene.props)
    ground = property(lambda self: self.scene.ground)
    source = property(lambda self: self.scene.source)            # the scene file
    digest = property(lambda self: self.scene.digest)
    repeat_targets = property(lambda self: self.scene.repeat_targets)
    set = property(lambda self: self.scene.set)                  # the shot's set, or None
    target_names = property(lambda self: self.scene.target_names)

    def target_index(self, name: str) -> int:
        return self.scene.target_index(name)

    def n_frames(self, fps: float) -> int:
        return self.scene.n_frames(fps)

    def too_short(self, fps: float) -> str | None:
        return self.scene.too_short(fps)

    def frame_times(self, fps: float) -> np.ndarray:
        return self.scene.frame_times(fps)

    def base_motion(self, fps: float) -> Motion:
        """The base Motion at the clip's frame times for `fps`, made once (read-only arrays: derive new
        motions with `Motion.with_local` / `dataclasses.replace`)."""
        key = float(fps)
        if key not in self._motions:
            self._motions[key] = _read_only(self.sample(self.frame_times(fps)))
        return self._motions[key]

    def sample(self, times) -> Motion:
        """The base Motion at any scene times (T,) s (not kept)."""
        return self.motion_source.sample(np.asarray(times, float))

    @cached_property
    def camera_solve(self) -> tuple:
        """(grid times (K,), poses (K, 4, 4), the close-up's corner) of the auto camera, solved once."""
        return camera.solve(self)

    @property
    def head_sphere(self) -> tuple | None:
        """His own head's sphere (centre in the head joint's frame, radius m), fitted once on his source
        (a mesh character's), or None: gazeiga's head."""
        return self.motion_source.head_sphere

    def camera_poses(self, times) -> np.ndarray:
        """(T, 4, 4) main camera poses at times (T,) s (`gazeiga.anim.camera.main_poses`): a follow
        camera moves with the character's path; an auto camera frames him and the targets."""
        return camera.main_poses(self, times)

    def replaced(self, **changes) -> PlacedScene:
        """This placed scene with scene values changed that do not move the character (the camera, the
        targets, the props, the digest, his colours), his placement shared; its derived values anew."""
        if "duration_s" in changes:
            raise ValueError("a new window places the character anew: place(dataclasses.replace(scene, ...))")
        return PlacedScene(dataclasses.replace(self.scene, **changes), self.motion_source)


def place(scene: Scene) -> PlacedScene:
    """Place the scene's character in its window, once. SceneError (file:line: character.key: ...) when
    a take or a mesh cannot be placed there; a scene not read from a file raises the source's own error."""
    try:
        return PlacedScene(scene, source_for(scene.character, scene.duration_s))
    except GazeigaError as e:
        match scene.character:
            case TakeCharacter(lines=lines) | MeshCharacter(lines=lines) if lines.file:
                raise SceneError(_worded(scene.character, lines, str(e))) from None
        raise


def _worded(character: TakeCharacter | MeshCharacter, lines: KeyLines, message: str) -> str:
    """A placing error as the reader words one: the [character] key it is about, with the take's file
    when it is about the take."""
    if isinstance(character, TakeCharacter):
        return lines.worded(_take_key(message, lines.keys), f"{character.motion_path}: {message}")
    about_take = message.startswith("the take is")      # place_take's, which names no file
    key = _mesh_key(message, lines.keys)
    return lines.worded(key, f"{character.motion_path}: {message}" if about_take else message)


def _mesh_key(message: str, given: dict) -> str:
    """The [character] key a mesh character's error is about."""
    if "face_forward =" in message:     # the face disagrees with the body: the key that settles it
        return "face_forward" if "face_forward" in given else "mesh"
    for key, marks in (("eyes_offset_m", ("eyes_offset_m",)), ("motion", ("retargeting: the take",)), ("start_s", ("the take is",)), ("clip", ("clip ",)),
                       ("joints", ("joints",)), ("eyes", ("eyes =",)), ("scale", ("tall",))):
        if any(m in message for m in marks) and (key in given or key == "scale"):
            return key
    return "motion" if "motion" in given and message.startswith(("the take is", "retargeting")) else "mesh"


def _take_key(message: str, given: dict) -> str:
    """The [character] key a take's error is about (its line is the one the error names)."""
    for key in ("joints", "scale"):
        if message.startswith(key):
            return key
    if message.startswith("the take is") and "start_s" in given:
        return "start_s"
    return "motion"


def _read_only(motion: Motion) -> Motion:
    for a in (motion.times, motion.root, motion.local, motion.translation):
        if a is not None:
            a.flags.writeable = False
    return motion
