"""Bring your own shot, as a user drives it: `gazeiga motion`, a scene over a take, preview --bvh and
--stills, a run over the bundled CMU take rendered, voted, advanced and exported onto its skeleton."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from synthetic_bvh import make_take

from conftest import ROOT, TINY, invoke, play_to_the_end
from gazeiga.anim.placed import place
from gazeiga.formats.bvh_reader import load_bvh
from gazeiga.formats.scene_toml import load_scene

MOCAP = ROOT / "scenes" / "mocap-walk.toml"
TAKE = ROOT / "scenes" / "motions" / "cmu-131_01-walk.bvh"
GENOME = ROOT / "scenes" / "demo-genome.json"


def test_motion_says_what_it_found_in_the_bundled_take():
    out = invoke("motion", TAKE).output
    assert "joints:    31 (Hips, LHipJoint," in out
    assert "frames:    187 at 0.0333333 s (30 fps), 6.20 s" in out
    assert "x0.056444 to metres (CMU's unit" in out and "standing height 1.5" in out
    assert "chest  Chest2 (by name" in out and "head   Head (by name)" in out
    assert "eye_l  none: virtual eyes in Head" in out
    assert "ground path" in out and "box x" in out


def test_motion_shows_the_scenes_window_to_place_targets_along():
    """--duration: the path of the scene's window only (a long take's whole path does not say where he is
    while the scene runs), with where he is each second, as the scene will place him."""
    whole = invoke("motion", TAKE, "--start", "1.0").output
    out = invoke("motion", TAKE, "--start", "1.0", "--duration", "2", "--heading", "90").output
    assert "scene time 0-2.00 s" in out and "scene time 0-5.20 s" in whole
    seconds = [line for line in out.splitlines() if line.startswith("  0s ")]
    assert len(seconds) == 1 and " 1s [" in seconds[0] and " 2s [" in seconds[0] and " 3s [" not in seconds[0]
    end = [line for line in out.splitlines() if "  end [" in line][0].split("end ")[1].split("  heading")[0]
    assert seconds[0].split(" 2s ")[1].startswith(end)        # the window's end is where he is at 2 s
    assert end not in whole


def test_motion_with_a_mapping_and_a_sheet(tmp_path):
    take = make_take("mixamo")
    bvh = tmp_path / "walk.bvh"
    bvh.write_text(take.text)
    sheet = tmp_path / "sheet.png"
    out = invoke("motion", bvh, "--joint", "neck=mixamorig:Spine2", "--joint", "chest=mixamorig:Spine1",
                 "--sheet", sheet).output
    assert "chest  mixamorig:Spine1 (given in the scene)" in out and "eye_l  mixamorig:LeftEye (by name)" in out
    assert "centimetres" in out
    assert re.search(r"framing \(follow camera\): him in view \d+% of frames, \d+% of the frame's height", out), out
    image = np.asarray(Image.open(sheet))
    assert image.shape[1] == 4 * 320 + 3 * 2
    assert (np.abs(image.astype(int) - (30, 90, 250)).sum(axis=2) < 10).sum() > 8     # the head's marks


def test_motion_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT a\n{\n")
    result = invoke("motion", bad, ok=False)
    assert result.exit_code == 1 and result.output.count("\n") == 1 and f"{bad}:3:" in result.output
    take = tmp_path / "t.bvh"
    take.write_text(make_take("smpl").text)
    result = invoke("motion", take, "--joint", "head=nope", ok=False)
    assert result.exit_code == 1 and "head = 'nope' is not a joint" in result.output
    assert invoke("motion", take, "--joint", "head", ok=False).exit_code == 2


def scene_text(motion="walk.bvh", extra_character="", extra=""):
    return (MOCAP.read_text().replace('motion = "motions/cmu-131_01-walk.bvh"', f'motion = "{motion}"')
            .replace("[character]\n", f"[character]\n{extra_character}") + extra)


@pytest.mark.parametrize("key, says", [
    ('start_s = 5.0\n', "character.start_s: "),
    ('height_m = 1.8\n', "height_m: is for the procedural walk"),
    ('joints = { head = "Hed" }\n', "joints: "),
    ('scale = 100.0\n', "scale: "),
])
def test_scene_errors_name_the_scene_file_and_key(tmp_path, key, says):
    shutil.copy(TAKE, tmp_path / "walk.bvh")
    (tmp_path / "s.toml").write_text(scene_text(extra_character=key))
    result = invoke("preview", "--scene", tmp_path / "s.toml", "--genome", GENOME, "--curves", tmp_path / "c.csv",
                    ok=False)
    assert result.exit_code == 1 and says in result.output and result.output.startswith(f"Error: {tmp_path}/s.toml:")
    assert result.output.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml", "walk.bvh"]


def test_a_missing_or_bad_motion_file_is_named(tmp_path):
    (tmp_path / "s.toml").write_text(scene_text())
    result = invoke("preview", "--scene", tmp_path / "s.toml", "--genome", GENOME, "--curves", "-", ok=False)
    assert result.exit_code == 1 and "walk.bvh: cannot read" in result.output
    (tmp_path / "walk.bvh").write_bytes(b"\0\1\2")
    result = invoke("preview", "--scene", tmp_path / "s.toml", "--genome", GENOME, "--curves", "-", ok=False)
    assert "binary file, not a BVH" in result.output


@pytest.mark.gl
def test_preview_writes_stills_and_the_bvh_on_the_takes_skeleton(tmp_path):
    stills, bvh = tmp_path / "frames.png", tmp_path / "hand.bvh"
    out = invoke("preview", "--scene", MOCAP, "--genome", GENOME, "--stills", "1.0,3.0", "-o", stills,
                 "--bvh", bvh, "--size", "160x120").output
    assert "note: the skeleton has no eye joints" in out
    # the framing report: the auto camera keeps him large and every target in view, none under the close-up
    found = re.search(r"framing \(auto camera, close-up bottom-(?:left|right)\): him in view (\d+)% of frames, (\d+)% of "
                      r"the frame's height \(median\); targets in view: sign (\d+)%, car (\d+)%, friend (\d+)%", out)
    assert found, out
    him, size, *targets = (int(v) for v in found.groups())
    assert him == 100 and size >= 33 and min(targets) >= 90, out
    # and the genome shown in its keep phase (2.9 to 4.3 s: 43 frames at 30 fps): the car, his eyes
    kept = re.search(r"keep phase \((\d+) frames at 30 fps\): the gazed target \(car\) in view (\d+)% of them, "
                     r"both his eyes in the close-up (\d+)%", out)
    assert kept and [int(v) for v in kept.groups()] == [43, 100, 100], out
    assert Image.open(stills).size == (2 * 160 + 2, 120)
    exported, original = load_bvh(bvh), load_bvh(TAKE)
    assert exported.header == original.header and len(exported.lines) == len(original.lines)
    head = original.names.index("Head")
    changed = np.any(exported.values != original.values, axis=0)
    assert changed[original.rotation_columns(head)].any()
    allowed = set(original.rotation_columns(head)) | set(original.rotation_columns(original.names.index("Chest2")))
    assert set(np.flatnonzero(changed)) <= allowed
    result = invoke("preview", "--scene", MOCAP, "--genome", GENOME, "--stills", "1.0,30", "-o", stills, ok=False)
    assert result.exit_code == 1 and "--stills 30: outside the clip's 0-" in result.output
    assert invoke("preview", "--scene", MOCAP, "--genome", GENOME, "--stills", "1.0", "-o", tmp_path / "a.mp4",
                  ok=False).exit_code == 2


@pytest.mark.gl
@pytest.mark.slow
def test_a_run_over_the_cmu_take_from_new_to_export(tmp_path):
    """new copies the take beside its scene; a generation is rendered, voted, advanced; the export's BVH
    is the take's own, only its chest and head changed, and says the eyes were not written."""
    folder = tmp_path / "shot"
    (folder / "motions").mkdir(parents=True)
    shutil.copy(MOCAP, folder / "mocap-walk.toml")
    shutil.copy(TAKE, folder / "motions" / TAKE.name)
    run = tmp_path / "run"
    invoke("new", run, "--scene", folder / "mocap-walk.toml", "--seed", 5, "--population", 2, "--silent",
           "--generations", 1, *TINY)
    assert (run / "motions" / TAKE.name).read_bytes() == TAKE.read_bytes()
    shutil.rmtree(folder)                                   # the run needs only its own copy now
    assert place(load_scene(run / "scene.toml")).character.take is not None
    out = play_to_the_end(run, tmp_path)
    assert "note: the skeleton has no eye joints" in out or json.loads((run / "export" / "export.json").read_text())["notes"]
    exported = next((run / "export").glob("best-*.bvh"))
    back, original = load_bvh(exported), load_bvh(TAKE)
    assert back.header == original.header
    changed = set(np.flatnonzero(np.any(back.values != original.values, axis=0)))
    allowed = {c for n in ("Head", "Chest2") for c in original.rotation_columns(original.names.index(n))}
    assert changed <= allowed
    assert Path(next((run / "export").glob("best-*.mp4"))).stat().st_size > 0


def test_new_refuses_a_motion_file_outside_the_scenes_folder(tmp_path):
    (tmp_path / "scenes").mkdir()
    shutil.copy(TAKE, tmp_path / "walk.bvh")
    (tmp_path / "scenes" / "s.toml").write_text(scene_text(motion="../walk.bvh"))
    result = invoke("new", tmp_path / "run", "--scene", tmp_path / "scenes" / "s.toml", "--no-render", ok=False)
    assert result.exit_code == 1 and "must be in the scene's folder or below it" in result.output
    assert not (tmp_path / "run").exists()


def test_the_scenes_digest_covers_the_takes_bytes(tmp_path):
    """A clip's content hash has the scene's digest in it: another take under the same name is another scene."""
    shutil.copy(TAKE, tmp_path / "walk.bvh")
    (tmp_path / "s.toml").write_text(scene_text())
    before = place(load_scene(tmp_path / "s.toml")).digest
    text = TAKE.read_text().splitlines(keepends=True)
    words = text[-1].split()
    text[-1] = " ".join(words[:-1] + ["12.3456" if words[-1] != "12.3456" else "0.0"]) + "\n"   # its last value
    (tmp_path / "walk.bvh").write_text("".join(text))
    assert place(load_scene(tmp_path / "s.toml")).digest != before
