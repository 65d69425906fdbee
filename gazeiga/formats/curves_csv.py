"""Per-frame gaze curves as a CSV table (`--curves`): plot or check the motion without GL."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from gazeiga.anim.gaze import CURVE_JOINTS, GazeResult
from gazeiga.fsio import atomic_write_text

ANGLE_COLUMNS = tuple(f"{j}_{a}" for j in CURVE_JOINTS for a in ("yaw", "pitch"))
COLUMNS = ("t", "weight", *ANGLE_COLUMNS, "gaze_x", "gaze_y", "gaze_z",
           "eye_l_x", "eye_l_y", "eye_l_z", "eye_r_x", "eye_r_y", "eye_r_z",
           "eye_l_fx", "eye_l_fy", "eye_l_fz", "eye_r_fx", "eye_r_fy", "eye_r_fz")


def curves_table(result: GazeResult) -> np.ndarray:
    """(T, len(COLUMNS)) array in COLUMNS order: angles in degrees, positions in metres (world, y up).
    The `0.0 +` turns -0.0 into 0.0 so the CSV does not show "-0.000000"."""
    n = len(result.times)
    return 0.0 + np.column_stack([result.times, result.weight, result.angles_deg.reshape(n, -1), result.gaze_point,
                            result.eye_position.reshape(n, -1), result.eye_forward.reshape(n, -1)])


def curves_csv(result: GazeResult) -> str:
    out = io.StringIO()
    np.savetxt(out, curves_table(result), delimiter=",", fmt="%.6f", header=",".join(COLUMNS), comments="")
    return out.getvalue()


def write_curves(path: str | Path, result: GazeResult) -> Path:
    atomic_write_text(path, curves_csv(result))
    return Path(path)
