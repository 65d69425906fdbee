"""What every command shares: the group, one-line errors, shared options, progress bars."""

from __future__ import annotations

import functools
import re
import shlex
import sys

import click

from gazeiga.errors import GazeigaError, Need, Option, RenderError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="gazeiga")
def cli():
    """gazeiga: tune character gaze behaviour by comparing clips side by side (an interactive GA).

    \b
    Quick start:
      gazeiga new renders/trial --scene scenes/crossing.toml --seed 7
      gazeiga status renders/trial
    """


# How the CLI words each workflow step a library error needs (`errors.Need`): the command to run.
NEXT_STEPS = {
    "render": "run `gazeiga render {run}` first",
    "vote-and-advance": "vote and `gazeiga advance` first",
    "advance": "run `gazeiga advance`",
    "advance-to-open": "run `gazeiga advance` to open the next one",
    "see-export": "see its export/ folder (or `gazeiga export`)",
    "vote-again": "run `gazeiga vote` again",
    "ballot-for-rater": "{text} (`gazeiga ballot --rater`)",
    "new-folder": "e.g. `gazeiga new renders/trial --scene ...`",
    "create-run": "create one with `gazeiga new`",
    "set-aside": "run any command that changes the run (e.g. `gazeiga advance`) to set it aside",
    "fresh-ballot": "get a fresh ballot with `gazeiga ballot RUN`",
}


def worded(error: GazeigaError) -> str:
    """The error's message, each setting it names as the option that gives it, a workflow need as the
    command that meets it."""
    return error.worded(cli_words)


def cli_words(part: Need | Option) -> str:
    """How the CLI words a part of a library message: an option as `--name`, a need as its command."""
    if isinstance(part, Option):
        return f"--{part.name}"
    if part.step in NEXT_STEPS:
        return NEXT_STEPS[part.step].format(run=shlex.quote(part.run), text=part.text)
    return part.text


def user_errors(fn):
    """Turn every GazeigaError into click's one-line 'Error: ...' with exit status 1. An OSError the
    library did not word (it words those of every file it writes or is handed) is worded here."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except GazeigaError as e:
            raise click.ClickException(worded(e)) from None
        except BrokenPipeError as e:
            if e.filename is None:  # standard output's reader left (`gazeiga status RUN | head -1`):
                raise               # click exits with status 1 and says nothing to nobody
            raise click.ClickException(_os_error(e)) from None
        except OSError as e:
            raise click.ClickException(_os_error(e)) from None

    return wrapper


def _os_error(e: OSError) -> str:
    from gazeiga.fsio import os_error_message

    return os_error_message(e.filename or "gazeiga", e)


def parse_size(ctx, param, value: str):
    try:
        w, h = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"{value!r} is not WIDTHxHEIGHT, e.g. 480x360") from None
    return w, h


def render_options(fn):
    """--size, --fps, --no-inset, --gl, --overlay, handed to the command as one `settings: RenderSettings`."""

    @functools.wraps(fn)
    def wrapper(*args, size, fps, no_inset, gl, overlay, **kwargs):
        from gazeiga.render.settings import RenderSettings

        try:
            settings = RenderSettings(width=size[0], height=size[1], fps=fps, inset=not no_inset, gl=gl,
                                      overlay=overlay)
        except RenderError as e:
            raise click.BadParameter(str(e), param_hint="--size/--fps") from None
        return fn(*args, settings=settings, **kwargs)

    wrapper = click.option("--overlay", type=click.Choice(["none", "gaze"]), default="none", show_default=True,
                           help="gaze: draw a line from his eyes to the gaze point, for operators checking "
                                "the controller (raters should see clips without it).")(wrapper)
    wrapper = click.option("--gl", type=click.Choice(["osmesa", "egl"]), default="osmesa", show_default=True,
                           help="OpenGL backend for headless rendering (egl: GPUs, Mesa >= 25.1).")(wrapper)
    wrapper = click.option("--no-inset", is_flag=True, help="Leave out the face close-up.")(wrapper)
    wrapper = click.option("--fps", type=click.IntRange(1, 120), default=30, show_default=True,
                           help="Frames per second of the clips.")(wrapper)
    wrapper = click.option("--size", default="480x360", show_default=True, callback=parse_size,
                           help="Clip size WIDTHxHEIGHT in pixels (even numbers, 32..4096).")(wrapper)
    return wrapper


def farm_options(fn):
    """--workers, --dask, --silent, handed to the command as one `farm: gazeiga.farm.Farm` whose progress
    is a `Progress` bar (the command closes it)."""
    fn = _one_farm(fn)
    fn = click.option("--silent", is_flag=True, help="No progress bar.")(fn)
    fn = click.option("--dask", envvar="GAZEIGA_DASK", metavar="tcp://HOST:8786", callback=_dask_address,
                      help="Send render jobs to a Dask scheduler (env GAZEIGA_DASK) instead of local processes.")(fn)
    fn = click.option("--workers", type=click.IntRange(1, 256), help="Local render processes [default: CPU count].")(fn)
    return fn


_DASK_ADDRESS = re.compile(r"^(tcp|tls)://[^\s:/]+:\d{1,5}$")


def _dask_address(ctx, param, value):
    """A scheduler address `tcp://HOST:PORT` (or tls://); anything else is refused before any connection."""
    if value is None:
        return None
    if not _DASK_ADDRESS.match(value):
        raise click.BadParameter(f"{value!r} is not a Dask scheduler address; give tcp://HOST:PORT, "
                                 "e.g. tcp://127.0.0.1:8786 (what `dask scheduler` prints)")
    return value


def _one_farm(fn):
    """--workers and --dask are alternatives: both on the command line is an error; --workers beats a
    GAZEIGA_DASK set in the environment."""

    @functools.wraps(fn)
    def wrapper(*args, workers, dask, silent, **kwargs):
        from gazeiga.farm import Farm

        if workers is not None and dask is not None:
            if click.get_current_context().get_parameter_source("dask").name == "ENVIRONMENT":
                dask = None
            else:
                raise click.UsageError("--workers is for local processes and --dask for a scheduler: give one of them")
        return fn(*args, farm=Farm(workers, dask, Progress("rendering clips", silent)), **kwargs)

    return wrapper


def shifts_option(text: str, default: int | None = 1):
    """--shifts K: gaze shifts a clip holds (1 to MAX_SHIFTS; a number outside is a usage error)."""
    from gazeiga.anim.genome import MAX_SHIFTS

    return click.option("--shifts", type=click.IntRange(1, MAX_SHIFTS), default=default, show_default=default is not None,
                        help=text)


def seed_option(text: str):
    """--seed N: the seed of every random draw (a whole number >= 0)."""
    return click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True, help=text)


def generations_option(text: str):
    """--generations G: rated generations (1 to 100; the paper's 10)."""
    return click.option("--generations", type=click.IntRange(1, 100), default=10, show_default=True, help=text)


def engine_option(text: str):
    """--engine NAME: one of the engines listed in `ga.evolution.ENGINES` (default the paper's)."""
    from gazeiga.ga.evolution import ENGINES

    return click.option("--engine", type=click.Choice(list(ENGINES)), default="paper", show_default=True, help=text)


def run_argument(fn):
    return click.argument("run_dir", metavar="RUN", type=click.Path(file_okay=False))(fn)


def open_run(run_dir):
    """The run, with any warning of its journal (e.g. a torn last line) printed to stderr."""
    from gazeiga.review.run import Run

    run = Run(run_dir)
    for warning in run.warnings:
        click.echo(f"warning: {warning}", err=True)
    return run


class Progress:
    """A click progress bar created on the first report (the total is known only then)."""

    def __init__(self, label: str, silent: bool):
        self.label, self.silent, self.bar, self.done = label, silent, None, 0

    def __call__(self, done: int, total: int) -> None:
        if self.silent or total == 0:
            return
        if self.bar is None:
            self.bar = click.progressbar(length=total, label=self.label, file=sys.stderr)
            self.bar.__enter__()
        self.bar.update(done - self.done)
        self.done = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


def plural(n: int, word: str) -> str:
    """`1 vote`, `2 votes`, `1 match`, `2 matches`."""
    return f"{n} {word}" if n == 1 else f"{n} {word}{'es' if word.endswith(('s', 'sh', 'ch', 'x')) else 's'}"
