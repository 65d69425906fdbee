"""`gazeiga character FILE`: what it finds in the bundled robot and a synthetic VRM, the four-sides sheet,
and one-line errors that say what to do."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from click.testing import CliRunner
from PIL import Image

from gazeiga.anim.placed import place
from gazeiga.cli import cli

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_gltf import write_glb  # noqa: E402

ROBOT = Path(__file__).resolve().parents[2] / "scenes" / "characters" / "RobotExpressive.glb"


def test_the_robot_as_found(tmp_path):
    done = CliRunner().invoke(cli, ["character", str(ROBOT), "--scale", "0.4", "--clip", "Idle",
                                    "--sheet", str(tmp_path / "s.png"), "--eyes", "none"])
    assert done.exit_code == 0, done.output
    out = done.output
    for said in ("4 skinned and 15 rigid primitive(s), 3237 triangles, 3 material(s), 0 base colour texture(s)",
                 "Idle (3.33 s)",
                 "height:    1.79 m", "forward +z", "head   Head", "by name", "eyes:      none",
                 "morph targets (blend shapes) are ignored"):
        assert said in out, out
    sheet = np.asarray(Image.open(tmp_path / "s.png").convert("RGB"))
    marks = np.all(sheet == (30, 90, 250), axis=2)          # the head's mark
    assert sheet.shape[1] > 3 * sheet.shape[0] and marks.any()


def test_errors_are_one_line_with_what_to_do(tmp_path):
    done = CliRunner().invoke(cli, ["character", str(ROBOT)])
    assert done.exit_code == 1 and "4.47 m tall" in done.output and "give --scale 0.3919 to make" in done.output
    assert "[character]" not in done.output                       # the command's option, not the scene's key
    write_glb(tmp_path / "c.glb")
    done = CliRunner().invoke(cli, ["character", str(tmp_path / "c.glb"), "--clip", "Run"])
    assert done.exit_code == 1 and "clip 'Run' is not in" in done.output and "'Idle'" in done.output
    (tmp_path / "x.glb").write_bytes(b"PK\x03\x04 a zip")
    done = CliRunner().invoke(cli, ["character", str(tmp_path / "x.glb")])
    assert done.exit_code == 1 and "not a glTF file" in done.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.glb", "x.glb"]


def test_the_bundled_scene_is_under_4_mb_with_its_licence():
    from gazeiga.formats.registry import result_formats
    from gazeiga.formats.scene_toml import load_scene

    scene = place(load_scene(ROBOT.parents[1] / "character.toml"))
    source = scene.motion_source
    assert source.skeleton.names[source.rig.index("head")] == "Head" and source.eyes == "none"
    assert [f.suffix for f in result_formats(scene)] == [".bvh", ".glb"]
    assert ROBOT.stat().st_size < 4 << 20
    licence = (ROBOT.parent / "RobotExpressive.LICENSE.md").read_text()
    assert "CC0 1.0" in licence and "three.js" in licence
