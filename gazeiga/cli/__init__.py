"""The `gazeiga` command: parse options, call the library, print. Domain errors become one line + exit 1.

One module per group of commands; each registers its commands on `cli`.
"""

from __future__ import annotations

import os

# One BLAS thread, set before numpy loads: the assisted engine's matrices are small (one thread was ~15x
# faster than many on a busy 2-core machine), and its floating-point results then do not depend on how
# many cores the machine that breeds has, so a run replays bit for bit on another head node too.
for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

from gazeiga.cli import character, clip, motion, run, serve, shot, simulate, votes  # noqa: E402, F401 - registers the commands
from gazeiga.cli.common import cli  # noqa: E402


def main():
    cli(prog_name="gazeiga")


__all__ = ["cli", "main"]
