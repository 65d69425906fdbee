"""`gazeiga shot FILE.glb`: what gazeiga finds in a shot's set (nodes, animations, cameras, size, units, what it
ignores), and a starter scene around it (`--scene-out`)."""

from __future__ import annotations

import os
from pathlib import Path

import click

from gazeiga.cli.common import cli, user_errors


@cli.command()
@click.argument("set_file", type=click.Path(dir_okay=False))
@click.option("--scene-out", type=click.Path(dir_okay=False), default=None,
              help="Also write a starter scene TOML there: [set] this file, its camera, a man standing in its view "
                   "and every node its animations move as a [[target]] node = ... (edit it, then `gazeiga new`).")
@user_errors
def shot(set_file, scene_out):
    """Print what gazeiga finds in a shot's set (.glb, or .gltf with its .bin and images): its nodes (mesh,
    camera, light, empty) and which are animated over what times, its cameras (yfov, aspect), its size and
    units, and what it ignores. A scene uses it as [set] file = "FILE", its nodes as [[target]] node = "...".

    \b
    Examples:
      gazeiga shot kerb-set.glb
      gazeiga shot kerb-set.glb --scene-out kerb.toml
    """
    from gazeiga.formats.gltf_set import load_set
    from gazeiga.formats.shot_scene import describe_set, starter_scene
    from gazeiga.fsio import atomic_write_text

    f = load_set(set_file)
    for line in describe_set(f):
        click.echo(line)
    if scene_out:
        out = Path(scene_out)
        name = Path(os.path.relpath(Path(set_file).resolve(), out.resolve().parent))
        if ".." in name.parts:          # a run copies only what is in its scene's folder or below
            name = Path(set_file).resolve()
            click.echo(f"note:      {set_file} is not in {out.resolve().parent} or below it: the scene names it by its "
                       "full path, and a run needs it beside the scene (move both into one folder)")
        atomic_write_text(out, starter_scene(f, name.as_posix(), _scene_name(Path(set_file).stem)))
        click.echo(f"wrote {out}: edit it, then start a run on it: gazeiga new RUN --scene {out}")


def _scene_name(stem: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in stem) or "shot"
