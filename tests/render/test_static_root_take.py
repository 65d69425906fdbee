"""A take with a static reference root at the origin (6 channels on every joint, bones along local x,
120 fps), made from CMU's 131_01 walk (and other takes) by tests/static_root_bvh.py: placed, followed and
drawn from his pelvis like the original walk, his face where the original's is."""

from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim.rig import character_axes, map_joints, side_pairs, straight_travel
from gazeiga.anim.take import moving_joint, place_take, take_world
from gazeiga.formats.bvh_reader import load_bvh, parse_bvh, take_of
from gazeiga.render.bodies import DEFAULT_COLORS, CapsuleBody
from tests.static_root_bvh import WALK, static_root_walk

DURATION_S = 5.0
TAKES = Path(__file__).resolve().parents[1] / "data" / "takes"


@pytest.fixture(scope="module")
def takes():
    original, rewritten = take_of(load_bvh(WALK)), take_of(parse_bvh(static_root_walk(), "static-root.bvh"))
    return place_take(original, duration_s=DURATION_S), place_take(rewritten, duration_s=DURATION_S)


def _path_m(source) -> float:
    p = source.ground.position(np.linspace(0.0, DURATION_S, 200))
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def test_the_pelvis_places_and_follows_him(takes):
    original, rewritten = takes
    assert rewritten.skeleton.names[moving_joint(rewritten.take)] == "Hips"
    assert _path_m(original) > 3.0                                  # a real walk, not a 0 m path
    assert abs(_path_m(rewritten) / _path_m(original) - 1.0) < 0.03
    t = np.linspace(0.0, DURATION_S, 50)
    assert np.abs(rewritten.ground.position(t) - original.ground.position(t)).max() < 0.05
    assert np.abs(rewritten.ground.heading_deg(t) - original.ground.heading_deg(t)).max() < 3.0
    hips_a = original.sample(t).world()[:, 0, :3, 3]
    hips_b = rewritten.sample(t).world()[:, rewritten.skeleton.index("Hips"), :3, 3]
    assert np.abs(hips_a - hips_b).max() < 0.05


def test_no_capsule_hangs_from_the_static_root(takes):
    _, rewritten = takes
    body = CapsuleBody(rewritten.skeleton, rewritten.rig, rewritten.height_m, dict(DEFAULT_COLORS), rewritten.mover)
    assert "Reference" not in body.joints and "Hips" in body.joints
    motion = rewritten.sample(np.linspace(0.0, DURATION_S, 20))
    world = motion.world()
    spheres = body.pose(motion, world).spheres
    reach = np.linalg.norm(spheres[..., :3] - world[:, None, rewritten.skeleton.index("Hips"), :3, 3], axis=-1)
    assert reach.max() < 1.3                                        # every part on him, none back at the origin


def test_a_rounded_frame_time_starts_the_window_on_its_frame():
    take = take_of(parse_bvh(static_root_walk(3.0), "static-root.bvh"))
    assert take.frame_time_s == pytest.approx(0.0083333) and take.frame_time_s < 1.0 / 120.0
    source = place_take(take, duration_s=1.5, start_s=1.0)
    times = source.native_times(1.5)
    assert len(times) == 181 and times[0] == pytest.approx(0.0, abs=1e-4) and times[-1] == pytest.approx(1.5, abs=1e-4)
    assert list(source.frames_of(times[:2])) == [120, 121]


def _faces_apart_deg(original, rewritten, duration_s):
    """(forward, up): the median angles (deg) between the two takes' face axes in the scene."""
    t = np.linspace(0.0, duration_s, 40)
    axes = []
    for source in (original, rewritten):
        head = source.rig.index("head")
        axes.append(source.sample(t).world()[:, head, :3, :3] @ source.rig.look[head])
    cos = np.sum(axes[0] * axes[1], axis=1)                          # (T, 3): per column
    apart = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return float(np.median(apart[:, 2])), float(np.median(apart[:, 1]))


def test_the_face_points_near_the_original_takes_when_no_frame_tells(takes):
    """Bones along local x: neither the rest pose nor the chest's axes tell where the face is; the
    head's bone gives its up, his travel over the straight frames its forward (131_01 turns for most
    of the take: 16 of its 187 frames at 30 fps walk straight). Measured: forward 6.9 deg median from
    the original's face (was 8.9 with the head's own average against his trunk, 62 before that), up
    1.2 (was 3.2). The issue's ~3 deg is not met: in that straight second the original's face itself
    points 4-6 deg right of his travel, which no cue in the motion tells."""
    forward, up = _faces_apart_deg(*takes, DURATION_S)
    assert forward < 8.0 and up < 2.5


@pytest.mark.parametrize("name, forward_deg, up_deg", [
    ("cmu-max-131_02-metres.bvh", 3.0, 2.5),      # bent over, looking down ~70 deg: measured 1.9, 1.1
    ("cmu-daz-like-01_01.bvh", 7.0, 7.0),         # eyes, no head bone (up: level on average): 5.7, 5.8
    ("cmu-mb-01_01.bvh", 11.0, 2.0),              # hops; his face 8 deg right of his travel: 9.4, 0.6
])
def test_other_takes_rewritten_the_same_way_keep_their_face(name, forward_deg, up_deg):
    """The same rewrite of other conventions' takes (3 s each). Before: forward 49.4 / 11.1 / 11.1 deg,
    up 47.9 / 11.7 / 11.7."""
    path = TAKES / name
    original = take_of(load_bvh(path))
    rewritten = take_of(parse_bvh(static_root_walk(path=path), "static-root.bvh"))
    duration = min(original.duration_s, rewritten.duration_s)
    forward, up = _faces_apart_deg(place_take(original, duration_s=duration),
                                   place_take(rewritten, duration_s=duration), duration)
    assert forward < forward_deg and up < up_deg


def test_only_his_straight_stretch_gives_his_travel():
    """131_01 turns most of the take (his travel's heading sweeps 278 deg) and his head leads into the
    turns: only its straight second counts (62 of 744 frames at 120 fps, headings within 3 deg; over
    every walking frame the face would come out 6.7 deg to the other side)."""
    take = take_of(parse_bvh(static_root_walk(), "static-root.bvh"))
    world, sk = take_world(take), take.skeleton
    joints, _ = map_joints(sk)
    pelvis = world[:, moving_joint(take), :3, 3]
    travel = straight_travel(pelvis, character_axes(world, sk, joints, side_pairs(sk)),
                             world[:, joints["head"], :3, 3], take.frame_time_s)
    swept = np.unwrap(np.arctan2(*(pelvis[120:] - pelvis[:-120])[:, [0, 2]].T))
    assert np.degrees(np.ptp(swept)) > 180.0
    found = np.any(travel, axis=1)
    heading = np.degrees(np.arctan2(travel[found, 0], travel[found, 2]))
    assert 0.03 < found.mean() < 0.15 and np.ptp(heading) < 5.0
    assert np.all(np.diff(np.flatnonzero(found)) == 1)                 # one stretch
