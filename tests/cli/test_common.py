"""What every command shares: help texts, the render options."""

import json

import click
import pytest
from click.testing import CliRunner

from conftest import CROSSING, DEMO_GENOME, invoke
from gazeiga.cli import cli
from gazeiga.cli.common import render_options
from gazeiga.render.settings import RenderSettings


@pytest.mark.parametrize("command", sorted(cli.commands))
def test_every_command_has_help_with_text(command):
    result = invoke(command, "--help")
    assert result.exit_code == 0 and "Usage: " in result.output and len(result.output.splitlines()) > 4


def test_bad_size_is_a_clear_error(tmp_path):
    result = invoke("preview", "--scene", CROSSING, "--genome", DEMO_GENOME, "--curves", tmp_path / "c.csv",
                    "--size", "big", ok=False)
    assert result.exit_code == 2 and "WIDTHxHEIGHT" in result.output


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
        assert "--overlay [none|gaze]" in invoke(command, "--help").output
