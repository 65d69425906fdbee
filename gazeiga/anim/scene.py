"""The scene as plain data: camera, the character (walk | take | mesh) and his path, gaze targets (on a
path, or a node of the set), static props, the shot's set: what its file says, nothing derived.

Built from a scene TOML file by `gazeiga.formats.scene_toml`; placed once by `gazeiga.anim.placed.place`
(the base motion, the camera's solve, the head sphere), which everything downstream (motion, gaze,
rendering, export) takes. Units: metres, seconds, degrees; frames: see `gazeiga.anim.geometry`. This
module sits at the bottom of `anim/`: it imports geometry, trajectories and values only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gazeiga.anim import geometry
from gazeiga.anim.trajectory import Trajectory
from gazeiga.errors import Option, SceneError

BODIES = ("car", "person", "marker", "box")
SHAPES = ("box",)
# Physiological-ish caps for MA (degrees); a scene may lower or raise them within HARD_CAPS.
DEFAULT_LIMITS_DEG = {"eye": 45.0, "head": 75.0, "chest": 40.0}
HARD_CAPS_DEG = {"eye": 60.0, "head": 100.0, "chest": 70.0}


CAMERA_MODES = ("static", "follow", "auto", "file")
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
    position and look_at unused; side, distance and height bias it. "file": the set's own camera on node
    `node` (position `index` of the set file `shot`): its node's animated world pose, its yfov_deg, and
    its `aspect` (width / height; None: the frame's), letterboxed inside the frame, never stretched."""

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
    node: str = ""                  # file: the set's camera node it looks through
    shot: object = None             # file: the set (a `gazeiga.anim.shot_set.SetFile`) that node is in
    index: int = -1                 # file: that node's position in the set
    aspect: float | None = None     # file: the view's width / height (None: the frame's)
    depth_m: tuple = (0.1, 300.0)   # the main view's near and far planes (file: the camera's znear, zfar)

    def main_aspect(self, frame_aspect: float = 4.0 / 3.0) -> float:
        """The main view's width / height in a frame `frame_aspect` wide with the close-up drawn: the
        frame's, or with closeup = "beside" what the strip leaves left of it (the strip is closeup_size
        of the height wide, at most half the width; `gazeiga.render.settings.RenderSettings.main_rect`
        in pixels, without their rounding to even sides). What a camera framed from the scene alone
        (`gazeiga.anim.camera`, for gazeiga's 4:3 sizes) has to fit the group into."""
        if self.closeup != "beside":
            return frame_aspect
        return frame_aspect - min(self.closeup_size, frame_aspect / 2)

    def view_aspect(self, area_aspect: float) -> float:
        """The main view's width / height in an area `area_aspect` wide: the file camera's own, else the area's."""
        return area_aspect if self.aspect is None else self.aspect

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
class Placement:
    """Where a scene puts its take or mesh character (its [character] keys, plain data): the window's
    start in the take (s), his ground position (m) and heading (deg) there, the gaze joints the scene
    names (role -> joint name, None: found), file units -> metres (None: found from his height); for a
    mesh character its clip and eyes (None: the defaults of `gazeiga.anim.character.place_character`) and
    how far to move added eyes from where they are found."""

    start_s: float = 0.0
    position: tuple = (0.0, 0.0, 0.0)
    heading_deg: float = 0.0
    joints: dict | None = None
    scale: float | None = None
    clip: str | None = None
    eyes: str | None = None
    eyes_offset_m: tuple = (0.0, 0.0, 0.0)   # eyes = "add": each eye moved out, up, forward
    path: object = None          # a mesh character's Trajectory: its clip (a walk cycle in place) carried along it
    face_forward: tuple | None = None   # a mesh character's face forward in its head's frame (None: derived)


@dataclass(frozen=True)
class KeyLines:
    """Where a [character] table's keys are in its scene file, so that the placing step words its errors
    (a take too short for the window, a mapping that fails) as the reader does: file:line: key."""

    file: str = ""
    line: int | None = None  # the [character] table's own line
    keys: dict = field(default_factory=dict)   # key -> line, for the keys the table holds

    def worded(self, key: str, message: str) -> str:
        line = self.keys.get(key, self.line)
        where = f"{self.file}:{line}" if line else self.file
        return f"{where}: character.{key}: {message}"


@dataclass(frozen=True)
class WalkCharacter:
    """The procedural man walking along `path` (the scene's [[character.path]]), `height_m` tall."""

    path: Trajectory
    height_m: float
    limits_deg: dict          # MA cap per joint group: eye, head, chest
    colors: dict              # name -> (3,) RGB in [0, 1]

    def files(self) -> tuple:
        """((key, file as the scene names it, where it was read, reader kind), ...): none."""
        return ()

    @property
    def files_digest(self) -> str:
        """What a clip's hash adds for the files it reads: nothing."""
        return ""


@dataclass(frozen=True)
class TakeCharacter:
    """A BVH take as read (`take`: a `gazeiga.anim.take.Take`), which `placement` puts in the scene."""

    take: object              # gazeiga.anim.take.Take
    placement: Placement
    limits_deg: dict
    colors: dict
    motion_file: str = ""     # the take's file as the scene names it (relative to the scene file)
    motion_path: str = ""     # ... and where it was read from
    lines: KeyLines = field(default_factory=KeyLines)   # where its keys are (no file: not read from one)

    def files(self) -> tuple:
        return (("motion", self.motion_file, self.motion_path, "take"),) if self.motion_file else ()

    @property
    def files_digest(self) -> str:
        return self.take.source_digest


@dataclass(frozen=True)
class MeshCharacter:
    """A character with its own mesh as read (`mesh`: a `gazeiga.anim.character.CharacterFile`), moved by
    its clip or by a BVH take retargeted onto it (`take`, None: its clip), put in the scene by `placement`."""

    mesh: object              # gazeiga.anim.character.CharacterFile
    placement: Placement
    limits_deg: dict
    colors: dict
    mesh_file: str = ""       # the character's file as the scene names it
    mesh_path: str = ""       # ... and where it was read from
    take: object = None       # gazeiga.anim.take.Take | None: a take that drives it instead of its clip
    motion_file: str = ""
    motion_path: str = ""
    lines: KeyLines = field(default_factory=KeyLines)

    def files(self) -> tuple:
        motion = (("motion", self.motion_file, self.motion_path, "take"),) if self.motion_file else ()
        return motion + ((("mesh", self.mesh_file, self.mesh_path, "character"),) if self.mesh_file else ())

    @property
    def files_digest(self) -> str:
        return self.mesh.digest + ("" if self.take is None else f":{self.take.source_digest}")


@dataclass(frozen=True)
class NodeCharacter(MeshCharacter):
    """A mesh character inside the scene's set ([character] node = "Hero"): `mesh` read from the set file
    (`mesh_path`), standing where the set has him: `stand` (4, 4) his parent's world transform at t = 0.
    `set_nodes`: his nodes' positions in the set, which the set does not draw (he is drawn as the character)
    and no target may name."""

    node: str = ""
    set_nodes: tuple = ()
    stand: np.ndarray | None = None


# The gazing character, one kind per source of his base motion (`gazeiga.anim.sources.source_for`).
Character = WalkCharacter | TakeCharacter | MeshCharacter | NodeCharacter


class _Aimed:
    """What every kind of target answers from its `pose(t)` and `size`: a gaze point at an offset in its own
    frame, and its bounding radius (what a camera frames)."""

    def gaze_point(self, t, offset) -> np.ndarray:
        """(T, 3) world position of `offset` (3,) given in this target's object frame."""
        poses = self.pose(t)
        return geometry.apply(poses, np.broadcast_to(np.asarray(offset, float), (len(poses), 3)))

    @property
    def radius_m(self) -> float:
        return 0.5 * float(np.linalg.norm(self.size))


@dataclass(frozen=True)
class Target(_Aimed):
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

    def middle(self, t) -> np.ndarray:
        """(T, 3) the middle of its body in the world (what a camera frames)."""
        return self.gaze_point(t, [0.0, self.size[1] / 2, 0.0])


@dataclass(frozen=True)
class NodeTarget(_Aimed):
    """A target that is a node of the scene's set (`[[target]] node = "Taxi"`): its object frame is the node's
    world rotation and position (`SetFile.rigid`, its scale left out, so offsets are metres along its axes);
    the set draws it. extent (2, 3): the box of its meshes in that frame (min, max)."""

    name: str
    node: str                 # its name in the set file
    index: int                # its position in the set's nodes
    file: object              # gazeiga.anim.shot_set.SetFile
    extent: np.ndarray
    offset_min: np.ndarray
    offset_max: np.ndarray
    body: str = "node"        # drawn by the set, not as a body

    @property
    def size(self) -> np.ndarray:
        return self.extent[1] - self.extent[0]

    def pose(self, t) -> np.ndarray:
        """(T, 4, 4) object-to-world at times t (T,)."""
        return self.file.rigid(self.index, np.atleast_1d(np.asarray(t, float)))

    def middle(self, t) -> np.ndarray:
        return self.gaze_point(t, self.extent.mean(axis=0))


@dataclass(frozen=True)
class ShotSet:
    """The scene's [set]: the file as read (a `gazeiga.anim.shot_set.SetFile`), as the scene names it
    (relative to the scene file) and where it was read from. Drawn at its own coordinates: its frame is
    the scene's (metres, y up)."""

    file: object
    file_name: str
    path: str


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
    set: ShotSet | None = None    # the shot's own set ([set] file = ...), drawn around everything else

    @property
    def target_names(self) -> tuple:
        return tuple(t.name for t in self.targets)

    def target_index(self, name: str) -> int:
        try:
            return self.target_names.index(name)
        except ValueError:
            raise SceneError(f"unknown target {name!r}; this scene has {', '.join(self.target_names)}") from None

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
    character = TakeCharacter(take, placement, limits_deg=dict(DEFAULT_LIMITS_DEG), colors={})
    return Scene(name=name, duration_s=duration, camera=SHEET_CAMERA, character=character, targets=(), props=(),
                 source=name, digest="")
