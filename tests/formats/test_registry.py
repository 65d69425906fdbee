"""The table of readers and writers: every entry resolves, suffixes choose, and a wrong kind of file
says which key it belongs to."""

from pathlib import Path

import pytest

from gazeiga.anim.placed import place
from gazeiga.errors import GazeigaError, MotionError
from gazeiga.formats import registry
from gazeiga.formats.scene_toml import load_scene

ROOT = Path(__file__).resolve().parents[2]


def test_every_entry_resolves():
    for f in registry.INPUTS:
        assert callable(registry._function(f.read)) and callable(registry._function(f.files))
        assert all(s.startswith(".") and s == s.lower() for s in f.suffixes)
    for f in registry.RESULTS:
        assert all(callable(registry._function(name)) for name in (f.applies, f.motion, f.write))


def test_suffix_chooses_the_reader():
    assert registry.input_format("walk.BVH", "take").name == "BVH"
    with pytest.raises(MotionError, match=r"walk\.fbx: gazeiga reads a take from \.bvh"):
        registry.input_format("walk.fbx", "take")


def test_writers_by_what_the_character_is():
    scene = place(load_scene(ROOT / "scenes" / "crossing.toml"))
    assert [f.suffix for f in registry.result_formats(scene)][0] == ".bvh"
    assert registry.result_format("out.bvh", scene).suffix == ".bvh"
    with pytest.raises(GazeigaError, match="out.glb: this scene's character exports to .bvh"):
        registry.result_format("out.glb", scene)


@pytest.mark.parametrize("entry, file", [("BVH", "scenes/motions/cmu-131_01-walk.bvh"),
                                         ("GLTF", "scenes/characters/RobotExpressive.glb")])
def test_each_reader_enforces_its_entry_s_size_cap(entry, file, monkeypatch):
    """The cap is the registry's one number: the reader refuses a real file over it (by its size, before
    reading it) and reads it again at the entry's own cap."""
    import dataclasses

    path = ROOT / file
    fmt = getattr(registry, entry)
    assert fmt.load(path) is not None and fmt.max_bytes == 64 << 20
    monkeypatch.setattr(registry, entry, dataclasses.replace(fmt, max_bytes=path.stat().st_size - 1))
    with pytest.raises(MotionError, match=rf"{path.name}: .* MB is too large for a .* \(at most 0 MB\)"):
        fmt.load(path)
