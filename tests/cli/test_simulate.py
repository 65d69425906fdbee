"""`gazeiga simulate`."""

import pytest
from click.testing import CliRunner

from conftest import CROSSING, DEMO_GENOME
from gazeiga.cli import cli


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.mark.parametrize("engine", ["paper", "assisted"])
def test_simulate_reports_every_generation_and_writes_the_answer(tmp_path, engine):
    out = tmp_path / "answer.json"
    result = run("simulate", "--scene", CROSSING, "--ideal", DEMO_GENOME, "--generations", 2, "--engine", engine,
                 "-o", out)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].startswith("generation") and lines[1].split()[0] == "1" and lines[2].split()[0] == "2"
    assert run("preview", "--scene", CROSSING, "--genome", out, "--curves", tmp_path / "c.csv").exit_code == 0


def test_simulate_with_a_panel_of_raters_replays_and_differs_from_one_rater():
    args = ("simulate", "--scene", CROSSING, "--ideal", DEMO_GENOME, "--generations", 3, "--engine", "assisted")
    panel = [run(*args, "--raters", 3).output for _ in range(2)]
    assert panel[0] == panel[1] and panel[0] != run(*args).output
    assert run(*args, "--raters", 0).exit_code == 2
