"""`gazeiga simulate`."""

import pytest

from conftest import CROSSING, DEMO_GENOME, invoke


@pytest.mark.parametrize("engine", ["paper", "assisted"])
def test_simulate_reports_every_generation_and_writes_the_answer(tmp_path, engine):
    out = tmp_path / "answer.json"
    result = invoke("simulate", "--scene", CROSSING, "--ideal", DEMO_GENOME, "--generations", 2, "--engine", engine,
                 "-o", out)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].startswith("generation") and lines[1].split()[0] == "1" and lines[2].split()[0] == "2"
    invoke("preview", "--scene", CROSSING, "--genome", out, "--curves", tmp_path / "c.csv")


def test_simulate_with_a_panel_of_raters_replays_and_differs_from_one_rater():
    args = ("simulate", "--scene", CROSSING, "--ideal", DEMO_GENOME, "--generations", 3, "--engine", "assisted")
    panel = [invoke(*args, "--raters", 3).output for _ in range(2)]
    assert panel[0] == panel[1] and panel[0] != invoke(*args).output
    assert invoke(*args, "--raters", 0, ok=False).exit_code == 2
