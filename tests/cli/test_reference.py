"""The command reference in README.md and docs/commands.md is what the commands' --help prints."""

import pytest
from click.testing import CliRunner

from conftest import ROOT
from gazeiga.cli import cli, reference


def test_readme_lists_every_command_as_its_help_says():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert reference.readme_with_commands(readme) == readme, "run `make docs`: a --help text changed"
    for name in cli.commands:
        assert f"docs/commands.md#gazeiga-{name})" in readme


def test_commands_page_is_what_make_docs_writes():
    page = (ROOT / "docs" / "commands.md").read_text(encoding="utf-8")
    assert reference.commands_page() == page, "run `make docs`: a --help text changed"


@pytest.mark.parametrize("name", sorted(cli.commands))
def test_commands_page_shows_each_command_help_as_the_command_prints_it(name):
    printed = CliRunner().invoke(cli, [name, "--help"], prog_name="gazeiga", terminal_width=reference.WIDTH)
    assert printed.exit_code == 0
    page = (ROOT / "docs" / "commands.md").read_text(encoding="utf-8")
    assert f"### gazeiga {name}\n\n```\n{printed.output}```" in page


def test_a_changed_help_text_makes_the_readme_out_of_date(monkeypatch):
    monkeypatch.setattr(cli.commands["status"], "help", "Something else entirely.")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert reference.readme_with_commands(readme) != readme
