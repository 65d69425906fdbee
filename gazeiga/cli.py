"""The `gazeiga` command: parse options, call the library, print. Domain errors become one line + exit 1."""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import click

from gazeiga.errors import GazeigaError


def user_errors(fn):
    """Turn every GazeigaError into click's one-line 'Error: ...' with exit status 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except GazeigaError as e:
            raise click.ClickException(str(e)) from None

    return wrapper


def parse_size(ctx, param, value: str):
    try:
        w, h = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"{value!r} is not WIDTHxHEIGHT, e.g. 480x360") from None
    return w, h


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="gazeiga")
def cli():
    """gazeiga: tune character gaze behaviour by comparing clips side by side (an interactive GA).

    \b
    Quick start:
      gazeiga preview --scene scenes/crossing.toml --genome scenes/demo-genome.json -o renders/demo.mp4
    """


def scene_genome_options(fn):
    fn = click.option("--genome", "genome_path", required=True, type=click.Path(dir_okay=False),
                      help="Genome JSON (DESIGN section 4).")(fn)
    fn = click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False),
                      help="Scene TOML, e.g. scenes/crossing.toml.")(fn)
    return fn


def render_options(fn):
    fn = click.option("--gl", type=click.Choice(["osmesa", "egl"]), default="osmesa", show_default=True,
                      help="OpenGL backend for headless rendering.")(fn)
    fn = click.option("--no-inset", is_flag=True, help="Leave out the face close-up inset.")(fn)
    fn = click.option("--fps", type=click.IntRange(1, 120), default=30, show_default=True)(fn)
    fn = click.option("--size", default="480x360", show_default=True, callback=parse_size,
                      help="Clip size WIDTHxHEIGHT (even numbers).")(fn)
    return fn


def _clip(scene_path, genome_path, out, curves, size, fps, no_inset, gl):
    from gazeiga import api

    if out is None and curves is None:
        raise click.UsageError("nothing to do: give -o OUT.mp4, --curves CURVES.csv, or both")
    written = api.preview(scene_path, genome_path, out=out, curves=curves, size=size, fps=fps,
                          inset=not no_inset, gl=gl)
    for path in written:
        click.echo(f"wrote {path}")


@cli.command()
@scene_genome_options
@click.option("-o", "--out", type=click.Path(dir_okay=False), help="MP4 to write.")
@click.option("--curves", type=click.Path(dir_okay=False), help="Per-frame gaze curves CSV (no GL needed).")
@render_options
@user_errors
def preview(scene_path, genome_path, out, curves, size, fps, no_inset, gl):
    """Render one hand-set genome (the paper's HAND condition).

    \b
    Example:
      gazeiga preview --scene scenes/crossing.toml --genome scenes/demo-genome.json \\
          -o renders/demo.mp4 --curves renders/demo.csv
    """
    _clip(scene_path, genome_path, out, curves, size, fps, no_inset, gl)


@cli.command("render-clip")
@scene_genome_options
@click.option("-o", "--out", required=True, type=click.Path(dir_okay=False), help="MP4 to write (atomically).")
@click.option("--curves", type=click.Path(dir_okay=False), help="Also write the per-frame gaze curves CSV.")
@render_options
@user_errors
def render_clip(scene_path, genome_path, out, curves, size, fps, no_inset, gl):
    """Render one clip: a single render-farm job (the file appears only when complete).

    \b
    Example:
      gazeiga render-clip --scene scenes/crossing.toml --genome g.json -o clips/abc.mp4
    """
    _clip(scene_path, genome_path, out, curves, size, fps, no_inset, gl)


def main():
    cli(prog_name="gazeiga")


if __name__ == "__main__":
    sys.exit(main())
