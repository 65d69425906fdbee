"""One clip outside any run: `preview` (a hand-set genome, the paper's HAND) and `render-clip` (one
render-farm job)."""

from __future__ import annotations

import os
from pathlib import Path

import click

from gazeiga.cli.common import cli, render_options, shifts_option, user_errors


def scene_genome_options(fn):
    fn = shifts_option("The genome must hold this many gaze shifts [default: as many as it has].", default=None)(fn)
    fn = click.option("--genome", "genome_path", required=True, type=click.Path(dir_okay=False),
                      help="Genome JSON (see the README, 'Genome JSON'): one gaze shift, or a 'shifts' list.")(fn)
    fn = click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False),
                      help="Scene TOML, e.g. scenes/crossing.toml.")(fn)
    return fn


def _stills_option(ctx, param, value):
    """--stills 1.0,3.0 -> (1.0, 3.0)."""
    if value is None:
        return None
    try:
        times = tuple(float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"{value!r} is not a list of times in seconds, e.g. 1.0,3.0") from None
    if not times or len(times) > 16 or any(t != t for t in times):
        raise click.BadParameter(f"{value!r}: give 1 to 16 times in seconds, e.g. 1.0,3.0")
    return times


def _clip(scene_path, genome_path, shifts, out, curves, settings, bvh=None, stills=None, gltf=None):
    from gazeiga.anim.placed import place
    from gazeiga.formats.genome_json import load_genome
    from gazeiga.formats.scene_toml import load_scene
    from gazeiga.ga.space import GenomeSpace
    from gazeiga.render.clip import preview

    if out is None and curves is None and bvh is None and gltf is None:
        raise click.UsageError("nothing to do: give -o OUT.mp4, --curves CURVES.csv, --bvh OUT.bvh, --gltf OUT.glb, "
                               "or several")
    if stills is not None and (out is None or not str(out).lower().endswith(".png")):
        raise click.UsageError("--stills writes one PNG: give -o FRAMES.png with it")
    if bvh is not None and not str(bvh).lower().endswith(".bvh"):
        raise click.UsageError(f"--bvh {bvh}: give a file name ending in .bvh")
    if gltf is not None and not str(gltf).lower().endswith(".glb"):
        raise click.UsageError(f"--gltf {gltf}: give a file name ending in .glb")
    if stills is None and out is not None and not str(out).lower().endswith(".mp4"):
        raise click.UsageError(f"-o {out}: the clip is an H.264 MP4; give a file name ending in .mp4 "
                               "(or --stills T1,T2 -o frames.png for stills)")
    if out is not None and curves not in (None, "-") and os.path.realpath(out) == os.path.realpath(curves):
        raise click.UsageError(f"-o and --curves are the same file ({out}); give the curves CSV a name of its own")
    from gazeiga.formats.registry import result_format

    scene = place(load_scene(scene_path))
    for path in (p for p in (bvh, gltf) if p is not None):
        result_format(path, scene)   # before anything is written: a man without a mesh has no .glb
    genome = load_genome(genome_path, GenomeSpace.from_scene(scene), shifts=shifts)
    to_stdout = curves == "-"
    if to_stdout:  # the CSV is the command's output; what it wrote is said on stderr
        from gazeiga.anim.gaze import animate
        from gazeiga.formats.curves_csv import curves_csv

        click.echo(curves_csv(animate(scene, genome, settings.fps)), nl=False)
    written = preview(scene, genome, settings, out=None if stills else out, curves=None if to_stdout else curves)
    if stills is not None:
        from gazeiga.anim.gaze import animate

        gaze = animate(scene, genome, settings.fps)
        written.append(_write_stills(scene, gaze, settings, stills, out))
    for path in written:
        click.echo(f"wrote {path}", err=to_stdout)
    if stills is not None:       # the scene's framing over the whole clip and in this genome's keep phases
        from gazeiga.render.stills import framing_lines

        for line in framing_lines(scene, settings, gaze, genome):
            click.echo(line, err=to_stdout)
    for path in (p for p in (bvh, gltf) if p is not None):
        _write_result(scene, genome, settings.fps, path, to_stdout)
    if gltf is not None and scene.set is not None:      # the shot too: the set with him and his gaze in it
        from gazeiga.formats.registry import SHOT_RESULT

        shot = Path(gltf).with_name(Path(gltf).name[:-len(".glb")] + SHOT_RESULT.suffix)
        _write_result(scene, genome, settings.fps, shot, to_stdout, SHOT_RESULT)


def _write_stills(scene, gaze, settings, times, out):
    from gazeiga.render.stills import write_stills

    return write_stills(scene, gaze.motion, settings, times, out, gaze=gaze)


def _write_result(scene, genome, fps, path, to_stderr: bool, fmt=None):
    from gazeiga.formats.registry import result_format
    from gazeiga.fsio import atomic_write_bytes, atomic_write_text

    data, notes = (fmt or result_format(path, scene)).result(scene, genome, fps)
    (atomic_write_text if isinstance(data, str) else atomic_write_bytes)(path, data)
    click.echo(f"wrote {path}", err=to_stderr)
    for note in notes:
        click.echo(f"note: {note}", err=to_stderr)


@cli.command()
@scene_genome_options
@click.option("-o", "--out", type=click.Path(dir_okay=False), help="MP4 to write (a PNG with --stills).")
@click.option("--curves", type=click.Path(dir_okay=False, allow_dash=True),
              help="Per-frame gaze curves CSV (no GL needed; - for standard output).")
@click.option("--bvh", type=click.Path(dir_okay=False),
              help="Also export the result as BVH: a take's own skeleton with the gaze on its mapped joints "
                   "(or gazeiga's man for the procedural walk).")
@click.option("--gltf", type=click.Path(dir_okay=False),
              help="Also export a mesh character's own GLB with the gaze added as one animation (and, when the "
                   "scene has a [set], the shot beside it: OUT-shot.glb, the set with him and his gaze in it).")
@click.option("--stills", callback=_stills_option, metavar="T1,T2,...",
              help="Write the frames at these times (s) as one PNG to -o, instead of a clip: to check a framing.")
@render_options
@user_errors
def preview(scene_path, genome_path, shifts, out, curves, bvh, gltf, stills, settings):
    """Render one hand-set genome (the paper's HAND condition), one gaze shift or a sequence.

    \b
    Examples:
      gazeiga preview --scene scenes/crossing.toml --genome scenes/demo-genome.json \\
          -o renders/demo.mp4 --curves renders/demo.csv
      gazeiga preview --scene scenes/mocap-walk.toml --genome scenes/demo-genome.json \\
          --stills 1.0,3.0 -o frames.png --bvh renders/hand.bvh
      gazeiga preview --scene scenes/crossing.toml --genome scenes/demo-sequence.json \\
          --shifts 2 -o renders/sequence.mp4
      gazeiga preview --scene scenes/character.toml --genome scenes/demo-genome.json \\
          --curves renders/hand.csv --gltf renders/hand.glb
    """
    _clip(scene_path, genome_path, shifts, out, curves, settings, bvh, stills, gltf)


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
