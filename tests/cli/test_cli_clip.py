"""`gazeiga preview` (and the curves it writes without GL)."""

import csv

import pytest

from conftest import CROSSING, DEMO_GENOME, invoke
from gazeiga.formats.curves_csv import COLUMNS


def test_preview_curves_needs_no_gl_and_matches_the_contract(tmp_path):
    out = tmp_path / "curves.csv"
    result = invoke("preview", "--scene", CROSSING, "--genome", DEMO_GENOME, "--curves", out, "--fps", 30)
    assert result.exit_code == 0, result.output
    rows = list(csv.reader(out.open()))
    assert tuple(rows[0]) == COLUMNS and len(rows) == 1 + 180
    assert COLUMNS[:10] == ("t", "weight", "chest_yaw", "chest_pitch", "head_yaw", "head_pitch",
                            "eye_l_yaw", "eye_l_pitch", "eye_r_yaw", "eye_r_pitch")
    assert float(rows[-1][0]) == pytest.approx(179 / 30, abs=1e-6)


def test_preview_without_an_output_is_a_usage_error():
    result = invoke("preview", "--scene", CROSSING, "--genome", DEMO_GENOME, ok=False)
    assert result.exit_code == 2 and "nothing to do" in result.output
