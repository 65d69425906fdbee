import csv
import json

import click
import pytest
from click.testing import CliRunner

from conftest import CROSSING, DEMO_GENOME
from gazeiga.cli import cli
from gazeiga.cli.common import render_options
from gazeiga.formats.curves_csv import COLUMNS
from gazeiga.render.settings import RenderSettings


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.mark.parametrize("command", sorted(cli.commands))
def test_every_command_has_help_with_text(command):
    result = run(command, "--help")
    assert result.exit_code == 0 and "Usage: " in result.output and len(result.output.splitlines()) > 4


def test_preview_curves_needs_no_gl_and_matches_the_contract(tmp_path):
    out = tmp_path / "curves.csv"
    result = run("preview", "--scene", CROSSING, "--genome", DEMO_GENOME, "--curves", out, "--fps", 30)
    assert result.exit_code == 0, result.output
    rows = list(csv.reader(out.open()))
    assert tuple(rows[0]) == COLUMNS and len(rows) == 1 + 180
    assert COLUMNS[:10] == ("t", "weight", "chest_yaw", "chest_pitch", "head_yaw", "head_pitch",
                            "eye_l_yaw", "eye_l_pitch", "eye_r_yaw", "eye_r_pitch")
    assert float(rows[-1][0]) == pytest.approx(179 / 30, abs=1e-6)


def test_preview_without_an_output_is_a_usage_error():
    result = run("preview", "--scene", CROSSING, "--genome", DEMO_GENOME)
    assert result.exit_code == 2 and "nothing to do" in result.output


def test_bad_size_is_a_clear_error(tmp_path):
    result = run("preview", "--scene", CROSSING, "--genome", DEMO_GENOME, "--curves", tmp_path / "c.csv",
                 "--size", "big")
    assert result.exit_code == 2 and "WIDTHxHEIGHT" in result.output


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


@pytest.mark.parametrize("settings", [RenderSettings(), RenderSettings(width=96, height=64, fps=12, inset=False,
                                                                        gl="egl", overlay="gaze")])
def test_render_flags_of_a_farm_job_line_give_back_the_same_settings(settings):
    """RenderSettings.cli_args() (what `gazeiga jobs` prints) parsed by the shared render options of
    new, preview and render-clip."""
    @click.command()
    @render_options
    def echo(settings):
        click.echo(json.dumps(settings.to_dict()))

    result = CliRunner().invoke(echo, settings.cli_args(), catch_exceptions=False)
    assert RenderSettings.from_dict(json.loads(result.output)) == settings
    for command in ("new", "preview", "render-clip"):
        assert "--overlay [none|gaze]" in run(command, "--help").output
