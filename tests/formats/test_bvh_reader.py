"""The BVH reader: every odd case real files have, and one-line errors (file:line) for bad ones."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from synthetic_bvh import euler, make_take, rot

from gazeiga.anim import geometry
from gazeiga.anim.motion import forward_kinematics
from gazeiga.errors import MotionError
from gazeiga.formats.bvh_reader import load_bvh, parse_bvh, take_of

ROOT = Path(__file__).resolve().parents[2]
CMU = ROOT / "scenes" / "motions" / "cmu-131_01-walk.bvh"

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 10 20 30 40 50 60
4 5 6 0 0 0 0 0 0
"""


def world_positions(bvh):
    take = take_of(bvh)
    n = take.n_frames
    return forward_kinematics(take.skeleton, np.broadcast_to(np.eye(4), (n, 4, 4)), take.rotations,
                              take.translations)[..., :3, 3]


def test_channels_follow_each_joints_own_order():
    take = take_of(parse_bvh(SMALL))
    np.testing.assert_allclose(take.rotations[0, 0], rot("Z", 10) @ rot("X", 20) @ rot("Y", 30), atol=1e-12)
    np.testing.assert_allclose(take.rotations[0, 1], rot("X", 40) @ rot("Y", 50) @ rot("Z", 60), atol=1e-12)
    np.testing.assert_allclose(take.translations[:, 0], [[1, 2, 3], [4, 5, 6]])   # root: its channels
    np.testing.assert_allclose(take.translations[:, 1], [[0, 10, 0], [0, 10, 0]])  # others: their OFFSET
    np.testing.assert_allclose(take.skeleton.ends[1], [0, 5, 0])


@pytest.mark.parametrize("order", ["ZXY", "ZYX", "XYZ", "XZY", "YXZ", "YZX"])
def test_euler_angles_invert_the_channel_product(order):
    rng = np.random.default_rng(3)
    angles = rng.uniform(-170, 170, (200, 3))
    angles[:, 1] = rng.uniform(-88, 88, 200)
    R = euler(angles, order)                    # the tests' own product of axis rotations
    back = geometry.euler_angles(R, order)
    np.testing.assert_allclose(euler(back, order), R, atol=1e-10)
    np.testing.assert_allclose(geometry.euler_angles(R, order, near_deg=angles + 360), angles + 360, atol=1e-9)


def test_the_odd_cases_of_real_files_read_as_the_plain_file():
    """Mixed rotation orders, position channels on every joint (the OFFSET then is not the translation),
    no indentation, CRLF, a rest pose lying on its side, z up: the same body in the same places."""
    plain = make_take("mixamo", positions_everywhere=False)
    odd = make_take("mixamo", positions_everywhere=True, mixed_orders=True, indent="", newline="\r\n")
    a, b = parse_bvh(plain.text), parse_bvh(odd.text)
    assert len(set(b.rotation_order(j) for j in range(len(b.names)))) == 6
    assert all(len(c) == 6 for c in b.channels) and "\t" not in odd.text
    np.testing.assert_allclose(world_positions(b), world_positions(a), atol=1e-4)


def test_tokens_may_be_split_across_lines_any_way():
    squashed = re.sub(r"\s+", " ", SMALL.split("MOTION")[0]) + "MOTION\n" + SMALL.split("MOTION\n")[1]
    spread = SMALL.replace("CHANNELS 3 Xrotation", "CHANNELS\n3\nXrotation")
    for text in (squashed, spread):
        np.testing.assert_allclose(world_positions(parse_bvh(text)), world_positions(parse_bvh(SMALL)))


def test_zero_length_joints_and_end_sites_of_a_real_cmu_take():
    bvh = load_bvh(CMU)
    assert len(bvh.names) == 31 and bvh.names[:2] == ("Hips", "LHipJoint")
    assert np.allclose(bvh.offsets[bvh.names.index("LHipJoint")], 0)      # zero-length joints
    assert np.linalg.norm(bvh.ends[bvh.names.index("Head")]) > 0            # End Sites kept
    assert len(bvh.values) == 187 and abs(bvh.frame_time_s - 1 / 30) < 1e-6


def test_a_frame_zero_reference_pose_is_skipped():
    """CMU's MotionBuilder-friendly release starts with a T-pose in whole degrees."""
    with_pose = take_of(parse_bvh(make_take("cmu-motionbuilder").text))
    without = take_of(parse_bvh(make_take("cmu-motionbuilder", reference_frame=False).text))
    assert with_pose.first_frame == 1 and without.first_frame == 0
    assert with_pose.duration_s == pytest.approx(without.duration_s)
    np.testing.assert_allclose(with_pose.at([0.5])[0], without.at([0.5])[0], atol=1e-5)


def test_resampling_slerps_between_frames():
    take = take_of(parse_bvh(make_take("smpl", fps=120.0).text))
    dt = take.frame_time_s                       # as the file writes it (0.0083333)
    rotations, _ = take.at([10.5 * dt])
    a, b = take.rotations[10], take.rotations[11]
    # halfway: the same angle from both neighbours, about the axis between them

    def angle(x, y):
        return np.degrees(np.arccos(np.clip((np.einsum("jik,jik->j", x, y) - 1) / 2, -1, 1)))
    np.testing.assert_allclose(angle(a, rotations[0]), angle(rotations[0], b), atol=1e-6)
    np.testing.assert_array_equal(take.at([10 * dt])[0][0], a)              # on a frame: that frame exactly


# --------------------------------------------------------------------------------------------- bad input

def _fails(tmp_path, content, *match, name="bad.bvh"):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(MotionError) as e:
        take_of(load_bvh(path))
    message = str(e.value)
    assert "\n" not in message and message.startswith(f"{path}:")
    for m in match:
        assert m in message, message
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]     # nothing left behind
    return message


@pytest.mark.parametrize("content, says", [
    (b"\x89PNG\r\n\x1a\n\0\0\0", ["binary file, not a BVH"]),
    ("", [":1:", "empty"]),
    ("\n\n  \n", ["empty"]),
    ("hello world", [":1:", "starts with HIERARCHY"]),
    (SMALL.split("JOINT")[0], ["cut short"]),
    (SMALL.replace("4 5 6 0 0 0 0 0 0", "4 5 6 0 0 0 0 0"), [":20:", "frame 2 has 8 values", "need 9"]),
    (SMALL.replace("4 5 6 0 0 0 0 0 0", "4 5 6 0 nan 0 0 0 0"), [":20:", "not finite"]),
    (SMALL.replace("4 5 6 0 0 0 0 0 0", "4 5 6 0 inf 0 0 0 0"), [":20:", "not finite"]),
    (SMALL.replace("4 5 6 0 0 0 0 0 0", "4 5 6 0 x 0 0 0 0"), [":20:", "'x' is not a number"]),
    (SMALL.replace("Frames: 2", "Frames: 0"), [":17:", "at least 1"]),
    (SMALL.replace("Frames: 2", "Frames: 3"), ["says Frames: 3", "2 frame lines"]),
    (SMALL.replace("Frame Time: 0.5", "Frame Time: 0"), ["Frame Time 0"]),
    (SMALL.replace("OFFSET 0 10 0", "OFFSET 0 ten 0"), [":8:", "'ten' is not a number"]),
    (SMALL.replace("Xrotation Yrotation Zrotation", "Xrotation Yrotation Wrotation"), [":9:", "Wrotation"]),
    (SMALL.replace("JOINT Spine", "JOINT Hips"), ["used twice"]),
])
def test_bad_bvh_files_are_one_line_errors(tmp_path, content, says):
    _fails(tmp_path, content, *says)


def test_deep_nesting_is_an_error_not_a_crash(tmp_path):
    depth = 100_000
    text = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\n" + "JOINT j{i}\n{\nOFFSET 0 0 0\nCHANNELS 0\n" * 5
    text = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\n" + "".join(
        f"JOINT j{i}\n{{\nOFFSET 0 0 0\nCHANNELS 0\n" for i in range(depth)) + "}\n" * (depth + 1)
    _fails(tmp_path, text, "more than 1000 joints")


def test_a_200_mb_file_is_refused_without_being_read(tmp_path):
    path = tmp_path / "huge.bvh"
    with open(path, "wb") as f:
        f.truncate(200 << 20)        # sparse: nothing is written, the size is what is checked
    with pytest.raises(MotionError, match="too large"):
        load_bvh(path)
