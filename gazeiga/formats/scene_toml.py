"""Scene TOML: schema, validation, and the `Scene` it describes (`gazeiga.anim.scene`): what the file
tells, read and checked; placing its character is `gazeiga.anim.placed.place`'s (with the lines of the
[character] keys kept in the scene, so that its errors name them too).

Every mistake raises `SceneError("<file>:<line>: <key>: <what is wrong>; <what is allowed>")`. Unknown
keys are errors too, so a typo never silently falls back to a default. The schema is in README.md.
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from gazeiga.anim.character import EYES
from gazeiga.anim.genome import JOINT_GROUPS, MIN_MAX_DEG
from gazeiga.anim.scene import (
    BODIES,
    CAMERA_HEIGHTS,
    CAMERA_MODES,
    CAMERA_SIDES,
    CHARACTER_COLORS,
    CLOSEUP_CORNERS,
    DEFAULT_LIMITS_DEG,
    FOLLOW_AXES,
    GROUND_RGB,
    HARD_CAPS_DEG,
    SHAPES,
    Camera,
    Character,
    KeyLines,
    MeshCharacter,
    NodeCharacter,
    NodeTarget,
    Placement,
    Prop,
    Scene,
    ShotSet,
    TakeCharacter,
    Target,
    WalkCharacter,
)
from gazeiga.anim.take import Take
from gazeiga.anim.trajectory import Trajectory
from gazeiga.errors import GazeigaError, SceneError
from gazeiga.formats import fields, shown
from gazeiga.formats.bvh_reader import take_of
from gazeiga.formats.gltf_reader import load_set_character
from gazeiga.formats.registry import input_format
from gazeiga.fsio import read_input

NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
WORLD_M = 1000.0  # every position within a kilometre of the origin: a street, and float32 GL precision
EYES_OFFSET_M = 1.0  # eyes_offset_m: each of out, up, forward within a metre (a giant's head is under 2 m)

_ARRAY_TABLE = re.compile(r"^\[\[\s*([A-Za-z0-9_.]+)\s*\]\]")
_TABLE = re.compile(r"^\[\s*([A-Za-z0-9_.]+)\s*\]")
_KEY = re.compile(r"^([A-Za-z0-9_-]+)\s*=")


def key_lines(text: str) -> dict:
    """Map key paths as errors spell them (`target[1].path[0].t`) to the line defining them. A small
    scanner for the TOML this schema uses (tables, arrays of tables, keys); inline tables map to
    their key's line."""
    lines, counts, table = {}, {}, ""

    def resolve(dotted: str) -> str:
        path = ""
        for part in dotted.split("."):
            path = f"{path}.{part}" if path else part
            if path in counts:
                path = f"{path}[{counts[path]}]"
        return path

    for number, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if m := _ARRAY_TABLE.match(s):
            parent, _, leaf = m.group(1).rpartition(".")
            base = f"{resolve(parent)}.{leaf}" if parent else leaf
            counts[base] = counts.get(base, -1) + 1
            table = f"{base}[{counts[base]}]"
        elif m := _TABLE.match(s):
            table = resolve(m.group(1))
        elif m := _KEY.match(s):
            lines.setdefault(f"{table}.{m.group(1)}" if table else m.group(1), number)
            continue
        else:
            continue
        lines.setdefault(table, number)
    return lines


def _line_of(lines: dict, where: str) -> int | None:
    """The line of `where`, or of its nearest enclosing key that has one."""
    while where:
        if where in lines:
            return lines[where]
        where = where.rpartition(".")[0] if "." in where else ""
    return None


class _Reader:
    """Typed access to one TOML table, with errors that name the file and the key path."""

    def __init__(self, file: str, table: Any, where: str = "", lines: dict | None = None):
        self.file, self.where, self.lines = file, where, lines or {}
        self.table = self.checked(table, fields.table, called="a table")

    def fail(self, message: str):
        key = f"{self.where}: " if self.where else ""
        line = _line_of(self.lines, self.where)
        raise SceneError(f"{self.file}:{line}: {key}{message}" if line else f"{self.file}: {key}{message}")

    def checked(self, value, check, *args, name: str | None = None, **kwargs):
        """`value` checked by `check` (a `gazeiga.formats.fields` check); the error names this key
        (or its child `name`) with its line."""
        try:
            return check(value, *args, **kwargs)
        except fields.Bad as e:
            (self if name is None else self.child(name, {})).fail(str(e))

    def key(self, name: str) -> str:
        return f"{self.where}.{name}" if self.where else name

    def only(self, *allowed: str) -> None:
        for k in self.table:
            if k not in allowed:
                self.child(k, {}).fail(f"unknown key {k!r}; allowed here: {', '.join(allowed)}")

    def child(self, name: str, value: Any) -> "_Reader":
        return _Reader(self.file, value, self.key(name), self.lines)

    def raw(self, name: str, default: Any = ...) -> Any:
        if name in self.table:
            return self.table[name]
        if default is ...:
            self.fail(f"missing key {name!r}")
        return default

    def number(self, name: str, default: Any = ..., lo: float = -np.inf, hi: float = np.inf,
               strict_lo: bool = False) -> float:
        v = self.checked(self.raw(name, default), fields.number, name=name)
        if v < lo or v > hi or (strict_lo and v == lo):
            bound = f"> {lo}" if strict_lo else f">= {lo}"
            self.child(name, {}).fail(f"{v} is out of range; allowed: {bound} and <= {hi}")
        return float(v)

    def vector(self, name: str, default: Any = ..., lo: float = -np.inf, hi: float = np.inf) -> np.ndarray:
        v = self.checked(self.raw(name, default), fields.vector, name=name)
        arr = np.asarray(v, float)
        if np.any(arr < lo) or np.any(arr > hi):
            self.child(name, {}).fail(f"{v} is out of range; each value must be in [{lo}, {hi}]")
        return arr

    def text(self, name: str, default: Any = ..., choices: tuple = ()) -> str:
        v = self.checked(self.raw(name, default), fields.text, called="a string", name=name)
        return self.checked(v, fields.choice, choices, name=name) if choices else v

    def flag(self, name: str, default: bool) -> bool:
        return self.checked(self.raw(name, default), fields.flag, name=name)

    def tables(self, name: str, required: bool = True) -> list:
        v = self.raw(name, ... if required else [])
        if not isinstance(v, list) or (required and not v):
            self.child(name, {}).fail(f"must be one or more [[{_table_header(self.key(name))}]] tables")
        return [_Reader(self.file, item, f"{self.key(name)}[{i}]", self.lines) for i, item in enumerate(v)]


def _table_header(key: str) -> str:
    """The TOML header of an array of tables at `key`: `target[0].path` -> `target.path`."""
    return re.sub(r"\[\d+\]", "", key)


def _read_path(r: _Reader, name: str, duration: float, smoothing: float) -> Trajectory:
    keys = r.tables(name)
    times, positions, headings = [], [], []
    for k in keys:
        k.only("t", "position", "heading_deg")
        t = k.number("t", lo=0.0, hi=duration)
        if times and t <= times[-1]:
            k.child("t", {}).fail(f"{t} must be later than the previous keyframe's {times[-1]} (keyframes in time order)")
        times.append(t)
        positions.append(k.vector("position", lo=-WORLD_M, hi=WORLD_M))
        headings.append(k.number("heading_deg", default=headings[-1] if headings else 0.0))
    return Trajectory.build(times, positions, headings, smoothing)


TAKE_KEYS = ("motion", "start_s", "position", "heading_deg", "joints", "scale")
MESH_KEYS = ("mesh", "clip", "motion", "start_s", "eyes", "eyes_offset_m", "position", "heading_deg", "joints",
             "scale", "face_forward")
WALK_KEYS = ("height_m", "smoothing_s", "path")


def _read_character(r: _Reader, duration: float, folder: Path | None, shot: ShotSet | None = None) -> Character:
    if "node" in r.table:
        return _read_node_character(r, duration, folder, shot)
    if "mesh" in r.table:
        return _read_mesh_character(r, duration, folder)
    for k in ("clip", "eyes", "eyes_offset_m", "face_forward"):
        if k in r.table:
            r.child(k, {}).fail("is for a character with a mesh file; add mesh = \"file.glb\" or remove it")
    if "motion" in r.table:
        for k in WALK_KEYS:
            if k in r.table:
                r.child(k, {}).fail(f"is for the procedural walk; a character with a motion file takes "
                                    f"{', '.join(TAKE_KEYS)} (his path and height come from the take)")
        r.only(*TAKE_KEYS, "limits_deg", "colors")
    else:
        for k in TAKE_KEYS[1:]:
            if k in r.table:
                r.child(k, {}).fail("is for a character with a motion file; add motion = \"file.bvh\" or remove it")
        r.only(*WALK_KEYS, "limits_deg", "colors")
    limits, colors = _limits_and_colors(r)
    if "motion" in r.table:
        take, placement, file = _read_take(r, folder)
        return TakeCharacter(take, placement, limits, colors, motion_file=r.table["motion"], motion_path=file,
                             lines=_key_lines(r))
    smoothing = r.number("smoothing_s", default=0.3, lo=0.0, hi=2.0)
    return WalkCharacter(path=_read_path(r, "path", duration, smoothing),
                         height_m=r.number("height_m", default=1.75, lo=0.5, hi=2.5), limits_deg=limits,
                         colors=colors)


def _key_lines(r: _Reader) -> KeyLines:
    """Where the [character] table and each of its keys are, for the placing step's errors."""
    return KeyLines(r.file, _line_of(r.lines, r.where), {k: _line_of(r.lines, r.key(k)) for k in r.table})


def _read_mesh_character(r: _Reader, duration: float, folder: Path | None) -> MeshCharacter:
    """[character] mesh = "file.glb" (.gltf, .vrm; relative to the scene file), its clip and placement."""
    if "motion" in r.table and "clip" in r.table:
        r.child("motion", {}).fail("a mesh character moves by its own clip or by a BVH take, not both; remove "
                                   "clip or motion")
    if "start_s" in r.table and "motion" not in r.table:
        r.child("start_s", {}).fail("is for a BVH take (motion = \"file.bvh\"); a clip starts at 0 and loops")
    if "height_m" in r.table:
        r.child("height_m", {}).fail("is not for a character with a mesh file: its height is the file's (give "
                                     "scale = ... to resize it)")
    if "path" in r.table:
        for k in ("motion", "position", "heading_deg"):
            if k in r.table:
                r.child(k, {}).fail("the [[character.path]] gives where it stands and which way it faces; a "
                                    "mesh character follows a path with its own clip: remove " + k + " or the path")
    elif "smoothing_s" in r.table:
        r.child("smoothing_s", {}).fail("smooths a [[character.path]]; add the path or remove it")
    r.only(*MESH_KEYS, "path", "smoothing_s", "limits_deg", "colors")
    limits, colors = _limits_and_colors(r)
    name, path, reader = _input_file(r, "mesh", "character", folder)
    placement, take, take_path = _mesh_placement(r, duration, folder)
    return MeshCharacter(reader.load(path), placement, limits, colors, mesh_file=name, mesh_path=str(path),
                         take=take, motion_file=r.table.get("motion", ""), motion_path=take_path, lines=_key_lines(r))


def _mesh_placement(r: _Reader, duration: float, folder: Path | None, clip: str | None = None) -> tuple:
    """(Placement, its take or None, where the take was read) of a mesh character's keys; clip: the default."""
    given = _given_joints(r)
    clip = r.text("clip") if "clip" in r.table else clip
    eyes = r.text("eyes", choices=EYES) if "eyes" in r.table else None
    eyes_offset = tuple(r.vector("eyes_offset_m", [0.0, 0.0, 0.0], -EYES_OFFSET_M, EYES_OFFSET_M))
    position = r.vector("position", [0.0, 0.0, 0.0], -WORLD_M, WORLD_M)
    heading = r.number("heading_deg", 0.0, -360.0, 360.0)
    scale = r.number("scale", None, 1e-6, 1e6, strict_lo=True) if "scale" in r.table else None
    face = _face_forward(r) if "face_forward" in r.table else None
    take, take_path = _read_bvh(r, folder) if "motion" in r.table else (None, "")
    along = (_read_path(r, "path", duration, r.number("smoothing_s", default=0.3, lo=0.0, hi=2.0))
             if "path" in r.table else None)
    placement = Placement(start_s=r.number("start_s", 0.0, 0.0, 3600.0), position=position, heading_deg=heading,
                          joints=given or None, scale=scale, clip=clip, eyes=eyes,
                          eyes_offset_m=eyes_offset, path=along, face_forward=face)
    return placement, take, take_path


NODE_KEYS = ("node", "clip", "motion", "start_s", "eyes", "eyes_offset_m", "joints", "face_forward", "limits_deg",
             "colors")


def _read_node_character(r: _Reader, duration: float, folder: Path | None, shot: ShotSet | None) -> NodeCharacter:
    """[character] node = "Hero": a skinned character inside the set file, standing where the set has him
    (his parent's world transform at t = 0); his clip by default the set's animations that key his nodes."""
    if shot is None:
        r.child("node", {}).fail("names a character inside the scene's set, and the scene has none; add [set] file = "
                                 "\"set.glb\", or give mesh = \"hero.glb\" instead")
    if "mesh" in r.table:
        r.child("mesh", {}).fail("the character is read from his own file (mesh) or from the set (node), not both; "
                                 "remove one")
    for k in ("position", "heading_deg", "path", "smoothing_s", "scale", "height_m"):
        if k in r.table:
            r.child(k, {}).fail(f"the set places him and gives his size; move him in the set or use mesh = "
                                f"\"hero.glb\" (remove {k})")
    if "motion" in r.table and "clip" in r.table:
        r.child("motion", {}).fail("a mesh character moves by its own clip or by a BVH take, not both; remove "
                                   "clip or motion")
    if "start_s" in r.table and "motion" not in r.table:
        r.child("start_s", {}).fail("is for a BVH take (motion = \"file.bvh\"); a clip starts at 0 and loops")
    r.only(*NODE_KEYS)
    name = r.text("node")
    f = shot.file
    try:
        f.index(name)
        char, nodes, parent = load_set_character(shot.path, name)
    except GazeigaError as e:
        r.child("node", {}).fail(str(e))
    limits, colors = _limits_and_colors(r)
    placement, take, take_path = _mesh_placement(r, duration, folder, char.clips[0].name if char.clips else None)
    stand = f.world(parent, [0.0])[0] if parent >= 0 else np.eye(4)
    return NodeCharacter(char, placement, limits, colors, mesh_path=shot.path, take=take,
                         motion_file=r.table.get("motion", ""), motion_path=take_path, lines=_key_lines(r),
                         node=name, set_nodes=nodes, stand=stand)


def _face_forward(r: _Reader) -> tuple:
    """[character] face_forward: the face's forward in the head's frame (any length but zero)."""
    v = r.vector("face_forward", lo=-WORLD_M, hi=WORLD_M)
    if np.linalg.norm(v) < 1e-9:
        r.child("face_forward", {}).fail("must not be zero: it is the direction the face looks in the head's frame, "
                                         "like [0.0, 0.0, 1.0]")
    return tuple(float(x) for x in v)


def _given_joints(r: _Reader) -> dict:
    given = r.child("joints", r.raw("joints", {}))
    for role, joint in given.table.items():
        given.checked(joint, fields.text, called="a joint name (a string)", name=role)
    return given.table


def _input_file(r: _Reader, key: str, kind: str, folder: Path | None) -> tuple:
    """(the file as the scene names it, where it is: relative to the scene file's folder, its reader) of a
    file key (`kind`: a `gazeiga.formats.registry` input kind); a name the kind has no reader for fails."""
    name = r.text(key)
    try:
        reader = input_format(name, kind)
    except GazeigaError as e:
        r.child(key, {}).fail(str(e))
    return name, Path(name) if folder is None or Path(name).is_absolute() else folder / name, reader


def _read_bvh(r: _Reader, folder: Path | None):
    """(Take, where it was read) of [character] motion = "file.bvh" (relative to the scene file)."""
    name, path, reader = _input_file(r, "motion", "take", folder)
    bvh = reader.load(path)
    try:
        return take_of(bvh), str(path)
    except GazeigaError as e:
        r.child("motion", {}).fail(str(e))


def _read_take(r: _Reader, folder: Path | None) -> tuple[Take, Placement, str]:
    """[character] motion = "file.bvh" (relative to the scene file) and its placement keys: (the take
    as read, where the scene puts it, the file it was read from)."""
    take, path = _read_bvh(r, folder)
    given = _given_joints(r)
    placement = Placement(start_s=r.number("start_s", 0.0, 0.0, 3600.0),
                          position=r.vector("position", [0.0, 0.0, 0.0], -WORLD_M, WORLD_M),
                          heading_deg=r.number("heading_deg", 0.0, -360.0, 360.0), joints=given or None,
                          scale=r.number("scale", None, 1e-6, 1e6, strict_lo=True) if "scale" in r.table else None)
    return take, placement, path


def _limits_and_colors(r: _Reader) -> tuple[dict, dict]:
    limits = dict(DEFAULT_LIMITS_DEG)
    lr = r.child("limits_deg", r.raw("limits_deg", {}))
    lr.only(*JOINT_GROUPS)
    for g in JOINT_GROUPS:
        limits[g] = lr.number(g, default=limits[g], lo=MIN_MAX_DEG, hi=HARD_CAPS_DEG[g])  # a genome's max >= 1
    cr = r.child("colors", r.raw("colors", {}))
    cr.only(*CHARACTER_COLORS)
    return limits, {k: cr.vector(k, lo=0.0, hi=1.0) for k in cr.table}


PATH_TARGET_KEYS = ("body", "size", "color", "smoothing_s", "path")


def _read_target(r: _Reader, duration: float, shot: ShotSet | None) -> Target | NodeTarget:
    if "node" in r.table:
        return _read_node_target(r, shot)
    r.only("name", "body", "size", "color", "offset_min", "offset_max", "smoothing_s", "path")
    name = _target_name(r)
    lo, hi = _offsets(r, None)
    return Target(name=name, body=r.text("body", choices=BODIES), size=r.vector("size", lo=0.01, hi=50.0),
                  color=r.vector("color", default=[0.8, 0.8, 0.8], lo=0.0, hi=1.0), offset_min=lo,
                  offset_max=hi, path=_read_path(r, "path", duration, r.number("smoothing_s", 0.0, 0.0, 2.0)))


def _target_name(r: _Reader) -> str:
    name = r.text("name")
    if not NAME_RE.match(name):
        r.child("name", {}).fail(f"{name!r} must be lower-case letters, digits and _ (it is used in file names)")
    return name


def _offsets(r: _Reader, default) -> tuple:
    """(offset_min, offset_max) (3,) each, given or the `default` (2, 3) box (None: both required)."""
    lo = r.vector("offset_min", ... if default is None else default[0].tolist())
    hi = r.vector("offset_max", ... if default is None else default[1].tolist())
    if np.any(lo > hi):
        r.child("offset_min", {}).fail(f"{lo.tolist()} must be <= offset_max {hi.tolist()} on every axis")
    return lo, hi


def _read_node_target(r: _Reader, shot: ShotSet | None) -> NodeTarget:
    """[[target]] node = "Taxi": a node of the set; its animated world pose is the path, its meshes' box in
    its frame the default offset range (offset_min / offset_max override either side)."""
    if shot is None:
        r.child("node", {}).fail("names a node of the scene's set, and the scene has none; add [set] file = "
                                 "\"set.glb\", or give the target a body, size and path instead")
    for k in PATH_TARGET_KEYS:
        if k in r.table:
            r.child(k, {}).fail("is for a target on a path; a node target moves and is drawn as its node in the set: "
                                "remove it (offset_min and offset_max may stay)")
    r.only("name", "node", "offset_min", "offset_max")
    name, node = _target_name(r), r.text("node")
    try:
        index = shot.file.index(node)
    except GazeigaError as e:
        r.child("node", {}).fail(str(e))
    extent = shot.file.extent(index)
    lo, hi = _offsets(r, extent)
    return NodeTarget(name=name, node=node, index=index, file=shot.file, extent=extent, offset_min=lo, offset_max=hi)


def _read_set(r: _Reader, folder: Path | None) -> ShotSet:
    """[set] file = "set.glb" (.gltf with its .bin and images; relative to the scene file)."""
    r.only("file")
    name, path, reader = _input_file(r, "file", "set", folder)
    set_file = reader.load(path)
    problem = set_file.units_problem()
    if problem:
        r.child("file", {}).fail(problem)
    return ShotSet(set_file, name, str(path))


def _read_prop(r: _Reader) -> Prop:
    r.only("name", "shape", "size", "position", "heading_deg", "color")
    return Prop(name=r.text("name"), shape=r.text("shape", default="box", choices=SHAPES),
                size=r.vector("size", lo=0.001, hi=1000.0), position=r.vector("position", lo=-WORLD_M, hi=WORLD_M),
                heading_deg=r.number("heading_deg", default=0.0), color=r.vector("color", lo=0.0, hi=1.0))


# The keys of each camera mode: (where the camera is, what it looks at); auto's bias keys.
_CAMERA_KEYS = {"static": ("position", "look_at"), "follow": ("offset", "look_offset"), "auto": (), "file": ()}
_AUTO_KEYS = ("side", "distance", "height")
VERSIONS = (1, 2)   # 2: follow offsets in his heading's axes by default (1: world axes, as written before)


def _read_camera(r: _Reader, moving: bool, version: int, shot: ShotSet | None = None) -> Camera:
    """[camera]: mode "static" (position, look_at: world points), "follow" (offset, look_offset: from
    the character's ground position, in world axes or his heading's: `axes`, default by the format's
    version), "auto" (side, distance, height) or "file" (the set's camera: node, optional when the set
    has one); yfov_deg (but "file"), closeup, closeup_size for all. The default mode: "auto" for a take or
    a mesh character (`moving`) with no placed camera, else "static"."""
    placed = any(k in r.table for keys in _CAMERA_KEYS.values() for k in keys)
    mode = r.text("mode", default="auto" if moving and not placed else "static", choices=CAMERA_MODES)
    if mode == "file":
        return _read_file_camera(r, shot)
    if "node" in r.table:
        r.child("node", {}).fail(f"is for mode = \"file\" (the set's own camera); a {mode} camera does not take it")
    keys = _CAMERA_KEYS[mode]
    takes = " and ".join(keys) if keys else ", ".join(_AUTO_KEYS)
    for other, other_keys in _CAMERA_KEYS.items():
        for k in other_keys + (_AUTO_KEYS if other == "auto" else ()) + (("axes",) if other == "follow" else ()):
            if other != mode and k in r.table and k not in keys:
                r.child(k, {}).fail(f"is for mode = \"{other}\"; a {mode} camera takes {takes}")
    extra = _AUTO_KEYS if mode == "auto" else ("axes",) if mode == "follow" else ()
    r.only("mode", *keys, *extra, "yfov_deg", "closeup", "closeup_size")
    if mode == "auto":
        at = to = np.zeros(3)
    else:
        at, to = (r.vector(k, lo=-WORLD_M, hi=WORLD_M) for k in keys)
    camera = Camera(at, to, r.number("yfov_deg", 40.0, 5.0, 120.0), mode,
                    r.text("closeup", "auto" if mode == "auto" else "bottom-right", CLOSEUP_CORNERS),
                    r.number("closeup_size", 0.6, 0.2, 0.9),
                    axes=r.text("axes", "world" if version == 1 else "heading", FOLLOW_AXES),
                    side=r.text("side", "auto", CAMERA_SIDES), distance=r.number("distance", 1.0, 0.5, 4.0),
                    height=r.text("height", "medium", CAMERA_HEIGHTS))
    if mode != "auto" and np.allclose(camera.position, camera.look_at):
        r.child(keys[1], {}).fail(f"must differ from {keys[0]} (the camera looks from {keys[0]} towards {keys[1]})")
    return camera


FAR_M = 2000.0     # the far plane of a file camera that leaves it infinite (2 km of set in view)


def _read_file_camera(r: _Reader, shot: ShotSet | None) -> Camera:
    """mode = "file": the set's camera on `node` (optional when the set has one camera); its pose, yfov
    and aspect are the file's, the close-up's keys as for any mode."""
    others = ('choose mode = "static" (position, look_at), "follow" or "auto"')
    if shot is None:
        r.child("mode", {}).fail(f"\"file\" looks through the set's own camera, and the scene has no [set]; add "
                                 f"[set] file = \"set.glb\" (with a camera in it), or {others}")
    for k in r.table:
        if k not in ("mode", "node", "closeup", "closeup_size"):
            why = "the file's camera has its own field of view" if k == "yfov_deg" else f"unknown key {k!r}"
            r.child(k, {}).fail(f"{why}; a file camera takes node, closeup and closeup_size: remove it")
    f, cameras = shot.file, shot.file.cameras
    names = ", ".join(f.names[c.node] for c in cameras)
    if "node" in r.table:
        name = r.text("node")
        try:
            index = f.index(name)
        except GazeigaError as e:
            r.child("node", {}).fail(str(e))
        camera = next((c for c in cameras if c.node == index), None)
        if camera is None:
            fix = (f"give node = one of its cameras: {names}" if cameras else
                   f"the file has no camera: add one in your editor and export again, or {others}")
            if f.kinds[index] == "camera":         # the reader leaves orthographic cameras out
                r.child("node", {}).fail(f"{f.path}: camera {name!r} is orthographic, and gazeiga draws a perspective "
                                         "camera only; make it perspective in your editor (Blender: Camera > Lens > "
                                         f"Type) and export again, or {fix}")
            r.child("node", {}).fail(f"{f.path}: node {name!r} is {_a(f.kinds[index])} node, not a camera; {fix}")
    elif not cameras:
        r.child("mode", {}).fail(f"{f.path} has no camera; add one in your editor and export the set again, or "
                                 f"{others}")
    elif len(cameras) > 1:
        r.child("mode", {}).fail(f"{f.path} has {len(cameras)} cameras ({names}); give node = one of them")
    else:
        camera = cameras[0]
    return Camera(np.zeros(3), np.zeros(3), camera.yfov_deg, "file",
                  r.text("closeup", "auto", CLOSEUP_CORNERS), r.number("closeup_size", 0.6, 0.2, 0.9),
                  node=f.names[camera.node], shot=f, index=camera.node, aspect=camera.aspect,
                  depth_m=(camera.znear, camera.zfar or FAR_M))


def _a(kind: str) -> str:
    return f"an {kind}" if kind[0] in "aeiou" else f"a {kind}"


def _version(r: _Reader) -> int:
    """version = 1 (the default: scenes written before it) or 2."""
    v = r.raw("version", 1)
    if not isinstance(v, int) or isinstance(v, bool) or v not in VERSIONS:
        r.child("version", {}).fail(f"{shown(v)} is not a scene format version; use one of "
                                    f"{', '.join(map(str, VERSIONS))} (2: follow offsets in his heading's axes)")
    return v


def parse_scene(data: dict, file: str, digest: str = "", lines: dict | None = None, folder: Path | None = None) -> Scene:
    """Validate a decoded TOML document and build the Scene (plain data: nothing placed); `lines` (from `key_lines`) lets errors
    name the line of the offending key; `folder`: where a motion file's relative path starts."""
    r = _Reader(file, data, "", lines)
    r.only("name", "version", "duration_s", "repeat_targets", "camera", "character", "target", "prop", "ground",
           "set")
    duration = r.number("duration_s", lo=0.0, hi=120.0, strict_lo=True)
    shot = _read_set(r.child("set", r.raw("set")), folder) if "set" in r.table else None
    raw_character = r.raw("character", {})
    moving = isinstance(raw_character, dict) and any(k in raw_character for k in ("motion", "mesh", "node"))
    camera = _read_camera(r.child("camera", r.raw("camera", ... if not moving else {})), moving, _version(r), shot)
    targets = tuple(_read_target(t, duration, shot) for t in r.tables("target"))
    names = [t.name for t in targets]
    for i, n in enumerate(names):
        if n in names[:i]:
            r.child(f"target[{i}]", {}).child("name", {}).fail(f"{n!r} is used twice; target names must be unique")
    character = _read_character(r.child("character", r.raw("character")), duration, folder, shot)
    for i, t in enumerate(targets):
        if isinstance(character, NodeCharacter) and isinstance(t, NodeTarget) and t.index in character.set_nodes:
            r.child(f"target[{i}]", {}).child("node", {}).fail(
                f"{t.node!r} is part of the character (node = {character.node!r}), who cannot look at himself; "
                "give a node of the set outside him")
    if character.files_digest:  # a clip's hash covers the take's (mesh's) bytes
        digest = hashlib.sha256(f"{digest}:{character.files_digest}".encode()).hexdigest()
    if shot is not None:        # ... and the set's
        digest = hashlib.sha256(f"{digest}:set:{shot.file.digest}".encode()).hexdigest()
    return Scene(name=r.text("name"), duration_s=duration, camera=camera, character=character,
                 targets=targets, props=tuple(_read_prop(p) for p in r.tables("prop", required=False)),
                 source=file, digest=digest, ground=_read_ground(r, shot is None),
                 repeat_targets=r.flag("repeat_targets", False), set=shot)


def _read_ground(r: _Reader, default_on: bool = True):
    """ground = [r, g, b] (its colour) or "off" (no ground plane: a stage of props, or the sky); a scene with
    a set has none unless it gives a colour (the set has its own ground)."""
    value = r.raw("ground", list(GROUND_RGB) if default_on else "off")
    if value == "off":
        return None
    if isinstance(value, str):
        r.child("ground", {}).fail(f"{value!r}: give a colour [r, g, b] in 0-1, or \"off\"")
    return tuple(r.vector("ground", list(GROUND_RGB), lo=0.0, hi=1.0))


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene TOML file (`gazeiga.anim.placed.place` places it). Raises SceneError
    naming the file and key."""
    path = Path(path)
    raw = read_input(path, "scene", error=SceneError)
    try:
        data = tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise SceneError(f"{path}: not UTF-8 text; save the scene as UTF-8") from None
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{path}: invalid TOML: {e}") from None
    except RecursionError:
        raise SceneError(f"{path}: arrays or tables nested too deeply to be a scene; see scenes/crossing.toml") from None
    return parse_scene(data, str(path), hashlib.sha256(raw).hexdigest(), key_lines(raw.decode("utf-8-sig")),
                       path.parent)
