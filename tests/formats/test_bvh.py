"""BVH: write a gaze motion, read it back onto the skeleton, the same joints in the same places."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from gazeiga.anim.gaze import animate
from gazeiga.formats.bvh import bvh_to_motion, euler_zxy, from_euler_zxy, motion_to_bvh

FPS = 15


def test_round_trip_puts_every_joint_where_it_was_within_a_micrometre(scene, demo_genome):
    motion = animate(scene, demo_genome, FPS).motion
    text = motion_to_bvh(motion, FPS)
    back, fps = bvh_to_motion(text, motion.skeleton)
    assert fps == FPS and len(back.times) == len(motion.times)
    error = np.linalg.norm(back.world()[..., :3, 3] - motion.world()[..., :3, 3], axis=-1)
    assert error.max() < 1e-6
    # the gaze is in the file: the head turns away from the base walk somewhere
    head = motion.skeleton.index("head")
    assert not np.allclose(back.local[:, head], animate(scene, demo_genome, FPS).base.local[:, head])


def test_every_leaf_ends_in_a_bone_with_a_length(scene, demo_genome):
    motion = animate(scene, demo_genome, FPS).motion
    lines = motion_to_bvh(motion, FPS).splitlines()
    ends = [lines[i + 2].split() for i, line in enumerate(lines) if line.strip() == "End Site"]
    sk = motion.skeleton
    leaves = [j for j in range(sk.n_joints) if j not in sk.parents]
    assert len(ends) == len(leaves) == 6  # two eyes, two wrists, two toes
    lengths = [np.linalg.norm([float(v) for v in e[1:]]) for e in ends]
    assert all(length > 1.0 for length in lengths)  # centimetres
    assert lines[0] == "HIERARCHY" and "ROOT pelvis" in lines[1]
    assert sum(line.strip().startswith(("ROOT", "JOINT")) for line in lines) == sk.n_joints


@given(st.tuples(*[st.floats(-170, 170)] * 3).filter(lambda a: abs(a[1]) < 85))
def test_euler_zxy_inverts_from_euler_zxy(angles):
    np.testing.assert_allclose(euler_zxy(from_euler_zxy(np.array(angles))), angles, atol=1e-9)
