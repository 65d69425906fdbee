"""The scene as plain data: camera, the character and his path, gaze targets, static props.

Built from a scene TOML file by `gazeiga.formats.scene_toml`; everything downstream (motion, gaze,
rendering) reads only these values. Units: metres, seconds, degrees; frames: see `gazeiga.anim.geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.camera import main_poses
from gazeiga.anim.trajectory import Trajectory
from gazeiga.errors import Option, SceneError

BODIES = ("car", "person", "marker", "box")
SHAPES = ("box",)
# Physiological-ish caps for MA (degrees); a scene may lower or raise them within HARD_CAPS.
DEFAULT_LIMITS_DEG = {"eye": 45.0, "head": 75.0, "chest": 40.0}
HARD_CAPS_DEG = {"eye": 60.0, "head": 100.0, "chest": 70.0}


CAMERA_MODES = ("static", "follow", "auto")
CLOSEUP_CORNERS = ("bottom-right", "bottom-left", "top-right", "top-left", "off", "auto", "beside")
CAMERA_SIDES = ("auto", "left", "right")
CAMERA_HEIGHTS = ("low", "medium", "high")
FOLLOW_AXES = ("world", "heading")
GROUND_RGB = (0.46, 0.52, 0.40)


@dataclass(frozen=True)
class Camera:
    """The main view. "static": at `position`, looking at `look_at` (world, m). "follow": at the
    character's ground position + `position`, looking at his ground position + `look_at` (offsets in
    world axes, or with axes = "heading" in his heading's: x his left, y up, z his forward), so he stays
    framed, at the same size, wherever he walks. "auto": computed from the scene (`gazeiga.anim.camera`):
    position and look_at unused; side, distance and height bias it."""

    position: np.ndarray   # (3,) m: world point (static) or offset from the character (follow)
    look_at: np.ndarray    # (3,) m: likewise
    yfov_deg: float
    mode: str = "static"
    closeup: str = "bottom-right"   # the face close-up's corner of the frame, "auto" (chosen per scene), "beside" or "off"
    closeup_size: float = 0.6       # its side as a share of the frame's height
    axes: str = "world"             # follow: the offsets' axes, "world" or "heading" (his)
    side: str = "auto"              # auto: behind his "left" or "right" shoulder, or whichever sees more
    distance: float = 1.0           # auto: x the distance that just fits the group (> 1: farther)
    height: str = "medium"          # auto: how far down the view looks (low, medium, high)

    def main_aspect(self, frame_aspect: float = 4.0 / 3.0) -> float:
        """The main view's width / height in a frame `frame_aspect` wide with the close-up drawn: the
        frame's, or with closeup = "beside" what the strip leaves left of it (the strip is closeup_size
        of the height wide, at most half the width; `gazeiga.render.settings.RenderSettings.main_rect`
        in pixels, without their rounding to even sides). What a camera framed from the scene alone
        (`gazeiga.anim.camera`, for gazeiga's 4:3 sizes) has to fit the group into."""
        if self.closeup != "beside":
            return frame_aspect
        return frame_aspect - min(self.closeup_size, frame_aspect / 2)

    def poses(self, anchor: np.ndarray, heading_deg=None) -> np.ndarray:
        """(T, 4, 4) camera-to-world, OpenGL convention; anchor (T, 3): the character's ground position
        at each frame, heading_deg (T,): his heading (both ignored by a static camera)."""
        anchor = np.asarray(anchor, float)
        if self.mode != "follow":
            return np.stack([geometry.look_at(self.position, self.look_at) for _ in anchor])
        if self.axes == "world" or heading_deg is None:
            turn = np.broadcast_to(np.eye(3), (len(anchor), 3, 3))
        else:
            turn = geometry.rot_y(np.radians(np.asarray(heading_deg, float)))
        return np.stack([geometry.look_at(a + r @ self.position, a + r @ self.look_at)
                         for a, r in zip(anchor, turn)])


# The character's colours a scene may set ([character.colors]); the renderer has a default for each.
CHARACTER_COLORS = ("skin", "shirt", "trousers", "hair", "shoes", "sclera", "iris", "pupil", "lips")


@dataclass(frozen=True)
class Character:
    """The gazing character as the scene file describes him (plain data): the procedural walk along
    `path`, `height_m` tall; or a take (`take`: a `gazeiga.anim.take.Take` as read from its file), or a
    character with its own mesh (`mesh`: a `gazeiga.anim.character.CharacterFile` as read), that
    `placement` puts in the scene (then path and height_m are None: they come from the take or the
    mesh once placed). `gazeiga.anim.base.motion_source` builds his base motion from this on demand."""

    path: Trajectory | None
    height_m: float | None
    limits_deg: dict          # MA cap per joint group: eye, head, chest
    colors: dict              # name -> (3,) RGB in [0, 1]
    take: object = None       # gazeiga.anim.take.Take | None
    placement: object = None  # gazeiga.anim.take.Placement | None (with a take or a mesh)
    mesh: object = None       # gazeiga.anim.character.CharacterFile | None
    motion_file: str = ""     # the take's file as the scene names it (relative to the scene file)
    motion_path: str = ""     # ... and where it was read from
    mesh_file: str = ""       # a glTF character's file as the scene names it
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
        """(T, 4, 4) main camera poses at times (T,) s (`gazeiga.anim.camera.main_poses`): a follow
        camera moves with the character's path; an auto camera frames him and the targets."""
        return main_poses(self, times)

    def n_frames(self, fps: float) -> int:
        """Frame count of a clip: duration x fps."""
        return int(round(self.duration_s * fps))

    def too_short(self, fps: float) -> tuple | None:
        """Why a clip of this scene at `fps` cannot be made (fewer than 2 frames), as a message's parts, or None."""
        n = self.n_frames(fps)
        if n >= 2:
            return None
        return (f"duration_s = {self.duration_s:g} s at {fps:g} fps gives {n} frame(s) and a clip needs at least 2; "
                "raise ", Option("fps"), " or the scene's duration_s")

    def frame_times(self, fps: float) -> np.ndarray:
        """(T,) times of the frames, k / fps."""
        return np.arange(self.n_frames(fps)) / float(fps)


# The take's contact sheet and a scene around a bare take: in front of him, on his left.
SHEET_CAMERA = Camera(np.array([2.0, 1.5, 2.8]), np.array([0.0, 1.0, 0.0]), 45.0, "follow")


def take_scene(take, placement, duration_s: float | None = None, name: str = "take") -> Scene:
    """A bare scene around a take (`gazeiga.anim.take.Take`) placed by `placement`: no targets, no
    props, SHEET_CAMERA; its window is the rest of the take after placement.start_s unless given."""
    duration = take.duration_s - placement.start_s if duration_s is None else duration_s
    character = Character(path=None, height_m=None, limits_deg=dict(DEFAULT_LIMITS_DEG), colors={}, take=take,
                          placement=placement)
    return Scene(name=name, duration_s=duration, camera=SHEET_CAMERA, character=character, targets=(), props=(),
                 source=name, digest="")
