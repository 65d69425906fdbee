"""The table of character and motion files gazeiga reads, and of the result files it writes, chosen by
suffix and by what the character is (as trimesh's `exchange/` loader and exporter tables). The scene,
`preview`, `new` and the run's export ask this table; a new format is a module plus one entry here.

Readers (`INPUTS`): a scene's `motion = "..."` is a take (kind "take"), its `mesh = "..."` a character
with its own surface (kind "character"). Each reader says which files a run must copy beside its scene
(a .gltf's .bin and images too). Writers (`RESULTS`): every scene exports a BVH (a mesh character with one root node too:
its node tree); a mesh character also its own glTF binary with the gaze added as one animation, and in a scene
with a [set] the shot: the set file with him placed in it (`-shot.glb`).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from gazeiga.anim.gaze import animate
from gazeiga.anim.scene import MeshCharacter
from gazeiga.errors import GazeigaError, MotionError


@dataclass(frozen=True)
class InputFormat:
    """One readable file format: `read` and `files` are "module:function" names, imported when used.
    read(path) -> the format's object; files(path) -> [Path] the file and what it needs beside it."""

    name: str
    suffixes: tuple
    kind: str                # "take" (a motion for a skeleton) | "character" (a mesh with its skeleton) | "set"
    max_bytes: int
    read: str
    files: str

    def load(self, path):
        return _function(self.read)(Path(path))

    def companions(self, path) -> list:
        return _function(self.files)(Path(path))


@dataclass(frozen=True)
class ResultFormat:
    """One result file a scene's character can be exported to: `applies(scene)` says whether this
    character has it; motion(placed scene, fps) -> the base Motion the file holds (the clip's frames, or a
    take's own); write(placed scene, base, gazed, fps) -> (bytes or str, notes), given the base motion and
    the gazed one: a writer writes a gazed motion, it does not gaze one."""

    name: str
    suffix: str
    applies: str
    motion: str
    write: str

    def applies_to(self, scene) -> bool:
        return bool(_function(self.applies)(scene))

    def result(self, scene, genome, fps: float):
        """The file of `genome`'s gaze on the scene's character: the motion this file holds, gazed, written."""
        base = _function(self.motion)(scene, fps)
        return _function(self.write)(scene, base, animate(scene, genome, fps, base=base).motion, fps)


# max_bytes: the one size cap of each format, enforced by its reader (and by a run copying its files).
BVH = InputFormat("BVH", (".bvh",), "take", 64 << 20,   # a few minutes of 120 fps mocap; trim a longer take
                  "gazeiga.formats.bvh_reader:load_bvh", "gazeiga.formats.registry:single_file")
GLTF = InputFormat("glTF 2.0", (".glb", ".gltf", ".vrm"), "character", 64 << 20,   # each file: the .gltf, .bin, image
                   "gazeiga.formats.gltf_reader:load_gltf", "gazeiga.formats.gltf_reader:gltf_files")
SET = InputFormat("glTF 2.0 set", (".glb", ".gltf"), "set", 64 << 20,      # a shot's set: [set] file = ...
                  "gazeiga.formats.gltf_set:load_set", "gazeiga.formats.gltf_reader:gltf_files")
INPUTS = (BVH, GLTF, SET)

BVH_RESULT = ResultFormat("BVH", ".bvh", "gazeiga.formats.registry:has_bvh", "gazeiga.formats.bvh_writer:bvh_motion",
                          "gazeiga.formats.bvh_writer:scene_bvh")
GLB_RESULT = ResultFormat("glTF binary", ".glb", "gazeiga.formats.registry:has_mesh",
                          "gazeiga.formats.gltf_writer:glb_motion", "gazeiga.formats.gltf_writer:scene_glb")
SHOT_RESULT = ResultFormat("glTF binary shot", "-shot.glb", "gazeiga.formats.registry:has_set_and_mesh",
                           "gazeiga.formats.gltf_writer:glb_motion", "gazeiga.formats.gltf_shot:scene_shot_glb")
RESULTS = (BVH_RESULT, GLB_RESULT, SHOT_RESULT)


def _function(name: str):
    module, _, attr = name.partition(":")
    return getattr(importlib.import_module(module), attr)


def single_file(path: Path) -> list:
    return [path]


def has_bvh(scene) -> bool:
    """Every character but a mesh whose node tree has several roots (a BVH has one), unless a BVH take
    drives it (then the take's own file is written)."""
    c = scene.character
    return not isinstance(c, MeshCharacter) or c.take is not None or c.mesh.parents.count(-1) == 1


def has_mesh(scene) -> bool:
    return isinstance(scene.character, MeshCharacter)


def has_set_and_mesh(scene) -> bool:
    """The shot (the set with the character and his gaze) needs a [set] and a character with a mesh file."""
    return scene.set is not None and has_mesh(scene)


def suffixes(kind: str) -> list:
    return [s for f in INPUTS if f.kind == kind for s in f.suffixes]


def input_format(path, kind: str) -> InputFormat:
    """The reader of `path` (by its suffix) for a file of `kind`; MotionError naming what is read."""
    suffix = Path(path).suffix.lower()
    for f in INPUTS:
        if suffix in f.suffixes and f.kind == kind:
            return f
    allowed = ", ".join(suffixes(kind))
    other = next((f for f in INPUTS if suffix in f.suffixes), None)
    if other is not None:
        key = "mesh" if other.kind == "character" else "motion"
        raise MotionError(f"{path}: a {other.name} file is a {'character' if key == 'mesh' else 'take'}; give it as "
                          f"{key} = \"{Path(path).name}\" (a {kind} is {allowed})")
    raise MotionError(f"{path}: gazeiga reads a {kind} from {allowed}; export it in one of those")


def result_formats(scene) -> tuple:
    """The result files this scene's character exports to, in the table's order."""
    return tuple(f for f in RESULTS if f.applies_to(scene))


def result_format(path, scene) -> ResultFormat:
    """The writer for an output file `path` (by suffix) of this scene; GazeigaError if it has none."""
    suffix = Path(path).suffix.lower()
    formats = result_formats(scene)
    for f in formats:
        if f.suffix == suffix:
            return f
    raise GazeigaError(f"{path}: this scene's character exports to {', '.join(f.suffix for f in formats)} "
                       f"(a {suffix or 'name without a suffix'} needs a character with a mesh file)")
