"""One clip outside any run: `preview` (a hand-set genome, the paper's HAND) and `render-clip` (one
render-farm job)."""

from __future__ import annotations

import os

import click

from gazeiga.cli.common import cli, render_options, shifts_option, user_errors


def scene_genome_options(fn):
    fn = shifts_option("The genome must hold this many gaze shifts [default: as many as it has].", default=None)(fn)
    fn = click.option("--genome", "genome_path", required=True, type=click.Path(dir_okay=False),
                      help="Genome JSON (see the README, 'Genome JSON'): one gaze shift, or a 'shifts' list.")(fn)
    fn = click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False),
                      help="Scene TOML, e.g. scenes/crossing.toml.")(fn)
    return fn


def _clip(scene_path, genome_path, shifts, out, curves, settings):
    from gazeiga.formats.genome_json import load_genome
    from gazeiga.formats.scene_toml import load_scene
    from gazeiga.ga.space import GenomeSpace
    from gazeiga.render.clip import preview

    if out is None and curves is None:
        raise click.UsageError("nothing to do: give -o OUT.mp4, --curves CURVES.csv, or both")
    if out is not None and not str(out).lower().endswith(".mp4"):
        raise click.UsageError(f"-o {out}: the clip is an H.264 MP4; give a file name ending in .mp4")
    if out is not None and curves not in (None, "-") and os.path.realpath(out) == os.path.realpath(curves):
        raise click.UsageError(f"-o and --curves are the same file ({out}); give the curves CSV a name of its own")
    scene = load_scene(scene_path)
    genome = load_genome(genome_path, GenomeSpace.from_scene(scene), shifts=shifts)
    to_stdout = curves == "-"
    if to_stdout:  # the CSV is the command's output; what it wrote is said on stderr
        from gazeiga.anim.gaze import animate
        from gazeiga.formats.curves_csv import curves_csv

        click.echo(curves_csv(animate(scene, genome, settings.fps)), nl=False)
    for path in preview(scene, genome, settings, out=out, curves=None if to_stdout else curves):
        click.echo(f"wrote {path}", err=to_stdout)


@cli.command()
@scene_genome_options
@click.option("-o", "--out", type=click.Path(dir_okay=False), help="MP4 to write.")
@click.option("--curves", type=click.Path(dir_okay=False, allow_dash=True),
              help="Per-frame gaze curves CSV (no GL needed; - for standard output).")
@render_options
@user_errors
def preview(scene_path, genome_path, shifts, out, curves, settings):
    """Render one hand-set genome (the paper's HAND condition), one gaze shift or a sequence.

    \b
    Example:
      gazeiga preview --scene scenes/crossing.toml --genome scenes/demo-genome.json \\
          -o renders/demo.mp4 --curves renders/demo.csv
      gazeiga preview --scene scenes/crossing.toml --genome scenes/demo-sequence.json \\
          --shifts 2 -o renders/sequence.mp4
    """
    _clip(scene_path, genome_path, shifts, out, curves, settings)


@cli.command("render-clip")
@scene_genome_options
@click.option("-o", "--out", required=True, type=click.Path(dir_okay=False), help="MP4 to write (atomically).")
@click.option("--curves", type=click.Path(dir_okay=False, allow_dash=True),
              help="Also write the per-frame gaze curves CSV (- for standard output).")
@render_options
@user_errors
def render_clip(scene_path, genome_path, shifts, out, curves, settings):
    """Render one clip: a single render-farm job (the file appears only when complete).

    \b
    Example:
      gazeiga render-clip --scene scenes/crossing.toml --genome g.json -o clips/abc.mp4
    """
    _clip(scene_path, genome_path, shifts, out, curves, settings)
