"""The command reference in README.md and docs/commands.md, made from the commands' own --help texts,
so the two can never say something the commands do not. `make docs` rewrites them; a test fails when
they differ from what this module makes (a --help text changed and the docs were not rewritten).

    python -m gazeiga.cli.reference           # rewrite README.md's command list and docs/commands.md
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import click

from gazeiga.cli import cli
from gazeiga.fsio import atomic_write_text

WIDTH = 100  # the width the help texts are wrapped to, whatever the terminal that runs `make docs`
# The groups of commands in the order a user meets them: one module of gazeiga/cli per group.
GROUPS = (("gazeiga.cli.run", "Running a study"), ("gazeiga.cli.votes", "Rating"),
          ("gazeiga.cli.clip", "Single clips"), ("gazeiga.cli.motion", "Motion takes (BVH)"),
          ("gazeiga.cli.character", "Characters (glTF)"), ("gazeiga.cli.shot", "Your own shot (a set in glTF)"),
          ("gazeiga.cli.simulate", "Simulated raters"))
BEGIN = "<!-- commands: made by `make docs` from the --help texts; change those, not this list -->"
END = "<!-- end of commands -->"


def _contexts() -> tuple:
    """The group's context and each command's, as `gazeiga CMD --help` makes them."""
    root = cli.make_context("gazeiga", [], resilient_parsing=True, terminal_width=WIDTH, max_content_width=WIDTH)
    return root, [cmd.make_context(name, [], parent=root, resilient_parsing=True) for name, cmd in cli.commands.items()]


def _grouped(contexts: list) -> list:
    """(group title, [contexts]) in the order of GROUPS; a command of another module comes last."""
    order = {module: i for i, (module, _) in enumerate(GROUPS)}
    titles = dict(GROUPS) | {None: "Other commands"}
    keyed = sorted(contexts, key=lambda c: order.get(c.command.callback.__module__, len(order)))
    groups: dict = {}
    for c in keyed:
        module = c.command.callback.__module__
        groups.setdefault(titles.get(module, titles[None]), []).append(c)
    return list(groups.items())


def _usage(ctx: click.Context) -> str:
    return " ".join([ctx.command_path, *ctx.command.collect_usage_pieces(ctx)]).replace(" [OPTIONS]", "")


def command_list() -> str:
    """README.md's command list: one row per command, its usage and the first sentence of its help."""
    _, contexts = _contexts()
    lines = [BEGIN, "", "| command | what it does |", "| --- | --- |"]
    for title, group in _grouped(contexts):
        lines += [f"| **{title}** | |"]
        lines += [f"| [`{_usage(c)}`](docs/commands.md#{_anchor(c)}) | {c.command.get_short_help_str(limit=400)} |"
                  for c in group]
    return "\n".join(lines + ["", END])


def commands_page() -> str:
    """docs/commands.md: the --help text of the group and of every command."""
    root, contexts = _contexts()
    parts = ["# Commands", "", "Every command's `--help`, as it prints it (made by `make docs`; the README "
             "lists them).", "", "```", root.get_help(), "```"]
    for title, group in _grouped(contexts):
        parts += ["", f"## {title}"]
        for c in group:
            parts += ["", f"### {c.command_path}", "", "```", c.get_help(), "```"]
    return "\n".join(parts) + "\n"


def _anchor(ctx: click.Context) -> str:
    """The anchor GitHub gives the heading `### gazeiga NAME`."""
    return re.sub(r"[^a-z0-9 -]", "", ctx.command_path.lower()).replace(" ", "-")


def readme_with_commands(readme: str) -> str:
    """README.md's text with its command list replaced by a fresh one."""
    start, end = readme.index(BEGIN), readme.index(END) + len(END)
    return readme[:start] + command_list() + readme[end:]


def main(root: Path) -> None:
    readme = root / "README.md"
    atomic_write_text(readme, readme_with_commands(readme.read_text(encoding="utf-8")))
    atomic_write_text(root / "docs" / "commands.md", commands_page())


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path.cwd())
