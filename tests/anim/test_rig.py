"""Skeleton semantics: the gaze joints of every common convention, its units and axes, found from the
animated take; a structural fallback; errors that list the skeleton's joints."""

from __future__ import annotations

import re

import numpy as np
import pytest
from synthetic_bvh import CONVENTIONS, make_take

from gazeiga.anim import geometry
from gazeiga.anim.rig import motion_face, straight_travel, words
from gazeiga.anim.take import place_take
from gazeiga.errors import MotionError
from gazeiga.formats.bvh_reader import parse_bvh, take_of


def placed(text, **kwargs):
    return place_take(take_of(parse_bvh(text)), duration_s=kwargs.pop("duration_s", 1.5), **kwargs)


def mapping(source):
    rig, names = source.rig, source.skeleton.names
    eyes = None if rig.virtual_eyes else (names[rig.index("eye_l")], names[rig.index("eye_r")])
    return names[rig.index("chest")], names[rig.index("neck")], names[rig.index("head")], eyes


def face_direction(source, take, times):
    """(T, 3) where the face points, from the head's own frame and the generator's truth."""
    world = source.sample(times).world()
    return world[:, source.rig.index("head"), :3, :3] @ take.head_forward


@pytest.mark.parametrize("convention", sorted(CONVENTIONS))
def test_each_convention_maps_its_gaze_joints_by_name(convention):
    take = make_take(convention)
    source = placed(take.text)
    assert mapping(source) == take.expect
    assert source.rig.virtual_eyes == (take.expect[3] is None)


@pytest.mark.parametrize("convention", sorted(CONVENTIONS))
def test_axes_come_from_the_motion_even_when_the_rest_pose_lies_on_its_side(convention):
    """A rest pose on its side, z up, every joint in another rotation order: the same mapping, he stands
    up (+y), and the rig's forward of the head is where his face points (within a degree)."""
    take = make_take(convention, side_lying=True, up="z", mixed_orders=True)
    source = placed(take.text)
    assert mapping(source) == take.expect
    times = np.linspace(0.0, 1.5, 7)
    motion = source.sample(times)
    world = motion.world()
    head = source.rig.look_frames(world, "head")
    face = face_direction(source, take, times)
    angle = np.degrees(np.arccos(np.clip(np.sum(head[:, :3, 2] * face, axis=1), -1, 1)))
    assert angle.max() < 1.0
    up = head[:, :3, 1]
    assert np.all(up[:, 1] > 0.98)                        # his head's up is the scene's up
    assert world[:, :, 1, 3].min() > -0.02                # on the ground, not under it
    assert abs(head[0, 2, 2] - 1.0) < 0.02                # heading_deg 0: he faces +z at the start


@pytest.mark.parametrize("convention", ["cmu-motionbuilder", "mixamo", "unreal"])
def test_the_heads_forward_is_the_face_even_when_he_keeps_looking_aside(convention):
    """An actor who holds his head turned 20 degrees aside and 15 down the whole take (CMU 131_02 looks
    down ~45 degrees for most of it): the head's look axis is still where his face points, not the
    body's average forward seen from the head (that bias would aim the face 25 degrees off the target,
    and the render, which draws the face on the look axis, would not show it). With eye joints (Mixamo)
    the body's left is not taken from the eyes either: they turn with the head."""
    take = make_take(convention, head_turn_deg=(20.0, 15.0), side_lying=convention == "unreal", mixed_orders=True)
    source = placed(take.text)
    times = np.linspace(0.0, 1.5, 7)
    head = source.rig.look_frames(source.sample(times).world(), "head")
    face = face_direction(source, take, times)
    angle = np.degrees(np.arccos(np.clip(np.sum(head[:, :3, 2] * face, axis=1), -1, 1)))
    assert angle.max() < 2.0, angle


@pytest.mark.parametrize("unit, name", [(1.0, "metres"), (100.0, "centimetres"), (1 / 0.0254, "inches"),
                                        (1 / 0.056444, "CMU")])
def test_units_from_his_standing_height(unit, name):
    source = placed(make_take("smpl", unit=unit).text)
    assert source.scale_how.startswith(name)
    assert 1.4 <= source.height_m <= 2.1
    assert source.height_m == pytest.approx(placed(make_take("smpl", unit=1.0).text).height_m, rel=1e-6)


def test_a_take_that_bends_over_for_half_its_length_still_stands_up_straight():
    """The mean hips-to-head direction of a take that bends over tilts; the file's axis nearest it is up,
    and his height is his standing height, not his bent one."""
    straight, bent = (placed(make_take("cmu-3dsmax", up="z", n_frames=480, bend_over=b).text, duration_s=3.0)
                      for b in (False, True))
    np.testing.assert_allclose(bent.up_file, [0.0, 0.0, 1.0], atol=1e-12)
    assert bent.height_m == pytest.approx(straight.height_m, rel=0.02)
    head = bent.rig.look_frames(bent.sample(np.array([0.1])).world(), "head")
    assert head[0, 1, 1] > 0.98                           # upright where he stands


def test_a_scale_that_makes_him_too_small_or_too_large_is_refused():
    text = make_take("smpl").text
    assert placed(text, scale=1.1).height_m == pytest.approx(1.1 * placed(text).height_m)
    for scale in (0.01, 100.0):
        with pytest.raises(MotionError, match=r"^scale = .* makes him .* m tall.*about (0\.99|1\.0)"):
            placed(text, scale=scale)


def test_without_telling_names_the_structure_decides():
    """Names that say nothing (but left/right): the chest hangs both shoulders, the head ends the chain."""
    take = make_take("rigify")
    anonymous = take.text
    stems = sorted({re.sub(r"\.(L|R)$", "", n) for n in take.names}, key=len, reverse=True)
    for name in sorted(take.names, key=len, reverse=True):
        stem = re.sub(r"\.(L|R)$", "", name)
        anonymous = re.sub(rf"(?<![\w.-]){re.escape(name)}(?![\w.])", f"bone{stems.index(stem):02d}{name[len(stem):]}",
                           anonymous)
    assert "spine" not in anonymous and "DEF" not in anonymous
    rig = placed(anonymous).rig
    assert rig.how["chest"].startswith("by structure") and rig.how["head"].startswith("by structure")
    names = take.names            # the same joints as Rigify's own names give (the order is the file's)
    assert (names[rig.index("chest")], names[rig.index("neck")], names[rig.index("head")]) == take.expect[:3]


def test_a_mapping_given_in_the_scene_wins_and_is_checked():
    take = make_take("mixamo")
    source = placed(take.text, joints={"head": "mixamorig:Neck", "chest": "mixamorig:Spine1"})
    assert mapping(source)[:3:2] == ("mixamorig:Spine1", "mixamorig:Neck")
    assert source.rig.how["head"] == "given in the scene"
    with pytest.raises(MotionError, match=r"head = 'Noggin' is not a joint of this skeleton; its joints are "
                                          r"mixamorig:Hips, "):
        placed(take.text, joints={"head": "Noggin"})
    with pytest.raises(MotionError, match="given for two roles"):
        placed(take.text, joints={"head": "mixamorig:Head", "neck": "mixamorig:Head"})
    with pytest.raises(MotionError, match="unknown role 'nose'"):
        placed(take.text, joints={"nose": "mixamorig:Head"})


def test_a_skeleton_that_cannot_be_decided_lists_its_joints():
    text = """HIERARCHY
ROOT a
{
OFFSET 0 0 0
CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
JOINT b
{
OFFSET 0 1 0
CHANNELS 3 Zrotation Xrotation Yrotation
End Site
{
OFFSET 0 1 0
}
}
}
MOTION
Frames: 2
Frame Time: 0.5
0 0 0 0 0 0 0 0 0
0 0 0 0 0 0 0 0 0
"""
    with pytest.raises(MotionError, match=r"cannot tell which joint is the head; name it in the scene's "
                                          r"\[character\] joints = .* joints are a, b$"):
        placed(text, duration_s=0.5)


def test_a_take_shorter_than_the_scene_is_refused():
    text = make_take("smpl", n_frames=120).text        # 1 s at 120 fps
    with pytest.raises(MotionError, match=r"the take is 0\.99 s long .* the scene needs 0\.5 \+ 1 s"):
        placed(text, duration_s=1.0, start_s=0.5)


def test_words_of_a_joint_name():
    assert words("mixamorig:LeftEye") == ("left", "eye")
    assert words("DEF-spine.003") == ("spine", "003")
    assert words("Bip01 L Clavicle") == ("bip", "01", "l", "clavicle")
    assert words("HeadTop_End") == ("head", "top", "end")


def skeleton_named(names: dict, twist: bool = False):
    """The procedural man's skeleton with its joints renamed (role name -> the rig's name); twist: a
    twist joint inserted in each upper arm, as many game rigs have."""
    from gazeiga.anim.motion import Skeleton, humanoid

    man = humanoid()
    rows = [(names.get(n, n), -1 if p < 0 else names.get(man.names[p], man.names[p]), man.offsets[j])
            for j, (n, p) in enumerate(zip(man.names, man.parents))]
    if twist:
        for side in ("l", "r"):
            upper, fore = names[f"shoulder_{side}"], names[f"elbow_{side}"]
            k = next(i for i, r in enumerate(rows) if r[0] == fore)
            twist_name = upper.replace("UpperArm", "UpperArmTwist").replace("upperarm", "upperarm_twist")
            rows.insert(k, (twist_name, upper, rows[k][2] / 2))
            rows[k + 1] = (fore, twist_name, rows[k + 1][2] / 2)
    order = [r[0] for r in rows]
    return Skeleton(tuple(order), tuple(-1 if p == -1 else order.index(p) for _, p, _ in rows),
                    np.array([r[2] for r in rows]))


GLUED = {"pelvis": "Hips", "spine": "Spine", "chest": "Chest", "neck": "Neck", "head": "Head",
         **{f"{a}_{s}": f"{b}{s.upper()}" for s in "lr" for a, b in
            (("eye", "Eye"), ("shoulder", "UpperArm"), ("elbow", "LowerArm"), ("wrist", "Hand"), ("hip", "UpperLeg"),
             ("knee", "LowerLeg"), ("ankle", "Foot"), ("toe", "Toes"))}}
VRM = {"pelvis": "hips", "spine": "spine", "chest": "upperChest", "neck": "neck", "head": "head",
       **{f"{a}_{s}": f"{side}{b}" for s, side in (("l", "left"), ("r", "right")) for a, b in
          (("eye", "Eye"), ("shoulder", "UpperArm"), ("elbow", "LowerArm"), ("wrist", "Hand"), ("hip", "UpperLeg"),
           ("knee", "LowerLeg"), ("ankle", "Foot"), ("toe", "Toes"))}}


@pytest.mark.parametrize("names, twist", [(GLUED, False), (GLUED, True), (VRM, False)], ids=["glued", "twist", "vrm"])
def test_humanoid_roles_with_side_letters_glued_at_the_end_and_vrm_names(names, twist):
    from gazeiga.anim.rig import map_humanoid

    sk = skeleton_named(names, twist)
    roles, how = map_humanoid(sk)
    got = {r: sk.names[j] for r, j in roles.items()}
    man = {"hips": "pelvis", "spine": "spine", "chest": "chest", "neck": "neck", "head": "head",
           **{f"{r}_{s}": f"{m}_{s}" for s in "lr" for r, m in
              (("upper_arm", "shoulder"), ("forearm", "elbow"), ("hand", "wrist"), ("thigh", "hip"), ("shin", "knee"),
               ("foot", "ankle"))}}
    assert got == {r: names[m] for r, m in man.items()}
    assert how["hand_l"] == "by name" and how["forearm_l"] == "by structure: up the limb"


def _walk(heading_deg, speed_m_s=1.3, facing_deg=None, dt=1 / 30):
    """(path (T, 3), axes (T, 3, 3), head (T, 3)) of a pelvis walking at headings (T,) deg (about +y,
    0 = +z), his trunk facing facing_deg (default: where he goes), swaying 3 cm side to side each stride."""
    heading = np.radians(np.asarray(heading_deg, float))
    facing = heading if facing_deg is None else np.radians(np.asarray(facing_deg, float))
    step = speed_m_s * dt * np.stack([np.sin(heading), 0 * heading, np.cos(heading)], axis=1)
    t = np.arange(len(heading)) * dt
    sway = 0.03 * np.sin(2 * np.pi * t / 1.1)[:, None] * np.stack([np.cos(heading), 0 * heading, -np.sin(heading)], 1)
    path = np.cumsum(step, axis=0) + sway + [0.0, 0.95, 0.0]
    axes = geometry.rot_y(facing)
    return path, axes, path + [0.0, 0.75, 0.0]


def test_his_travel_counts_only_where_he_walks_straight_ahead():
    dt = 1 / 30
    straight = straight_travel(*_walk(np.full(300, 20.0)), dt)
    found = np.any(straight, axis=1)
    assert found[30:-30].all()                                          # all but the windows at the ends
    assert np.degrees(np.arctan2(straight[found, 0], straight[found, 2])) == pytest.approx(20.0, abs=2.0)
    turning = np.concatenate([np.zeros(120), np.linspace(0.0, 90.0, 90), np.full(120, 90.0)])   # 30 deg/s
    travel = straight_travel(*_walk(turning), dt)
    found = np.any(travel, axis=1)
    heading = np.degrees(np.arctan2(travel[found, 0], travel[found, 2]))
    assert found[30:115].all() and found[215:300].all() and not found[130:200].any()
    assert np.all((np.abs(heading) < 5.0) | (np.abs(heading - 90.0) < 5.0))    # none from the turn
    assert not np.any(straight_travel(*_walk(np.full(300, 90.0), facing_deg=np.zeros(300)), dt))    # a side step
    assert not np.any(straight_travel(*_walk(np.full(300, 0.0), speed_m_s=0.1), dt))               # standing about


@pytest.mark.parametrize("with_bone, with_eyes", [(True, False), (True, True), (False, True)])
def test_the_face_from_the_motion_keeps_a_head_that_looks_down_all_take(with_bone, with_eyes):
    """A head whose frame is any rotation C of the face's, the face 30 deg down all take, turning side
    to side: its bone (up) and eyes (left) give the face whatever the actor's pitch; the level-on-
    average fallback (no bone) carries his 30 deg."""
    rng = np.random.default_rng(27)
    c = geometry.nearest_rotation(rng.normal(size=(3, 3)))              # the face's axes in the head's frame
    t = np.arange(150) / 30
    face = geometry.rot_y(0.3 * np.sin(2 * np.pi * t / 2.5)) @ geometry.rot_x(np.radians(30.0))
    head = face @ c.T
    path, axes, _ = _walk(np.zeros(150))
    travel = np.tile([0.0, 0.0, 1.0], (150, 1))
    bone = c @ [0.05, 1.0, 0.02] if with_bone else None                 # head top, 3 deg off the face's up
    across = c @ [6.0, 0.0, 0.0] if with_eyes else None
    look = motion_face(head, bone, across, axes, travel)
    off = np.degrees(np.arccos(np.clip((np.trace(c.T @ look) - 1.0) / 2.0, -1.0, 1.0)))
    assert off < (4.0 if with_bone else 32.0) and (with_bone or off > 28.0)


def test_structure_passes_hair_and_a_scarf_to_find_the_head():
    """A Rigify head (DEF-spine.006) under which hang left/right hair buns and a front bang, and a scarf and a
    bow beside the neck on the chest (GDQuest's Sophia): the chest hangs the arms (the largest pair), the head
    is the first joint up the neck with a left/right pair below it, not the bang's tip."""
    from gazeiga.anim.motion import Skeleton
    from gazeiga.anim.rig import map_joints

    tree = {"DEF-spine": None, "DEF-spine.003": "DEF-spine", "DEF-spine.004": "DEF-spine.003",
            "DEF-spine.005": "DEF-spine.004", "DEF-spine.006": "DEF-spine.005",
            "DEF-front_bang.001": "DEF-spine.006", "DEF-front_bang.002": "DEF-front_bang.001",
            "DEF-bow": "DEF-spine.003", "DEF-bow_side.L": "DEF-bow", "DEF-bow_side.R": "DEF-bow",
            "DEF-scarf.001": "DEF-spine.003", "DEF-scarf.002": "DEF-scarf.001", "DEF-scarf.003": "DEF-scarf.002"}
    for side in "LR":
        tree.update({f"DEF-bun.001.{side}": "DEF-spine.006", f"DEF-bun.002.{side}": f"DEF-bun.001.{side}",
                     f"DEF-shoulder.{side}": "DEF-spine.003", f"DEF-upper_arm.{side}": f"DEF-shoulder.{side}",
                     f"DEF-forearm.{side}": f"DEF-upper_arm.{side}", f"DEF-hand.{side}": f"DEF-forearm.{side}",
                     f"DEF-f_index.{side}": f"DEF-hand.{side}", f"DEF-thumb.{side}": f"DEF-hand.{side}",
                     f"DEF-thigh.{side}": "DEF-spine", f"DEF-shin.{side}": f"DEF-thigh.{side}"})
    names = list(tree)
    skeleton = Skeleton(tuple(names), tuple(-1 if p is None else names.index(p) for p in tree.values()),
                        np.zeros((len(names), 3)))
    joints, how = map_joints(skeleton)
    assert (names[joints["chest"]], names[joints["head"]]) == ("DEF-spine.003", "DEF-spine.006"), how
