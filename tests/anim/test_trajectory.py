"""Trajectory: keyframed paths, linear between keyframes, box-filtered so speed is continuous."""

from __future__ import annotations

import numpy as np

from gazeiga.anim.trajectory import Trajectory

WALK = Trajectory.build([0.0, 2.0, 4.0, 6.0], [[0, 0, 0], [0, 0, 2.8], [0, 0, 2.8], [0, 0, 8.4]],
                        [0.0, 0.0, 0.0, 90.0], smoothing_s=0.3)


def test_without_smoothing_it_interpolates_the_keyframes_linearly():
    car = Trajectory.build([0.0, 4.0], [[-20, 0, 5], [20, 0, 5]], [90.0, 90.0])
    np.testing.assert_allclose(car.position([0.0, 1.0, 4.0, 9.0]), [[-20, 0, 5], [-10, 0, 5], [20, 0, 5], [20, 0, 5]])
    np.testing.assert_allclose(car.speed([1.0, 3.0]), [10.0, 10.0])
    np.testing.assert_allclose(car.distance([0.0, 2.0, 4.0]), [0.0, 20.0, 40.0])


def test_a_constant_speed_segment_keeps_its_exact_position_when_smoothed():
    car = Trajectory.build([0.0, 6.0], [[-30, 0, 5], [30, 0, 5]], [90.0, 90.0], smoothing_s=0.5)
    np.testing.assert_allclose(car.position([1.0, 3.0, 5.0])[:, 0], [-20.0, 0.0, 20.0], atol=1e-12)


def test_smoothing_makes_speed_continuous_into_and_out_of_a_pause():
    t = np.linspace(0.0, 6.0, 6001)
    speed = WALK.speed(t)
    assert np.abs(np.diff(speed)).max() < 0.01          # no step anywhere (1 ms samples)
    assert speed[np.searchsorted(t, 3.0)] == 0.0         # at rest mid-pause
    assert 1.3 < speed[np.searchsorted(t, 1.0)] < 1.5    # walking 1.4 m/s before it
    np.testing.assert_allclose(np.gradient(WALK.distance(t), t)[100:-100], speed[100:-100], atol=2e-3)


def test_headings_unwrap_and_transforms_face_the_heading():
    turn = Trajectory.build([0.0, 1.0], [[0, 0, 0], [0, 0, 0]], [350.0, 10.0])
    assert turn.heading_deg([0.5])[0] == 360.0           # the short way round, not through 180
    pose = WALK.transforms([5.9])[0]
    np.testing.assert_allclose(pose[:3, 3], WALK.position([5.9])[0])
    forward = pose[:3, 2]
    heading = np.radians(WALK.heading_deg([5.9])[0])
    np.testing.assert_allclose(forward, [np.sin(heading), 0.0, np.cos(heading)], atol=1e-12)
