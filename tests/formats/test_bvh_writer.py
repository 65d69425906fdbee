"""BVH: write a gaze motion, read it back onto the skeleton, the same joints in the same places."""

from __future__ import annotations

import numpy as np
import pytest

from gazeiga.anim.gaze import animate
from gazeiga.anim.motion import forward_kinematics
from gazeiga.formats.bvh_reader import parse_bvh, take_of
from gazeiga.formats.bvh_writer import CM_PER_M, motion_to_bvh

FPS = 15


def test_round_trip_puts_every_joint_where_it_was_within_a_micrometre(scene, demo_genome):
    motion = animate(scene, demo_genome, FPS).motion
    bvh = parse_bvh(motion_to_bvh(motion, FPS))      # read back as any take is read
    take = take_of(bvh)
    assert bvh.names == motion.skeleton.names and take.frame_time_s == pytest.approx(1 / FPS, abs=1e-6)
    n = take.n_frames
    assert n == len(motion.times)
    world = forward_kinematics(bvh.skeleton(), np.broadcast_to(np.eye(4), (n, 4, 4)), take.rotations,
                               take.translations)
    error = np.linalg.norm(world[..., :3, 3] / CM_PER_M - motion.world()[..., :3, 3], axis=-1)
    assert error.max() < 1e-6
    # the gaze is in the file: the head turns away from the base walk somewhere
    head = motion.skeleton.index("head")
    assert not np.allclose(take.rotations[:, head], animate(scene, demo_genome, FPS).base.local[:, head])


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
