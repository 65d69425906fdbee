import numpy as np
import pytest

from gazeiga.anim.motion import forward_kinematics, humanoid, pedestrian_motion, procedural_walk


def test_rest_skeleton_proportions():
    sk = humanoid(1.75)
    root = np.eye(4)[None]
    world = forward_kinematics(sk, root, np.broadcast_to(np.eye(3), (1, sk.n_joints, 3, 3)).copy())
    y = {n: world[0, i, 1, 3] for i, n in enumerate(sk.names)}
    assert 1.6 < y["eye_l"] < 1.7 and y["eye_l"] == y["eye_r"]
    assert y["toe_l"] == pytest.approx(0.0, abs=0.02) and y["chest"] < y["neck"] < y["head"]
    assert world[0, sk.index("eye_l"), 0, 3] > 0  # +x is the character's left
    assert humanoid(2.0).offsets[sk.index("head")][1] > sk.offsets[sk.index("head")][1]


def test_walk_is_a_pure_function_of_time(scene):
    a, b = scene.base_motion(30), scene.base_motion(30)
    assert np.array_equal(a.local, b.local) and np.array_equal(a.root, b.root)
    sk = a.skeleton
    single = procedural_walk(sk, scene.character.path, a.times[[47]])
    np.testing.assert_allclose(single.local[0], a.local[47], atol=1e-12)


def test_legs_swing_while_walking_and_rest_while_waiting(scene):
    m = scene.base_motion(30)
    hip = m.skeleton.index("hip_l")
    swing = np.degrees(np.arctan2(m.local[:, hip, 2, 1], m.local[:, hip, 1, 1]))
    walking, waiting = (m.times > 0.5) & (m.times < 2.2), (m.times > 3.4) & (m.times < 3.6)
    assert np.ptp(swing[walking]) > 30 and np.ptp(swing[waiting]) < 0.5
    root_z = m.root[:, 2, 3]
    assert np.all(np.diff(root_z) >= -1e-12)  # he never walks backwards


def test_feet_do_not_slide_much(scene):
    m = scene.base_motion(60)
    world = m.world()
    sk = m.skeleton
    for toe in ("toe_l", "toe_r"):
        p = world[:, sk.index(toe), :3, 3]
        planted = p[:, 1] < np.percentile(p[:, 1], 15)  # the lowest frames: the foot carries the weight
        speed = np.linalg.norm(np.diff(p, axis=0), axis=1) * 60
        assert np.median(speed[planted[1:]]) < 0.6  # m/s, versus a walking speed of ~1.4


def test_a_pedestrian_walks_its_path_at_its_height_out_of_step_with_the_others(scene):
    person = next(t for t in scene.targets if t.body == "person")
    times = scene.frame_times(30)
    first, second = pedestrian_motion(person, times, 0), pedestrian_motion(person, times, 1)
    np.testing.assert_allclose(first.root[:, [0, 2], 3], person.pose(times)[:, [0, 2], 3], atol=1e-9)   # on its path
    head = first.world()[:, first.skeleton.index("head"), 1, 3]
    assert 1.4 < head.max() < float(person.size[1])                              # a 1.7 m person's head
    assert not np.allclose(first.local, second.local)                            # they breathe out of step
    np.testing.assert_allclose(second.local, pedestrian_motion(person, times, 1).local)   # a pure function
