"""Gaze curves CSV: one row per frame, the contract's columns, values equal to the controller's."""

from __future__ import annotations

import numpy as np

from gazeiga.anim.gaze import animate
from gazeiga.formats.curves_csv import COLUMNS, curves_table, write_curves

FPS = 10


def test_the_file_holds_the_controller_values_in_the_contract_order(tmp_path, scene, demo_genome):
    result = animate(scene, demo_genome, FPS)
    path = write_curves(tmp_path / "c.csv", result)
    header, *lines = path.read_text().splitlines()
    assert tuple(header.split(",")) == COLUMNS and len(COLUMNS) == 2 + 8 + 3 + 6 + 6
    table = np.array([[float(v) for v in line.split(",")] for line in lines])
    assert table.shape == (scene.n_frames(FPS), len(COLUMNS))
    col = {name: table[:, k] for k, name in enumerate(COLUMNS)}
    np.testing.assert_allclose(col["t"], result.times, atol=1e-6)
    np.testing.assert_allclose(col["weight"], result.weight, atol=1e-6)
    np.testing.assert_allclose(col["head_yaw"], result.angles_deg[:, 1, 0], atol=1e-6)
    np.testing.assert_allclose(col["eye_r_pitch"], result.angles_deg[:, 3, 1], atol=1e-6)
    np.testing.assert_allclose(np.stack([col["gaze_x"], col["gaze_y"], col["gaze_z"]], 1), result.gaze_point, atol=1e-6)
    forward = np.stack([col["eye_l_fx"], col["eye_l_fy"], col["eye_l_fz"]], 1)
    np.testing.assert_allclose(np.linalg.norm(forward, axis=1), 1.0, atol=1e-5)
    assert not any(v.startswith("-0.000000") for line in lines for v in line.split(","))


def test_the_table_is_the_file_without_rounding(scene, demo_genome):
    result = animate(scene, demo_genome, FPS)
    table = curves_table(result)
    assert table.shape == (len(result.times), len(COLUMNS))
    np.testing.assert_array_equal(table[:, 2:10], result.angles_deg.reshape(len(result.times), -1))
