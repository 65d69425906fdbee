"""gazeiga.render.overlay and .view: projecting into a view and drawing the operators' gaze line (numpy, no GL)."""

from __future__ import annotations

import numpy as np

from gazeiga.anim import geometry
from gazeiga.render.overlay import GAZE_RGB, draw_gaze, gaze_lines
from gazeiga.render.view import View

W, H = 160, 120
# A camera at z = 5 looking at the origin, focal 100 px, principal point at the frame's centre.
VIEW = View(geometry.look_at((0.0, 0.0, 5.0), (0.0, 0.0, 0.0))[None], 100.0, (W / 2, H / 2), (0, 0, W, H))


def drawn(frame: np.ndarray) -> np.ndarray:
    return (frame == GAZE_RGB).all(axis=-1)


def test_projection_of_known_points():
    uv, depth = VIEW.project(np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.0], [0.0, 0.0, 10.0]]), 0)
    np.testing.assert_allclose(uv[:2], [[80, 60], [100, 50]])                 # +x right, +y up (so v down)
    np.testing.assert_allclose(depth, [5.0, 5.0, -5.0])                       # the last one is behind it


def test_a_view_projects_with_the_pose_of_the_frame_asked_for():
    moving = View(np.stack([VIEW.poses[0], geometry.look_at((1.0, 0.0, 5.0), (1.0, 0.0, 0.0))]), 100.0,
                  (W / 2, H / 2), (0, 0, W, H))
    origin = np.zeros((1, 3))
    np.testing.assert_allclose(moving.project(origin, 0)[0], [[80, 60]])
    np.testing.assert_allclose(moving.project(origin, 1)[0], [[60, 60]])      # the camera moved 1 m right


def test_the_line_joins_the_projected_ends_and_marks_the_gaze_point():
    frame = np.zeros((H, W, 3), np.uint8)
    draw_gaze(frame, VIEW, 0, np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), 1)
    ys, xs = np.nonzero(drawn(frame))
    assert set(ys[xs < 95]) == {60} and xs.min() == 60 and xs.max() >= 100   # row 60 from x 60 to x 100
    assert drawn(frame)[59:62, 99:102].all()                                 # a dot on the gaze point


def test_the_line_is_clipped_to_the_views_rectangle_and_cut_at_the_near_plane():
    inset = View(VIEW.poses, 100.0, (W / 2, H / 2), (100, 70, 60, 50))
    frame = np.zeros((H, W, 3), np.uint8)
    draw_gaze(frame, inset, 0, np.array([[-3.0, -1.0, 0.0], [3.0, -1.0, 0.0]]), 2)   # row 80, x 20 to 140
    ys, xs = np.nonzero(drawn(frame))
    assert len(xs) and xs.min() == 100 and set(ys[xs < 130]) == {80, 81} and ys.min() >= 70   # in the rect only
    frame[:] = 0
    draw_gaze(frame, VIEW, 0, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 9.0]]), 1)   # to a point behind the camera
    ys, xs = np.nonzero(drawn(frame))
    assert len(xs) and not drawn(frame)[:, :70].any()                        # drawn up to where it leaves
    frame[:] = 0
    draw_gaze(frame, VIEW, 0, np.array([[0.0, 0.0, 6.0], [0.0, 1.0, 9.0]]), 1)   # all of it behind
    assert not drawn(frame).any()


def test_gaze_lines_run_from_between_the_eyes_while_the_gaze_has_weight():
    eyes = np.array([[[1.0, 2.0, 0.0], [3.0, 2.0, 0.0]]] * 3)
    point = np.array([[0.0, 0.0, 9.0]] * 3)
    segments, on = gaze_lines(eyes, point, np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(segments[0], [[2.0, 2.0, 0.0], [0.0, 0.0, 9.0]])
    assert on.tolist() == [False, True, True]
