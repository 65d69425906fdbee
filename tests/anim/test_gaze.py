import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import with_genes
from gazeiga.anim import geometry
from gazeiga.anim.gaze import (
    CURVE_JOINTS,
    STAGES,
    animate,
    gaze_angles,
    joint_response,
    min_jerk,
    steady_yaw,
    timeline_weight,
)
from gazeiga.anim.genome import JOINT_GROUPS
from gazeiga.anim.placed import place
from gazeiga.formats.genome_json import genome_from_dict

FPS = 30


def eye_aim_error_deg(result):
    """(T, 2) angle between each eye's forward and the direction to the gaze point."""
    to_point = result.gaze_point[:, None, :] - result.eye_position
    to_point /= np.linalg.norm(to_point, axis=2, keepdims=True)
    return np.degrees(np.arccos(np.clip((to_point * result.eye_forward).sum(axis=2), -1.0, 1.0)))


@pytest.mark.parametrize("target, window", [("car", (3.0, 4.6)), ("pedestrian", (1.0, 5.0)), ("road_right", (2.9, 4.1))])
def test_eyes_point_at_the_gaze_point_while_keeping(scene, demo_genome, target, window):
    box = scene.targets[scene.target_index(target)]
    genome = with_genes(demo_genome, target=target, offset=tuple((box.offset_min + box.offset_max) / 2),
                        t_start=window[0] - 0.5, t_in=window[0], t_out=window[1], t_end=window[1] + 0.5,
                        blend={"eye": 1.0}, threshold={"eye": 0.0}, max={"eye": 45.0})
    result = animate(scene, genome, FPS)
    keeping = (result.times >= genome.shifts[0].t_in) & (result.times <= genome.shifts[0].t_out)
    eye_angles = np.abs(result.angles_deg[keeping][:, 2:])
    assert eye_angles.max() < 44.0, "the test needs the eye limit not to bind"
    assert eye_aim_error_deg(result)[keeping].max() < 0.5
    if target == "car":  # the car really moves during the window: the eyes follow it
        moved = np.ptp(result.gaze_point[keeping, 0])
        assert moved > 10.0


def test_limits_bind_and_are_never_exceeded(scene, demo_genome):
    genome = with_genes(demo_genome, target="road_right", offset=(0.0, 1.0, 0.0), blend={"eye": 1.0, "head": 1.0, "chest": 1.0},
                        threshold={"eye": 0.0, "head": 0.0, "chest": 0.0}, max={"eye": 10.0, "head": 12.0, "chest": 8.0})
    result = animate(scene, genome, FPS)
    limits = np.array([8.0, 12.0, 10.0, 10.0])  # chest, head, eye_l, eye_r
    assert np.all(np.abs(result.angles_deg) <= limits[None, :, None] + 1e-9)
    assert np.isclose(np.abs(result.angles_deg[:, 0, 0]).max(), 8.0)  # road_right is far to the right: binds


def test_inside_the_dead_zone_a_joint_does_not_move(scene, demo_genome):
    # Step ramps (w is 0 or 1) so the applied head angle is the measured one wherever it is active.
    free = with_genes(demo_genome, target="pedestrian", offset=(0.0, 1.5, 0.0), t_start=1.0, t_in=1.0,
                      t_out=5.0, t_end=5.0, blend={"chest": 0.0, "head": 1.0}, threshold={"head": 0.0},
                      max={"head": 75.0})
    measured = np.abs(animate(scene, free, FPS).angles_deg[:, CURVE_JOINTS.index("head")]).max()
    assert 1.0 < measured < 74.0
    dead = with_genes(free, threshold={"head": measured + 0.5})
    result = animate(scene, dead, FPS)
    head = scene_joint(result, "head")
    assert np.array_equal(result.motion.local[:, head], result.base.local[:, head])
    assert np.all(result.angles_deg[:, CURVE_JOINTS.index("head")] == 0.0)
    assert np.abs(result.angles_deg[:, CURVE_JOINTS.index("eye_l")]).max() > 0  # the eyes still move


def scene_joint(result, name):
    return result.motion.skeleton.index(name)


def test_outside_the_behaviour_the_pose_is_the_base_pose_exactly(scene, demo_genome):
    result = animate(scene, demo_genome, FPS)
    outside = (result.times <= demo_genome.shifts[0].t_start) | (result.times >= demo_genome.shifts[0].t_end)
    assert outside.any() and (~outside).any()
    assert np.array_equal(result.motion.local[outside], result.base.local[outside])
    assert np.array_equal(result.motion.world()[outside], result.base.world()[outside])
    assert not np.array_equal(result.motion.local[~outside], result.base.local[~outside])


def test_base_motion_is_the_characters_walk(scene, demo_genome):
    result = animate(scene, demo_genome, FPS)
    assert np.array_equal(result.base.local, scene.base_motion(FPS).local)


@pytest.mark.parametrize("times", [(1.0, 2.0, 3.0, 4.0), (1.0, 1.0, 3.0, 3.0), (0.0, 0.5, 0.5, 6.0)])
def test_weight_is_continuous_and_monotone_on_each_ramp(times):
    t = np.linspace(0.0, 6.0, 60001)
    w = timeline_weight(t, *times)
    t_start, t_in, t_out, t_end = times
    assert np.all((w >= 0) & (w <= 1))
    assert np.all(w[t <= t_start] == 0) and np.all(w[t >= t_end] == 0)
    assert np.all(w[(t >= t_in) & (t <= t_out) & (t > t_start) & (t < t_end)] == 1)
    rise, fall = (t >= t_start) & (t <= t_in), (t >= t_out) & (t <= t_end)
    assert np.all(np.diff(w[rise]) >= 0) and np.all(np.diff(w[fall]) <= 0)
    steps = np.abs(np.diff(w))
    if t_in > t_start and t_end > t_out:  # no zero-length ramp: continuous (small steps on a fine grid)
        assert steps.max() < 0.002


def test_min_jerk_has_flat_ends():
    s = np.array([0.0, 1e-4, 0.5, 1 - 1e-4, 1.0])
    w = min_jerk(s)
    assert w[0] == 0 and w[-1] == 1 and w[2] == pytest.approx(0.5)
    assert w[1] < 1e-10 and 1 - w[3] < 1e-10


def test_joint_response_is_equation_1():
    a = np.radians([-50.0, -10.0, -4.0, 0.0, 3.0, 12.0, 80.0])
    got = np.degrees(joint_response(a, np.radians(5.0), 0.5, np.radians(20.0)))
    np.testing.assert_allclose(got, [-20.0, -2.5, 0.0, 0.0, 0.0, 3.5, 20.0], atol=1e-12)


unit_vectors = st.lists(st.floats(0.0, 1.0), min_size=16, max_size=16)


@settings(max_examples=60, deadline=None)
@given(u=unit_vectors, target=st.integers(0, 2))
def test_random_valid_genomes_stay_finite_and_within_limits(scene, space, u, target):
    genome = space.decode(target, space.repair_unit(np.array(u)))
    space.validate(genome)
    result = animate(scene, genome, 10)
    assert np.all(np.isfinite(result.motion.local)) and np.all(np.isfinite(result.angles_deg))
    limits = np.array([genome.max[2], genome.max[1], genome.max[0], genome.max[0]])
    assert np.all(np.abs(result.angles_deg) <= limits[None, :, None] + 1e-9)
    assert np.allclose(np.linalg.norm(result.eye_forward, axis=2), 1.0)


@settings(max_examples=100, deadline=None)
@given(u=st.lists(st.floats(-0.5, 1.5), min_size=16, max_size=16), target=st.integers(0, 2))
def test_repair_is_idempotent_and_json_round_trips(space, u, target):
    once = space.repair_unit(np.array(u))
    assert np.array_equal(space.repair_unit(once), once)
    genome = space.decode(target, once)
    assert genome_from_dict(json.loads(genome.to_json()), space) == genome


def test_gaze_angles_of_many_genomes_at_once_equal_animate(scene, space, demo_genome):
    """The batched chain-only computation is the controller itself, for every target and for
    genomes whose joints stay in their dead zone."""
    rng = np.random.default_rng(17)
    genomes = [space.decode(k % space.n_targets, u) for k, u in enumerate(space.random_unit(24, rng))]
    genomes += [demo_genome, with_genes(demo_genome, threshold={"eye": 30.0, "head": 59.0, "chest": 29.0})]
    base = scene.base_motion(10)
    batch = gaze_angles(scene, genomes, 10, base)
    assert batch.shape == (len(genomes), len(base.times), 4, 2)
    for g, angles in zip(genomes, batch):
        np.testing.assert_allclose(angles, animate(scene, g, 10, base=base).angles_deg, atol=1e-9)
    assert gaze_angles(scene, [], 10, base).shape == (0, len(base.times), 4, 2)


def forward_kinematics_angles(base, gaze_point, weight, genome):
    """The controller measured the slow, obvious way: forward kinematics of the whole skeleton after each
    stage's turns, each joint measuring in its look frame. (T, 4, 2) degrees."""
    rig, local = base.gaze_rig, base.local.copy()
    angles = np.zeros((len(base.times), len(CURVE_JOINTS), 2))
    for stage in STAGES:
        world = base.with_local(local).world()
        g = JOINT_GROUPS.index(stage.group)
        threshold, limit = np.radians([genome.threshold[g], genome.max[g]])
        for joint in stage.joints:
            j, frame = rig.index(joint), rig.look_frames(world, joint)
            to_target = np.einsum("tji,tj->ti", frame[:, :3, :3], gaze_point - frame[:, :3, 3])
            yaw, pitch = geometry.yaw_pitch_of(to_target)
            applied = weight[:, None] * np.stack(
                [joint_response(a, threshold, genome.blend[g], limit) for a in (steady_yaw(yaw), pitch)], axis=1)
            local[:, j] = local[:, j] @ rig.look[j] @ geometry.yaw_pitch_rotation(*applied.T) @ rig.look[j].T
            angles[:, CURVE_JOINTS.index(joint)] = np.degrees(applied)
    return angles


@pytest.mark.parametrize("scene_name", ["crossing", "mocap-walk"])
def test_the_chain_controller_equals_forward_kinematics_of_the_whole_turned_skeleton(scene_name):
    """`chain_angles` turns each stage's frames from the turned parent's; whole-skeleton forward kinematics
    after each stage (on the procedural man and on a real take's rig) measures the same angles."""
    from gazeiga.formats.scene_toml import load_scene
    from gazeiga.ga.space import GenomeSpace

    scene = place(load_scene(Path(__file__).resolve().parents[2] / "scenes" / f"{scene_name}.toml"))
    space = GenomeSpace.from_scene(scene)
    base = scene.base_motion(10)
    for k, u in enumerate(space.random_unit(6, np.random.default_rng(3))):
        genome = space.decode(k % space.n_targets, u)
        result = animate(scene, genome, 10, base=base)
        reference = forward_kinematics_angles(base, result.gaze_point, result.weight, genome)
        assert np.abs(result.angles_deg).max() > 1.0
        np.testing.assert_allclose(result.angles_deg, reference, atol=1e-9)
