"""Retargeting a take onto another skeleton: exact on its own skeleton (with or without rest rotations
baked into every joint), bone directions, the face and the hips' path kept on other proportions, real
takes onto the procedural man with odd rest rotations, the gaze layer on the result, one-line errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from synthetic_bvh import make_take

from conftest import with_genes
from gazeiga.anim import geometry
from gazeiga.anim.gaze import apply_gaze
from gazeiga.anim.motion import Skeleton, forward_kinematics, humanoid
from gazeiga.anim.retarget import place_retargeted, rest_frame, retarget, take_frame
from gazeiga.anim.rig import map_humanoid
from gazeiga.anim.take import place_take, take_world
from gazeiga.errors import MotionError
from gazeiga.formats.bvh_reader import load_bvh, parse_bvh, take_of

ROOT = Path(__file__).resolve().parents[2]
REAL_TAKES = sorted((ROOT / "tests" / "data" / "takes").glob("*.bvh")) + sorted((ROOT / "scenes" / "motions").glob("*.bvh"))
BONES = {"shoulder": "upper_arm", "upper_arm": "forearm", "forearm": "hand", "thigh": "shin", "shin": "foot"}


def synthetic(convention, **kwargs):
    return take_of(parse_bvh(make_take(convention, **kwargs).text))


def identity(n):
    return np.broadcast_to(np.eye(3), (n, 3, 3)).copy()


def its_own_skeleton(take):
    """The take's skeleton with its rest translations (the median of each joint's, as place_take's rest)."""
    sk = take.skeleton
    return Skeleton(sk.names, sk.parents, np.median(take.translations, axis=0), sk.ends)


def with_odd_rest(skeleton, seed):
    """(skeleton, rest local rotations (J, 3, 3)): a random rotation baked into every joint's rest frame,
    its offsets and bone ends re-expressed in it, so the rest pose's positions are unchanged."""
    world_rest = geometry.quaternion_matrix(np.random.default_rng(seed).normal(size=(skeleton.n_joints, 4)))
    rest = forward_kinematics(skeleton, np.eye(4)[None], identity(skeleton.n_joints)[None])[0, :, :3, 3]
    local, offsets = [], []
    for j, p in enumerate(skeleton.parents):
        local.append(world_rest[j] if p < 0 else world_rest[p].T @ world_rest[j])
        offsets.append(skeleton.offsets[j] if p < 0 else world_rest[p].T @ (rest[j] - rest[p]))
    ends = None if skeleton.ends is None else np.einsum("jki,jk->ji", world_rest, skeleton.ends)
    return Skeleton(skeleton.names, skeleton.parents, np.array(offsets), ends), np.array(local)


def below_hips(skeleton):
    hips = map_humanoid(skeleton)[0]["hips"]
    return [j for j in range(skeleton.n_joints) if hips in skeleton.ancestors(j)]


def angle_deg(a, b):
    a, b = geometry.unit(a), geometry.unit(b)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


@pytest.mark.parametrize("convention", ["cmu-motionbuilder", "mixamo", "unreal", "3dsmax-biped", "cmu-daz"])
def test_onto_its_own_skeleton_it_gives_back_its_own_rotations(convention):
    """Rest rotations the identity, as the take's: every rotation comes back; every joint from the hips
    down stands where it stood, all lifted by one constant along the file's up (the floor: the lowest
    joint over the take is put where the rest pose's lowest is)."""
    take = synthetic(convention, turn_deg_s=20.0)
    target = its_own_skeleton(take)
    out = retarget(take, target, identity(target.n_joints))
    assert np.abs(out.rotations - take.rotations).max() < 1e-9
    joints = below_hips(target)
    lift = take_world(out)[:, joints, :3, 3] - take_world(take)[:, joints, :3, 3]
    assert np.abs(lift - lift[0, 0]).max() < 1e-9
    up = np.abs(lift[0, 0]) == np.abs(lift[0, 0]).max()
    assert np.abs(lift[0, 0][~up]).max() < 1e-9
    assert (out.frame_time_s, out.first_frame, out.n_frames) == (take.frame_time_s, take.first_frame, take.n_frames)


@pytest.mark.parametrize("convention, lying", [("cmu-motionbuilder", False), ("mixamo", True), ("unreal", False),
                                               ("cmu-asf", True), ("rigify", False)])
def test_rest_rotations_baked_into_every_joint_change_no_world_position(convention, lying):
    take = synthetic(convention, side_lying=lying)
    plain = its_own_skeleton(take)
    odd, rest = with_odd_rest(plain, seed=7)
    a = take_world(retarget(take, plain, identity(plain.n_joints)))[..., :3, 3]
    b = take_world(retarget(take, odd, rest))[..., :3, 3]
    assert np.abs(a - b).max() < 1e-9 * np.abs(a).max()


def test_a_rest_pose_on_its_side_still_stands_the_character_up():
    take = synthetic("cmu-motionbuilder", side_lying=True)
    man, rest = with_odd_rest(humanoid(1.5), seed=3)
    out = retarget(take, man, rest)
    world = take_world(out)[out.first_frame:]            # frame 0: CMU's reference pose, the rest on its side
    up = world[:, man.index("head"), :3, 3] - world[:, man.index("pelvis"), :3, 3]
    assert angle_deg(up, np.array([0.0, 1.0, 0.0])).max() < 10.0


def t_pose_take_raising_its_left_arm():
    """A synthetic take rewritten with a T-pose rest (arms out sideways) whose left arm is held straight
    up the whole take and whose head is turned 30 degrees to his left."""
    take = synthetic("cmu-motionbuilder", reference_frame=False)
    sk = take.skeleton
    offsets, translations = sk.offsets.copy(), take.translations.copy()
    for side, x in (("Left", 1.0), ("Right", -1.0)):
        for name, length in ((f"{side}ForeArm", 0.28), (f"{side}Hand", 0.25)):
            j = sk.index(name)
            offsets[j] = translations[:, j] = np.array([x * length, 0.0, 0.0]) * np.linalg.norm(offsets[j]) / length
    ends = sk.ends.copy()
    for side, x in (("Left", 1.0), ("Right", -1.0)):
        ends[sk.index(f"{side}Hand")] = np.array([x, 0.0, 0.0]) * np.linalg.norm(ends[sk.index(f"{side}Hand")])
    rotations = take.rotations.copy()
    rotations[:, sk.index("LeftArm")] = geometry.rot_z(np.pi / 2)           # +x (out) -> +y (up)
    rotations[:, sk.index("Head")] = geometry.rot_y(np.radians(30.0))
    return dataclasses.replace(take, skeleton=Skeleton(sk.names, sk.parents, offsets, ends), rotations=rotations,
                               translations=translations)


def test_a_raised_arm_stays_raised_on_an_arms_down_character_and_the_head_looks_where_the_takes_does():
    take = t_pose_take_raising_its_left_arm()
    man, rest = with_odd_rest(humanoid(1.3), seed=11)
    world = take_world(retarget(take, man, rest))
    p = world[..., :3, 3]
    arm = p[:, man.index("wrist_l")] - p[:, man.index("shoulder_l")]
    source = take_world(take)
    sk = take.skeleton
    source_arm = source[:, sk.index("LeftHand"), :3, 3] - source[:, sk.index("LeftArm"), :3, 3]
    assert angle_deg(arm, source_arm).max() < 0.01                        # the elbow straight as the take's
    assert angle_deg(arm, np.array([0.0, 1.0, 0.0])).max() < 5.0            # up (his chest sways as he walks)
    other = p[:, man.index("wrist_r")] - p[:, man.index("shoulder_r")]
    assert angle_deg(other, np.array([0.0, 1.0, 0.0])).min() > 45.0         # the other arm is not raised
    face = world[:, man.index("head"), :3, :3] @ (rest_world_rotation(man, rest, "head").T @ [0.0, 0.0, 1.0])
    source_face = source[:, take.skeleton.index("Head"), :3, :3] @ [0.0, 0.0, 1.0]  # CMU's rest faces +z
    assert angle_deg(face, source_face).max() < 1.0
    assert np.degrees(np.arctan2(face[:, 0], face[:, 2])).min() > 20.0       # turned to his left (+x)


def rest_world_rotation(skeleton, rest, name):
    return forward_kinematics(skeleton, np.eye(4)[None], rest[None])[0, skeleton.index(name), :3, :3]


@pytest.mark.parametrize("path", REAL_TAKES, ids=lambda p: p.name)
def test_real_takes_onto_the_procedural_man_with_odd_rest_rotations(path):
    """Every limb bone of the man points where the take's does (seen through the two skeletons'
    character frames), his face where the take's face, and the placed result is an ordinary take."""
    take = take_of(load_bvh(path))
    man, rest = with_odd_rest(humanoid(1.4), seed=5)
    out = retarget(take, man, rest)
    src_roles, man_roles = map_humanoid(take.skeleton)[0], map_humanoid(man)[0]
    src_world, man_world = take_world(take), take_world(out)
    man_rest = forward_kinematics(man, np.eye(4)[None], rest[None])[0]
    to_man = rest_frame(man_rest, man, man_roles) @ take_frame(src_world[take.first_frame:], take.skeleton, src_roles).T
    for part, tip in BONES.items():
        for side in "lr":
            role, end = f"{part}_{side}", f"{tip}_{side}"
            if role not in src_roles or role not in man_roles:
                continue
            bone = lambda w, roles: w[:, roles[end], :3, 3] - w[:, roles[role], :3, 3]  # noqa: E731
            assert angle_deg(bone(man_world, man_roles), bone(src_world, src_roles) @ to_man.T).max() < 0.01, role
    head = man_world[:, man.index("head"), :3, :3] @ (man_rest[man.index("head"), :3, :3].T @ [0.0, 0.0, 1.0])
    src_head = src_world[:, src_roles["head"], :3, :3] @ [0.0, 0.0, 1.0]       # the takes' rest faces +z
    assert angle_deg(head, src_head @ to_man.T).max() < 1.0
    placed = place_take(out, duration_s=2.0, rest_rotations=rest, scale=1.0)
    assert 1.2 < placed.height_m < 1.7        # the standing height as place_take reads it (01_01 hops)
    assert {placed.skeleton.names[placed.rig.index(r)] for r in ("chest", "neck", "head")} == {"chest", "neck", "head"}


def test_the_hips_path_is_scaled_by_leg_length_and_the_floor_is_kept():
    take = synthetic("cmu-motionbuilder", reference_frame=False)
    man, rest = with_odd_rest(humanoid(1.2), seed=2)
    out = retarget(take, man, rest)
    sk = take.skeleton
    source_leg = sum(np.linalg.norm(sk.offsets[sk.index(n)]) for n in ("LeftLeg", "LeftFoot"))
    man_leg = sum(np.linalg.norm(humanoid(1.2).offsets[humanoid(1.2).index(n)]) for n in ("knee_l", "ankle_l"))
    ratio = man_leg / source_leg
    src = take_world(take)[:, sk.index("Hips"), :3, 3]
    world = take_world(out)
    hips = world[:, man.index("pelvis"), :3, 3]
    assert np.abs((hips - hips[0]) - ratio * (src - src[0])).max() < 1e-9   # file y up, +z forward: the man's too
    assert np.ptp(hips[:, 1]) == pytest.approx(ratio * np.ptp(src[:, 1]), rel=1e-9)
    rest_world = forward_kinematics(man, np.eye(4)[None], rest[None])

    def lowest(w):
        return min(w[..., 1, 3].min(), geometry.apply(w, np.broadcast_to(man.ends, w.shape[:2] + (3,)))[..., 1].min())
    assert lowest(world) == pytest.approx(lowest(rest_world), abs=1e-9)


def test_the_gaze_layer_turns_the_characters_own_joints_as_on_a_take(demo_genome):
    """The same take on the man with and without rest rotations, placed and gazed at one point: the
    same angles on every joint, and the head turns to the point."""
    take = take_of(load_bvh(REAL_TAKES[0]))
    man = humanoid(1.6)
    odd, rest = with_odd_rest(man, seed=9)
    genome = with_genes(demo_genome, t_start=0.0, t_in=0.3, t_out=1.4, t_end=1.5, blend={"head": 1.0, "chest": 0.0},
                        threshold={"head": 0.0, "eye": 0.0}, max={"head": 80.0, "eye": 45.0})
    times = np.linspace(0.0, 1.5, 16)
    results = []
    for skeleton, rest_rotations in ((man, None), (odd, rest)):
        base = place_take(retarget(take, skeleton, identity(man.n_joints) if rest_rotations is None else rest_rotations),
                          duration_s=1.5, rest_rotations=rest_rotations).sample(times)
        point = base.world()[0, skeleton.index("head"), :3, 3] + np.array([1.5, 0.3, 1.0])
        results.append(apply_gaze(base, np.broadcast_to(point, (len(times), 3)), np.ones(len(times)), genome))
    assert np.abs(results[0].angles_deg - results[1].angles_deg).max() < 1e-6
    head = results[1].motion.gaze_rig.look_frames(results[1].motion.world(), "head")
    assert angle_deg(head[:, :3, 2], point - head[:, :3, 3]).max() < 1.0
    assert np.abs(results[1].angles_deg[:, 1, 0]).max() > 20.0             # it did have to turn


@pytest.mark.parametrize("side", ["the take", "the character"])
def test_a_missing_role_is_a_one_line_error_naming_the_side_the_role_and_the_joints(side):
    """Arms whose joints are not named as a left/right pair cannot be told from anything else."""
    take = synthetic("cmu-motionbuilder")
    man = humanoid()
    if side == "the take":
        sk = take.skeleton
        arms = ("Shoulder", "Arm", "ForeArm", "Hand")
        names = tuple(n.replace("Left", "Port").replace("Right", "Starb") if n.endswith(arms) else n for n in sk.names)
        take = dataclasses.replace(take, skeleton=dataclasses.replace(sk, names=names))
    else:
        names = tuple(f"arm{n[:-2]}{'ab'['lr'.index(n[-1])]}" if n[:-2] in ("shoulder", "elbow", "wrist") else n
                      for n in man.names)
        man = dataclasses.replace(man, names=names)
    with pytest.raises(MotionError) as e:
        retarget(take, man, identity(man.n_joints))
    message = str(e.value)
    assert "\n" not in message and message.startswith(f"retargeting: {side}")
    assert "the upper_arm_l (nor forearm_l, upper_arm_r, forearm_r)" in message
    assert ("thigh_r 'RightUpLeg'" if side == "the take" else "thigh_r 'hip_r'") in message
    assert ("PortArm" if side == "the take" else "armelbowa") in message


def ik_rigged_man():
    """(skeleton, rest rotations): the man as rigs exported with IK feet are (Quaternius', many Blender
    rigs): nothing named hand or foot in the limbs' chains, the feet joints `Foot.L`/`Foot.R` hanging
    from a root node, where the ankles are."""
    man = humanoid()
    rename = {"pelvis": "Body", "spine": "Abdomen", "chest": "Torso", "shoulder_l": "UpperArm.L",
              "elbow_l": "LowerArm.L", "wrist_l": "Palm.L", "shoulder_r": "UpperArm.R", "elbow_r": "LowerArm.R",
              "wrist_r": "Palm.R", "hip_l": "UpperLeg.L", "knee_l": "LowerLeg.L", "ankle_l": "LowerLeg.L_end",
              "hip_r": "UpperLeg.R", "knee_r": "LowerLeg.R", "ankle_r": "LowerLeg.R_end"}
    keep = [j for j, n in enumerate(man.names) if not n.startswith(("toe", "eye"))]
    names = ["Root"] + [rename.get(man.names[j], man.names[j]) for j in keep] + ["Foot.L", "Foot.R"]
    parents = [-1] + [0 if man.parents[j] < 0 else keep.index(man.parents[j]) + 1 for j in keep] + [0, 0]
    rest = forward_kinematics(man, np.eye(4)[None], identity(man.n_joints)[None])[0, :, :3, 3]
    offsets = np.concatenate([np.zeros((1, 3)), man.offsets[keep], rest[man.indices("ankle_l", "ankle_r")]])
    skeleton, rotations = with_odd_rest(Skeleton(tuple(names), tuple(parents), offsets), seed=13)
    return skeleton, rotations


def test_limbs_by_structure_and_ik_feet_that_stay_at_the_ankles():
    man, rest = ik_rigged_man()
    roles, how = map_humanoid(man)
    got = {r: man.names[j] for r, j in roles.items() if r.endswith("_l")}
    assert got == {"upper_arm_l": "UpperArm.L", "forearm_l": "LowerArm.L", "hand_l": "Palm.L", "thigh_l": "UpperLeg.L",
                   "shin_l": "LowerLeg.L", "foot_l": "LowerLeg.L_end", "foot_ik_l": "Foot.L"}
    assert how["foot_ik_l"] == "by name: an IK target off the limb" and how["thigh_l"].startswith("by structure")
    take = take_of(load_bvh(REAL_TAKES[-1]))
    out = retarget(take, man, rest)
    world = take_world(out)
    for side in "LR":
        foot, ankle = man.index(f"Foot.{side}"), man.index(f"LowerLeg.{side}_end")
        assert np.abs(world[:, foot, :3, 3] - world[:, ankle, :3, 3]).max() < 1e-9   # on the walking leg
        assert np.ptp(world[:, foot, 2, 3]) > 0.5                                    # which walks
    src = take_world(take)
    src_roles = map_humanoid(take.skeleton)[0]
    foot_turn = src[:, src_roles["foot_l"], :3, :3] @ np.swapaxes(src[:1, src_roles["foot_l"], :3, :3], 1, 2)
    ik_turn = world[:, man.index("Foot.L"), :3, :3] @ np.swapaxes(world[:1, man.index("Foot.L"), :3, :3], 1, 2)
    to_man = rest_frame(forward_kinematics(man, np.eye(4)[None], rest[None])[0], man, roles) \
        @ take_frame(src[take.first_frame:], take.skeleton, src_roles).T
    np.testing.assert_allclose(ik_turn, to_man @ foot_turn @ to_man.T, atol=1e-9)   # it turns as the take's foot


def test_given_joints_win_and_bad_ones_are_refused():
    man = dataclasses.replace(humanoid(), names=tuple(n.replace("wrist", "paw") for n in humanoid().names))
    take = synthetic("cmu-motionbuilder")
    out = retarget(take, man, identity(man.n_joints), joints={"hand_l": "paw_l", "hand_r": "paw_r"})
    assert out.rotations.shape == (take.n_frames, man.n_joints, 3, 3)
    with pytest.raises(MotionError, match="joints: hand_l = 'claw' is not a joint"):
        retarget(take, man, identity(man.n_joints), joints={"hand_l": "claw"})
    with pytest.raises(MotionError, match="unknown role 'tail'"):
        retarget(take, man, identity(man.n_joints), joints={"tail": "paw_l"})


def test_placed_on_a_character_its_soles_are_on_the_ground():
    """The man as a character whose surface reaches 4 cm below his lowest rest joint: placed, his lowest
    joint over the take is 4 cm above the ground; the window starts at `position`."""
    take = take_of(load_bvh(REAL_TAKES[-1]))
    man, rest = with_odd_rest(humanoid(1.7), seed=4)
    lowest_joint = forward_kinematics(man, np.eye(4)[None], rest[None])[0, :, 1, 3].min()
    source = place_retargeted(take, man, rest, sole_m=lowest_joint - 0.04, duration_s=take.duration_s,
                              position=(1.0, 0.0, 2.0), heading_deg=90.0)
    world = source.sample(source.native_times(take.duration_s)).world()
    ends = geometry.apply(world, np.broadcast_to(source.skeleton.ends, world.shape[:2] + (3,)))
    assert min(world[:, :, 1, 3].min(), ends[..., 1].min()) == pytest.approx(0.04, abs=1e-6)
    assert source.ground.transforms(np.array([0.0]))[0, :3, 3] == pytest.approx([1.0, 0.0, 2.0], abs=0.05)
    assert source.rig.joints["head"] == man.index("head") and not source.rig.virtual_eyes
