"""A VRM's look-at range maps (`gazeiga.anim.lookat`): eq. 1's eye angle is the look, and the eye bones
turn by what the file's maps give for it, per direction and eye (VRM 1.0 `VRMC_vrm.lookAt.rangeMap*`,
VRM 0.x `VRM.firstPerson.lookAt*` curves). Issue 34: a 30 deg look turned three VRMs' eye bones 30 deg
where their files give 3.3 deg (8.7-17 on the third): the irises left the eye opening. Measured on the GLB
export, read back here by this file's own quaternion arithmetic."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from synthetic_gltf import gaze_clip, write_glb

from gazeiga.anim.gaze import animate
from gazeiga.anim.lookat import EyeRanges, RangeMap
from gazeiga.anim.placed import place
from gazeiga.cli import cli
from gazeiga.errors import MotionError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.gltf_reader import load_gltf
from gazeiga.formats.gltf_writer import ANIMATION_NAME
from gazeiga.formats.registry import GLB_RESULT
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

LEFT_EYE, RIGHT_EYE, HEAD = 9, 10, 4         # the synthetic character's nodes with eye_bones=True
EYES_ONLY = {"target": "sign", "offset": [0.0, 1.6, 0.0], "t_start": 0.3, "t_in": 1.0, "t_out": 2.2, "t_end": 2.8,
             "blend": {"eye": 1.0, "head": 0.0, "chest": 0.0}, "threshold": {"eye": 0.0, "head": 30.0, "chest": 20.0},
             "max": {"eye": 35.0, "head": 75.0, "chest": 30.0}}
# (inner, outer, down, up) as (input max, output) deg: each direction its own, so a swap shows
MAPS = ((60.0, 6.0), (90.0, 12.0), (90.0, 5.0), (45.0, 9.0))


def vrm_extension(version: str) -> dict:
    if version == "1":
        names = ("rangeMapHorizontalInner", "rangeMapHorizontalOuter", "rangeMapVerticalDown", "rangeMapVerticalUp")
        bones = {"head": {"node": HEAD}, "leftEye": {"node": LEFT_EYE}, "rightEye": {"node": RIGHT_EYE}}
        look = {"type": "bone", **{n: {"inputMaxValue": a, "outputScale": b} for n, (a, b) in zip(names, MAPS)}}
        return {"VRMC_vrm": {"specVersion": "1.0", "humanoid": {"humanBones": bones}, "lookAt": look}}
    names = ("lookAtHorizontalInner", "lookAtHorizontalOuter", "lookAtVerticalDown", "lookAtVerticalUp")
    bones = [{"bone": "head", "node": HEAD}, {"bone": "leftEye", "node": LEFT_EYE}, {"bone": "rightEye", "node": RIGHT_EYE}]
    look = {"lookAtTypeName": "Bone", **{n: {"curve": [0, 0, 0, 1, 1, 1, 1, 0], "xRange": a, "yRange": b}
                                          for n, (a, b) in zip(names, MAPS)}}
    return {"VRM": {"humanoid": {"humanBones": bones}, "firstPerson": look}}


def mapped(angle_deg: float, m: tuple) -> float:
    """The spec's bone angle for a look: min(|look|, input max) / input max x output."""
    return min(abs(angle_deg), m[0]) / m[0] * m[1]


def test_range_maps_per_direction_and_eye():
    maps = EyeRanges(*(RangeMap(a, b) for a, b in MAPS), source="VRM 1.0")
    yaw, pitch = maps.bone_angles(np.array([30.0, -30.0, 120.0]), np.array([20.0, -20.0, 0.0]), left_eye=True)
    np.testing.assert_allclose(yaw, [12 * 30 / 90, -6 * 30 / 60, 12.0])      # his left: the left eye's outer
    np.testing.assert_allclose(pitch, [9 * 20 / 45, -5 * 20 / 90, 0.0])
    yaw, _ = maps.bone_angles(np.array([30.0, -30.0]), np.array([0.0, 0.0]), left_eye=False)
    np.testing.assert_allclose(yaw, [6 * 30 / 60, -12 * 30 / 90])             # his left: the right eye's inner
    ease = RangeMap(90.0, 10.0, ((0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 0.0, 0.0)))  # a VRM 0.x curve, flat at both ends
    np.testing.assert_allclose(ease(np.array([0.0, 22.5, 45.0, 90.0, 180.0])), [0.0, 1.5625, 5.0, 10.0, 10.0])


def gaze_keys(raw: bytes) -> tuple:
    """(key times, {node: (K, 4) (x, y, z, w) rotations}) of the export's gaze clip, read by the tests' reader."""
    _, _, keys, channels = gaze_clip(raw, ANIMATION_NAME)
    return keys, {node: out for (node, path), out in channels.items() if path == "rotation"}


@pytest.mark.parametrize("version", ["0", "1"])
def test_the_exported_eye_bones_turn_as_the_files_range_maps_say(tmp_path, version):
    from test_facing import SCENE, TARGET

    write_glb(tmp_path / "r.glb", eye_bones=True, turned=version == "0", extra={"extensions": vrm_extension(version)})
    (tmp_path / "s.toml").write_text(SCENE.format(keys="", x=TARGET[0], z=TARGET[2]))
    scene = place(load_scene(tmp_path / "s.toml"))
    genome = genome_from_dict(EYES_ONLY, GenomeSpace.from_scene(scene))
    look = animate(scene, genome, 10).angles_deg                   # eq. 1's angles: chest, head, eye_l, eye_r
    raw, _ = GLB_RESULT.result(scene, genome, 10)
    keys, rotations = gaze_keys(raw)
    keep = (keys >= 1.2) & (keys <= 2.0)
    facing_z, his_left_x = (-1.0, -1.0) if version == "0" else (1.0, 1.0)     # VRM 0.x faces -z, his left -x
    for c, node, left_eye in ((2, LEFT_EYE, True), (3, RIGHT_EYE, False)):
        yaw, pitch = look[keep, c, 0], look[keep, c, 1]
        assert np.all(yaw > 20.0)                                   # the look: to his left (the clip turns his head)
        inner, outer, down, up = MAPS
        want_yaw = np.array([mapped(a, outer if left_eye else inner) for a in yaw])
        want_pitch = np.array([mapped(a, up) if a > 0 else -mapped(a, down) for a in pitch])
        x, y, z, w = rotations[node][keep].T.astype(float)          # the rest rotation is the identity
        turned = 2.0 * np.degrees(np.arccos(np.clip(np.abs(w), 0.0, 1.0)))
        want = np.degrees(np.arccos(np.cos(np.radians(want_yaw)) * np.cos(np.radians(want_pitch))))
        assert np.abs(turned - want).max() < 2.0, (turned, want)   # before: 35 deg, the look itself
        sideways = 2.0 * (x * z + y * w) * facing_z                # x of the bone's forward (0, 0, facing_z)
        assert np.all(sideways * his_left_x > 0.0)                  # towards his left


def test_gazeiga_reads_the_range_maps_and_refuses_a_broken_one(tmp_path):
    write_glb(tmp_path / "a.vrm", eye_bones=True, extra={"extensions": vrm_extension("1")})
    kind, maps = load_gltf(tmp_path / "a.vrm").look_at
    assert kind == "bone" and (maps.inner.input_max_deg, maps.outer.output_deg) == (60.0, 12.0)
    ext = vrm_extension("0")
    ext["VRM"]["firstPerson"]["lookAtVerticalUp"] = {"xRange": 0, "yRange": 10}
    write_glb(tmp_path / "b.vrm", eye_bones=True, turned=True, extra={"extensions": ext})
    with pytest.raises(MotionError, match=r"b.vrm: VRM.firstPerson.lookAtVerticalUp: xRange must be a positive"):
        load_gltf(tmp_path / "b.vrm")
    ext["VRM"]["firstPerson"] = {"lookAtTypeName": "BlendShape"}
    write_glb(tmp_path / "c.vrm", eye_bones=True, turned=True, extra={"extensions": ext})
    kind, maps = load_gltf(tmp_path / "c.vrm").look_at
    assert kind == "expression" and maps.outer.output_deg == 1.0          # a weight, 1 unless given


def test_gazeiga_character_says_how_the_eyes_look(tmp_path):
    write_glb(tmp_path / "a.vrm", eye_bones=True, extra={"extensions": vrm_extension("1")})
    out = CliRunner().invoke(cli, ["character", str(tmp_path / "a.vrm")])
    assert out.exit_code == 0, out.output
    assert ("eyes:      bones; the bones turn by its VRM 1.0 look-at range maps: inner 60->6 deg, outer 90->12 deg, "
            "down 90->5 deg, up 45->9 deg") in out.output, out.output
