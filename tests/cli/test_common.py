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


def test_the_library_says_what_is_needed_and_the_cli_names_the_command(tmp_path):
    """A library error carries its workflow need (`errors.Need`); the library's text names no command,
    the CLI's does."""
    from conftest import new_run
    from gazeiga.errors import RunError
    from gazeiga.formats.ballot_csv import FRESH
    from gazeiga.review.run import Run

    with pytest.raises(RunError) as e:
        Run(tmp_path / "nothing")
    assert e.value.need.step == "create-run" and "`gazeiga" not in str(e.value)
    assert str(e.value).endswith("not a gazeiga run (no journal.jsonl); create a run there first")
    result = invoke("status", tmp_path / "nothing", ok=False)
    assert result.exit_code == 1 and result.output.strip().endswith("create one with `gazeiga new`")

    run_dir = new_run(tmp_path)
    (tmp_path / "bad.csv").write_text("run,vote\n")
    result = invoke("ingest", run_dir, tmp_path / "bad.csv", ok=False)
    assert result.exit_code == 1 and "(get a fresh ballot with `gazeiga ballot RUN`)" in result.output
    assert FRESH.text not in result.output


def test_a_library_error_carries_its_options_and_the_cli_words_them(tmp_path):
    """`new --shifts 2` with a one-shift seed genome: the library names the setting (`errors.Option`), its own
    words are the bare name, and the CLI's are the option; a need is worded from its step, not found in the text."""
    from gazeiga.cli.common import worded
    from gazeiga.errors import Need, Option, RunError
    from gazeiga.review.create import RunOptions, create_run

    with pytest.raises(RunError) as e:
        create_run(tmp_path / "run", CROSSING, RunOptions(quorum="2", max_votes=3))
    assert e.value.options == ("max-votes", "quorum", "quorum", "max-votes")
    assert str(e.value).startswith("max-votes 3: a cap applies to quorum auto only") and "--" not in str(e.value)
    assert worded(e.value) == ("--max-votes 3: a cap applies to --quorum auto only; with --quorum 2 every match "
                               "takes 2 votes (leave out --max-votes)")
    result = invoke("new", tmp_path / "run", "--scene", CROSSING, "--quorum", "2", "--max-votes", "3", ok=False)
    assert result.exit_code == 1 and worded(e.value) in result.output and not (tmp_path / "run").exists()
    need = Need("advance", "close the round", "r")
    assert worded(RunError("every match is decided; ", need, " (close the round)")) == \
        "every match is decided; run `gazeiga advance` (close the round)"   # only the need's part is worded
    assert worded(RunError("a ", Option("gl"), " egl")) == "a --gl egl"
