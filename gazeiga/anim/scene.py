"""The scene as plain data: camera, the character and his path, gaze targets, static props.

Built from a scene TOML file by `gazeiga.formats.scene_toml`; everything downstream (motion, gaze,
rendering) reads only these values. Units: metres, seconds, degrees; frames: see `gazeiga.anim.geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.trajectory import Trajectory
from gazeiga.errors import SceneError

BODIES = ("car", "person", "marker", "box")
SHAPES = ("box",)
# Physiological-ish caps for MA (degrees); a scene may lower or raise them within HARD_CAPS.
DEFAULT_LIMITS_DEG = {"eye": 45.0, "head": 75.0, "chest": 40.0}
HARD_CAPS_DEG = {"eye": 60.0, "head": 100.0, "chest": 70.0}


CAMERA_MODES = ("static", "follow")
CLOSEUP_CORNERS = ("bottom-right", "bottom-left", "top-right", "top-left", "off")
GROUND_RGB = (0.46, 0.52, 0.40)


@dataclass(frozen=True)
class Camera:
    """The main view. "static": at `position`, looking at `look_at` (world, m). "follow": at the
    character's ground position + `position`, looking at his ground position + `look_at` (offsets in
    world axes, m), so he stays framed, at the same size, wherever he walks."""

    position: np.ndarray   # (3,) m: world point (static) or offset from the character (follow)
    look_at: np.ndarray    # (3,) m: likewise
    yfov_deg: float
    mode: str = "static"
    closeup: str = "bottom-right"   # the face close-up's corner of the frame, or "off"
    closeup_size: float = 0.6       # its side as a share of the frame's height

    def poses(self, anchor: np.ndarray) -> np.ndarray:
        """(T, 4, 4) camera-to-world, OpenGL convention; anchor (T, 3): the character's ground position
        at each frame (ignored by a static camera)."""
        anchor = np.asarray(anchor, float) if self.mode == "follow" else np.zeros((len(anchor), 3))
        return np.stack([geometry.look_at(a + self.position, a + self.look_at) for a in anchor])


# The character's colours a scene may set ([character.colors]); the renderer has a default for each.
CHARACTER_COLORS = ("skin", "shirt", "trousers", "hair", "shoes", "sclera", "iris", "pupil", "lips")


@dataclass(frozen=True)
class Character:
    """The gazing character. Its base motion is the procedural walk along `path`, or a take (`take`, a
    `gazeiga.anim.take.TakeSource`: a BVH placed in the scene); then `path` is the take's ground path
    (his position under the hips and heading, smoothed) and `height_m` its standing height. A character
    with its own mesh (`mesh_file`): `take` is a `gazeiga.anim.character.CharacterSource` (the same
    sample(times), skeleton and rig), `path` where it stands."""

    path: Trajectory
    height_m: float
    limits_deg: dict          # MA cap per joint group: eye, head, chest
    colors: dict              # name -> (3,) RGB in [0, 1]
    take: object = None       # TakeSource | None
    motion_file: str = ""     # the take's file as the scene names it (relative to the scene file)
    motion_path: str = ""     # ... and where it was read from
    mesh_file: str = ""       # a glTF character's file as the scene names it (then `take` is its CharacterSource)
    mesh_path: str = ""       # ... and where it was read from


@dataclass(frozen=True)
class Target:
    name: str
    body: str                 # car | person | marker | box
    size: np.ndarray          # (3,) m: x (width), y (height), z (length) in its own frame
    color: np.ndarray         # (3,) RGB in [0, 1]
    offset_min: np.ndarray    # (3,) m, object frame
    offset_max: np.ndarray    # (3,) m, object frame
    path: Trajectory

    def pose(self, t) -> np.ndarray:
        """(T, 4, 4) object-to-world at times t (T,)."""
        return self.path.transforms(t)

    def gaze_point(self, t, offset) -> np.ndarray:
        """(T, 3) world position of `offset` (3,) given in this target's object frame."""
        poses = self.pose(t)
        return geometry.apply(poses, np.broadcast_to(np.asarray(offset, float), (len(poses), 3)))


@dataclass(frozen=True)
class Prop:
    name: str
    shape: str
    size: np.ndarray
    position: np.ndarray
    heading_deg: float
    color: np.ndarray


@dataclass(frozen=True)
class Scene:
    name: str
    duration_s: float
    camera: Camera
    character: Character
    targets: tuple
    props: tuple
    source: str               # the file it was read from
    digest: str               # sha256 of the file bytes: part of every clip's content hash
    ground: tuple | None = GROUND_RGB   # the ground plane's colour, None: no ground plane
    repeat_targets: bool = False  # may a gaze shift look at the same target as the one before it

    @property
    def target_names(self) -> tuple:
        return tuple(t.name for t in self.targets)

    def target_index(self, name: str) -> int:
        try:
            return self.target_names.index(name)
        except ValueError:
            raise SceneError(f"unknown target {name!r}; this scene has {', '.join(self.target_names)}") from None

    def camera_poses(self, times) -> np.ndarray:
        """(T, 4, 4) main camera poses at times (T,) s: a follow camera moves with the character's path."""
        return self.camera.poses(self.character.path.position(times))

    def n_frames(self, fps: float) -> int:
        """Frame count of a clip: duration x fps."""
        return int(round(self.duration_s * fps))

    def too_short(self, fps: float) -> str | None:
        """Why a clip of this scene at `fps` cannot be made (fewer than 2 frames), or None."""
        n = self.n_frames(fps)
        if n >= 2:
            return None
        return (f"duration_s = {self.duration_s:g} s at {fps:g} fps gives {n} frame(s) and a clip needs at least 2; "
                "raise --fps or the scene's duration_s")

    def frame_times(self, fps: float) -> np.ndarray:
        """(T,) times of the frames, k / fps."""
        return np.arange(self.n_frames(fps)) / float(fps)
