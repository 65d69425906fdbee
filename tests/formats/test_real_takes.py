"""Acceptance on real takes the motion code was not written against (tests/data/takes/README.md): a scene
over each, the export read back by an independent parser (PyPI `bvh`) and the test's own forward
kinematics: every value the gaze does not turn is the input's, character for character, every frame
outside the scene's window is the input's line, and in the keep phase the face (the head's rest-pose
+z, CMU's zero pose facing +z) points at the target."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bvh import Bvh  # PyPI bvh (the test extra): an independent parser that reads the exports back
from synthetic_bvh import euler

from gazeiga.anim.placed import place
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.registry import BVH_RESULT
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

TAKES = Path(__file__).parent.parent / "data" / "takes"
# take -> (chest, head, eyes or (), start_s, heading_deg)
CASES = {"cmu-mb-01_01.bvh": ("Spine1", "Head", (), 0.3, 90.0),
         "cmu-max-131_02-metres.bvh": ("Chest2", "Head", (), 0.2, -60.0),
         "cmu-daz-like-01_01.bvh": ("chest", "head", ("leftEye", "rightEye"), 0.3, 30.0)}
SCENE = """name = "real"
duration_s = 2.0
[camera]
mode = "follow"
offset = [1.8, 1.6, -1.5]
look_offset = [-2.0, 0.4, 1.0]
[character]
motion = "{motion}"
start_s = {start}
position = [1.0, 0.0, -2.0]
heading_deg = {heading}
[[target]]
name = "post"
body = "marker"
size = [0.3, 2.0, 0.3]
offset_min = [-0.5, 0.0, -0.5]
offset_max = [0.5, 2.0, 0.5]
[[target.path]]
t = 0.0
position = [{x}, 0.0, {z}]
"""
FACE = np.array([0.0, 0.0, 1.0])


def fk(parsed, joint: str, frame: int) -> np.ndarray:
    """(4, 4) world transform of `joint` at `frame` from what the independent parser read."""
    parent = parsed.joint_parent(joint)
    channels = parsed.joint_channels(joint)
    values = [float(v) for v in parsed.frame_joint_channels(frame, joint, channels)]
    local = np.eye(4)
    local[:3, 3] = parsed.joint_offset(joint)
    for c, v in zip(channels, values):
        if c.endswith("position"):
            local["XYZ".index(c[0]), 3] = v
    local[:3, :3] = euler(np.array([v for c, v in zip(channels, values) if c.endswith("rotation")]),
                          "".join(c[0] for c in channels if c.endswith("rotation")))
    return local if parent is None else fk(parsed, parent.name, frame) @ local


@pytest.mark.parametrize("take", sorted(CASES))
def test_a_real_take_exports_its_own_values_and_the_face_turns_to_the_target(tmp_path, take):
    chest, head, eyes, start, heading = CASES[take]
    (tmp_path / take).write_bytes((TAKES / take).read_bytes())
    a = np.radians(heading + 50.0)             # ahead, on his left, 3 m away
    (tmp_path / "scene.toml").write_text(SCENE.format(motion=take, start=start, heading=heading,
                                                      x=1.0 + 3 * np.sin(a), z=-2.0 + 3 * np.cos(a)))
    scene = place(load_scene(tmp_path / "scene.toml"))
    g = genome_from_dict({"target": "post", "offset": [0.0, 1.5, 0.0], "t_start": 0.2, "t_in": 0.7, "t_out": 1.5,
                          "t_end": 1.8, "blend": {"eye": 1.0, "head": 1.0, "chest": 0.4},
                          "threshold": {"eye": 0.0, "head": 0.0, "chest": 0.0},
                          "max": {"eye": 45.0, "head": 75.0, "chest": 40.0}}, GenomeSpace.from_scene(scene))
    text, _ = BVH_RESULT.result(scene, g, 30)
    original = (TAKES / take).read_bytes().decode()
    assert text.split("MOTION")[0] == original.split("MOTION")[0]
    ours, theirs = Bvh(text), Bvh(original)
    assert ours.nframes == theirs.nframes and ours.frame_time == theirs.frame_time
    source = scene.motion_source
    window = set(int(k) for k in source.frames_of(source.native_times(scene.duration_s)))
    turned = set()
    for name in [chest, head, *eyes]:
        first = ours.get_joint_channels_index(name)
        turned |= {first + k for k, c in enumerate(ours.joint_channels(name)) if c.endswith("rotation")}
    for k in range(theirs.nframes):
        same = [c for c in range(len(theirs.frames[k])) if c not in turned]
        assert [ours.frames[k][c] for c in same] == [theirs.frames[k][c] for c in same], k
    lines, before = text.split("MOTION")[1].splitlines(True)[3:], original.split("MOTION")[1].splitlines(True)[3:]
    assert all(lines[k] == before[k] for k in range(len(before)) if k not in window)
    assert sum(lines[k] != before[k] for k in window) > 30          # the gaze did turn him
    to_file = np.linalg.inv(source.placement)
    target = scene.targets[0].gaze_point(np.zeros(1), g.shifts[0].offset)[0]
    target = (to_file[:3, :3] @ target + to_file[:3, 3]) / source.scale
    times = source.native_times(scene.duration_s)
    keep = [int(k) for t, k in zip(times, source.frames_of(times)) if 0.75 <= t <= 1.45]
    angles = {}
    for name in [head, *eyes]:
        for k in keep[::4]:
            joint = fk(ours, name, k)
            to_target = target - joint[:3, 3]
            cosine = joint[:3, :3] @ FACE @ to_target / np.linalg.norm(to_target)
            angles[name, k] = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    assert max(angles.values()) < 2.0, angles
