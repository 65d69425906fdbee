"""The `gazeiga` command: parse options, call the library, print. Domain errors become one line + exit 1.

One module per group of commands; each registers its commands on `cli`.
"""

from __future__ import annotations

from gazeiga.cli import clip, run, simulate, votes  # noqa: F401 - registers the commands
from gazeiga.cli.common import cli


def main():
    cli(prog_name="gazeiga")


__all__ = ["cli", "main"]
