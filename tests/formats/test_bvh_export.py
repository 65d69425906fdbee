"""Export onto the user's skeleton: the take's own BVH, only the gaze joints' rotations rewritten, read
back by an independent parser (PyPI `bvh`) and the tests' own forward kinematics: the head (and eyes,
where the skeleton has them) point at the target."""

from __future__ import annotations

import numpy as np
import pytest
from bvh import Bvh  # PyPI bvh (the test extra): an independent parser that reads the exports back
from synthetic_bvh import euler, make_take, without_rotations

from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.anim.take import FRAME_SLACK
from gazeiga.formats.bvh_reader import parse_bvh
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.registry import BVH_RESULT
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

SCENE = """name = "take"
duration_s = 1.5
[camera]
mode = "follow"
offset = [1.8, 1.6, -1.5]
look_offset = [-2.0, 0.4, 1.0]
[character]
motion = "take.bvh"
start_s = 0.25
position = [1.0, 0.0, -2.0]
heading_deg = 30.0
[[target]]
name = "post"
body = "marker"
size = [0.3, 2.0, 0.3]
offset_min = [-0.5, 0.0, -0.5]
offset_max = [0.5, 2.0, 0.5]
[[target.path]]
t = 0.0
position = [2.5, 0.0, 3.0]
"""


def scene_over(tmp_path, take):
    (tmp_path / "take.bvh").write_bytes(take.text.encode())
    (tmp_path / "scene.toml").write_text(SCENE)
    return place(load_scene(tmp_path / "scene.toml"))


def genome(scene, *, eye=0.0, head=0.0, chest=0.0, height=1.6):
    return genome_from_dict({"target": "post", "offset": [0.0, height, 0.0], "t_start": 0.1, "t_in": 0.5,
                             "t_out": 1.0, "t_end": 1.3, "blend": {"eye": eye, "head": head, "chest": chest},
                             "threshold": {"eye": 0.0, "head": 0.0, "chest": 0.0},
                             "max": {"eye": 45.0, "head": 75.0, "chest": 40.0}}, GenomeSpace.from_scene(scene))


def fk(parsed, joint: str, frame: int) -> np.ndarray:
    """(4, 4) world transform of `joint` at `frame`, by the tests' own forward kinematics over what
    the independent parser read: translation = position channels or OFFSET, rotation = product of the
    rotation channels in their order."""
    chain = []
    j = joint
    while j is not None:
        chain.append(j)
        parent = parsed.joint_parent(j)
        j = None if parent is None else parent.name
    world = np.eye(4)
    for name in reversed(chain):
        channels = parsed.joint_channels(name)
        values = parsed.frame_joint_channels(frame, name, channels)
        offset = np.array(parsed.joint_offset(name), float)
        for c, v in zip(channels, values):
            if c.endswith("position"):
                offset["XYZ".index(c[0])] = v
        order = "".join(c[0] for c in channels if c.endswith("rotation"))
        angles = [v for c, v in zip(channels, values) if c.endswith("rotation")]
        local = np.eye(4)
        local[:3, :3] = euler(np.array(angles, float), order) if order else np.eye(3)
        local[:3, 3] = offset
        world = world @ local
    return world


@pytest.mark.parametrize("convention", ["cmu-3dsmax", "mixamo", "unreal"])
def test_no_gaze_exports_the_input_unchanged(tmp_path, convention):
    take = make_take(convention, newline="\r\n" if convention == "unreal" else "\n")
    scene = scene_over(tmp_path, take)
    text, _ = BVH_RESULT.result(scene, genome(scene), 30)
    assert text == take.text


def test_the_writer_writes_the_gazed_motion_it_is_handed(tmp_path):
    """scene_bvh gazes nothing itself: handed the base motion as the gazed one it writes the file as it
    came, handed the registry's gazed motion it writes the registry's export."""
    from gazeiga.formats.bvh_writer import bvh_motion, scene_bvh

    take = make_take("cmu-3dsmax", turn_deg_s=10.0)
    scene = scene_over(tmp_path, take)
    g = genome(scene, head=1.0)
    base = bvh_motion(scene, 30)
    assert scene_bvh(scene, base, base, 30)[0] == take.text
    gazed = animate(scene, g, 30, base=base).motion
    assert scene_bvh(scene, base, gazed, 30) == BVH_RESULT.result(scene, g, 30)
    assert scene_bvh(scene, base, gazed, 30)[0] != take.text


@pytest.mark.parametrize("convention, eyes", [("cmu-3dsmax", False), ("cmu-daz", True), ("mixamo", True),
                                              ("unreal", False), ("rigify", False)])
def test_the_export_turns_only_the_gaze_joints_and_the_head_looks_at_the_target(tmp_path, convention, eyes):
    take = make_take(convention, side_lying=convention == "unreal", mixed_orders=convention == "mixamo",
                     turn_deg_s=10.0)
    scene = scene_over(tmp_path, take)
    g = genome(scene, head=1.0, eye=1.0 if eyes else 0.0)
    text, notes = BVH_RESULT.result(scene, g, 30)
    assert bool(notes) == (not eyes)
    source = scene.motion_source
    parsed, original = Bvh(text), Bvh(take.text)
    assert parsed.nframes == original.nframes and text.split("MOTION")[0] == take.text.split("MOTION")[0]
    rig, names = source.rig, source.skeleton.names
    turned = {names[rig.index(r)] for r in ("chest", "head", "eye_l", "eye_r") if rig.index(r) < len(take.names)}
    window = set(source.frames_of(source.native_times(scene.duration_s)))
    ours, theirs = np.array(parsed.frames, float), np.array(original.frames, float)
    changed = set()
    for name in take.names:
        start = parsed.get_joint_channels_index(name)
        cols = slice(start, start + len(parsed.joint_channels(name)))
        frames = set(np.flatnonzero(np.any(ours[:, cols] != theirs[:, cols], axis=1)))
        if frames:
            changed.add(name)
            assert name in turned and frames <= window, name
    assert changed == {names[rig.index("head")]} | ({names[rig.index("eye_l")], names[rig.index("eye_r")]} if eyes else set())
    # during the keep phase the face points at the target (world -> the file's frame: the placement)
    to_file = np.linalg.inv(source.placement)
    keep = [k for k in sorted(window) if 0.55 <= (k - take_first(source)) * source.take.frame_time_s - 0.25 <= 0.95]
    assert len(keep) > 20
    target = scene.targets[0].gaze_point(np.zeros(1), g.shifts[0].offset)[0]
    target_file = (to_file[:3, :3] @ target + to_file[:3, 3]) / source.scale
    looks = ["head"] + (["eye_l", "eye_r"] if eyes else [])
    for k in keep[::5]:
        for role in looks:
            joint = fk(parsed, names[rig.index(role)], k)
            face = joint[:3, :3] @ take.head_forward
            to_target = target_file - joint[:3, 3]
            angle = np.degrees(np.arccos(np.clip(face @ to_target / np.linalg.norm(to_target), -1.0, 1.0)))
            assert angle < 2.0, (role, k, angle)


def test_a_chest_without_rotation_channels_still_leaves_the_head_on_the_target(tmp_path):
    """A rig whose chest has CHANNELS 0: its turn cannot be written, so the head is written to look where
    it did in the render (it missed the target by the chest's turn, 19-22 degrees, before), and a note
    says so."""
    take = make_take("cmu-3dsmax", turn_deg_s=10.0)
    (tmp_path / "take.bvh").write_text(without_rotations(take.text, "Chest2"))
    (tmp_path / "scene.toml").write_text(SCENE)
    scene = place(load_scene(tmp_path / "scene.toml"))
    g = genome(scene, head=1.0, chest=0.8)
    text, notes = BVH_RESULT.result(scene, g, 30)
    assert any("Chest2" in n for n in notes)
    source, parsed = scene.motion_source, Bvh(text)
    to_file = np.linalg.inv(source.placement)
    target = scene.targets[0].gaze_point(np.zeros(1), g.shifts[0].offset)[0]
    target = (to_file[:3, :3] @ target + to_file[:3, 3]) / source.scale
    times = source.native_times(scene.duration_s)
    keep = [int(k) for t, k in zip(times, source.frames_of(times)) if 0.55 <= t <= 0.95]
    for k in keep[::5]:
        head = fk(parsed, "Head", k)
        to_target = target - head[:3, 3]
        cosine = head[:3, :3] @ take.head_forward @ to_target / np.linalg.norm(to_target)
        assert np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))) < 2.0, k


def take_first(source):
    return source.take.first_frame


def test_the_gaze_is_layered_on_the_take(tmp_path):
    """The take's own motion stays: every joint but the turned ones keeps its local rotation, the turn is
    a yaw and a pitch in the joint's look frame (no roll), the arms follow the turned chest."""
    take = make_take("cmu-motionbuilder", turn_deg_s=10.0)
    scene = scene_over(tmp_path, take)
    result = animate(scene, genome(scene, head=0.7, chest=0.8), 30)
    base, gazed, rig = result.base, result.motion, result.motion.gaze_rig
    turned = [rig.index("chest"), rig.index("head")]
    others = [j for j in range(base.skeleton.n_joints) if j not in turned]
    np.testing.assert_array_equal(gazed.local[:, others], base.local[:, others])
    for j in turned:
        turn = rig.look[j].T @ np.swapaxes(base.local[:, j], 1, 2) @ gazed.local[:, j] @ rig.look[j]
        np.testing.assert_allclose(turn[:, 1, 0], 0.0, atol=1e-9)          # no roll about his forward
    assert np.abs(result.angles_deg[:, :2]).max() > 5.0
    wrist = base.skeleton.index("LeftHand")
    moved = np.linalg.norm(gazed.world()[:, wrist, :3, 3] - base.world()[:, wrist, :3, 3], axis=1)
    assert moved.max() > 0.02 and moved[result.weight == 0].max() == 0.0


def test_a_target_passing_behind_him_does_not_flip_the_turn(tmp_path):
    take = make_take("smpl", n_frames=400)
    (tmp_path / "take.bvh").write_bytes(take.text.encode())
    behind = SCENE.replace('position = [2.5, 0.0, 3.0]', 'position = [-3.0, 0.0, -8.0]\n[[target.path]]\nt = 1.5\n'
                           'position = [3.0, 0.0, -8.0]').replace('heading_deg = 30.0', 'heading_deg = 0.0')
    (tmp_path / "scene.toml").write_text(behind.replace("position = [1.0, 0.0, -2.0]", "position = [0.0, 0.0, 0.0]"))
    scene = place(load_scene(tmp_path / "scene.toml"))
    result = animate(scene, genome(scene, head=1.0), 60)
    yaw = result.angles_deg[:, 1, 0]
    assert np.abs(np.diff(yaw)).max() < 10.0           # no jump from +75 to -75 degrees
    assert np.abs(yaw).max() > 60.0


def test_base_motion_samples_the_window_of_the_take(tmp_path):
    take = make_take("smpl")
    scene = scene_over(tmp_path, take)
    source = scene.motion_source
    native = scene.sample(source.native_times(scene.duration_s))
    frames = source.frames_of(native.times)
    bvh = parse_bvh(take.text)
    # the take's first frame in the window: a written frame time is rounded (0.0083333 for 120 fps), so
    # a frame within FRAME_SLACK of the window's start is its first, not one frame late
    first = int(np.ceil(0.25 / bvh.frame_time_s - FRAME_SLACK))
    assert frames[0] == first and frames[-1] == int(np.floor((0.25 + 1.5) / bvh.frame_time_s + FRAME_SLACK))
    np.testing.assert_array_equal(np.diff(frames), 1)
    head = bvh.names.index("head")
    np.testing.assert_allclose(native.local[:, head], euler(bvh.values[frames][:, bvh.rotation_columns(head)],
                                                            bvh.rotation_order(head)), atol=1e-12)


@pytest.mark.parametrize("convention", ["mixamo", "cmu-asf"])
def test_the_gas_batched_angles_equal_animate_on_a_take(tmp_path, convention):
    """The raters and the assisted engine measure many genomes at once (gaze_angles): on a take, with
    real or virtual eyes, the same angles as the controller itself."""
    from gazeiga.anim.gaze import gaze_angles

    scene = scene_over(tmp_path, make_take(convention, turn_deg_s=10.0))
    genomes = [genome(scene, head=0.6, chest=0.4, eye=1.0), genome(scene, head=1.0)]
    batch = gaze_angles(scene, genomes, 20)
    for k, g in enumerate(genomes):
        np.testing.assert_allclose(batch[k], animate(scene, g, 20).angles_deg, atol=1e-9)
    assert np.abs(batch[0, :, 2:]).max() > 1.0       # the eyes turned too
