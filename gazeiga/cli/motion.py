"""`gazeiga motion FILE.bvh`: what gazeiga makes of a take (joints, units, axes, the gaze mapping, his
path on the ground), before a scene is built on it."""

from __future__ import annotations

import click
import numpy as np

from gazeiga.cli.common import cli, user_errors

ROLES = ("chest", "neck", "head", "eye_l", "eye_r")


def _joint_option(ctx, param, value):
    """--joint ROLE=NAME (repeatable) -> {role: name}."""
    out = {}
    for item in value:
        role, sep, name = item.partition("=")
        if not sep or not name:
            raise click.BadParameter(f"{item!r} is not ROLE=JOINT, e.g. head=Head")
        out[role] = name
    return out or None


@cli.command()
@click.argument("bvh_file", type=click.Path(dir_okay=False))
@click.option("--start", "start_s", type=click.FloatRange(0.0), default=0.0, show_default=True,
              help="Seconds into the take where the scene's window would start (as [character] start_s).")
@click.option("--duration", "duration_s", type=click.FloatRange(0.0, min_open=True), default=None,
              help="The scene's duration_s: the ground path is his window [start, start + duration] only, with "
                   "where he is each second (to place targets); default the rest of the take.")
@click.option("--heading", "heading_deg", type=float, default=0.0, show_default=True,
              help="Which way he faces at the start in the scene, degrees (0 = +z; as [character] heading_deg).")
@click.option("--scale", type=click.FloatRange(0.0, min_open=True), default=None,
              help="File units to metres (as [character] scale); found from his height when left out.")
@click.option("--joint", "joints", multiple=True, callback=_joint_option,
              help="ROLE=JOINT, to override the mapping (roles: chest, neck, head, eye_l, eye_r; repeatable).")
@click.option("--sheet", type=click.Path(dir_okay=False), help="Also write a contact sheet PNG of the take "
                                                                "with the mapped joints marked.")
@user_errors
def motion(bvh_file, start_s, duration_s, heading_deg, scale, joints, sheet):
    """Print what gazeiga finds in a BVH take: joints, frames, units and height, up and forward, the gaze
    mapping (chest, neck, head, eyes) and how each was decided, and his path on the ground as the scene
    would place it (position [0, 0, 0]), so you can place targets along it.

    \b
    Examples:
      gazeiga motion scenes/motions/cmu-131_01-walk.bvh
      gazeiga motion walk.bvh --joint head=Head --scale 0.01 --sheet walk.png
      gazeiga motion walk.bvh --start 1.0 --duration 4 --heading 90
    """
    from gazeiga.anim.placed import place
    from gazeiga.anim.scene import Placement, take_scene
    from gazeiga.formats.bvh_reader import load_bvh, take_of

    bvh = load_bvh(bvh_file)
    take = take_of(bvh)
    window = max(0.0, take.duration_s - start_s) if duration_s is None else duration_s
    scene = place(take_scene(take, Placement(start_s=start_s, heading_deg=heading_deg, joints=joints, scale=scale),
                             window))
    source = scene.motion_source
    for line in describe(bvh, take, source, heading_deg, duration_s):
        click.echo(line)
    if sheet:
        from gazeiga.render.settings import RenderSettings
        from gazeiga.render.stills import framing_lines, take_sheet

        click.echo(f"wrote {take_sheet(scene, sheet)}")
        for line in framing_lines(scene, RenderSettings(320, 240, inset=False)):
            click.echo(line)


def describe(bvh, take, source, heading_deg: float = 0.0, duration_s: float | None = None) -> list:
    """The lines `gazeiga motion` prints."""
    from gazeiga.anim.take import GROUND_SMOOTHING_S

    rig, names = source.rig, source.skeleton.names
    fps = 1.0 / take.frame_time_s
    orders = sorted({bvh.rotation_order(j) for j in range(len(bvh.names)) if bvh.rotation_order(j)})
    lines = [f"file:      {bvh.path}",
             f"joints:    {len(bvh.names)} ({', '.join(bvh.names[:12])}{', ...' if len(bvh.names) > 12 else ''}); "
             f"rotation orders {', '.join(orders)}",
             f"frames:    {take.n_frames} at {take.frame_time_s:.6g} s ({fps:.4g} fps), {take.duration_s:.2f} s"
             + ("; frame 0 is a reference pose: skipped" if take.first_frame else ""),
             f"units:     x{source.scale:.6g} to metres ({source.scale_how}); standing height {source.height_m:.2f} m",
             f"up:        {_vector(source.up_file)} in the file (hips to head)",
             f"forward:   {_vector(source.forward_file)} in the file at {source.start_s:g} s (left x up)",
             "mapping:"]
    for role in ROLES:
        j = rig.joints.get(role)
        how = (rig.how or {}).get(role, "")
        if j is None:
            lines.append(f"  {role:6s} none ({how})")
        elif rig.virtual_eyes and role.startswith("eye"):
            lines.append(f"  {role:6s} none: virtual eyes in {names[rig.index('head')]}")
        else:
            lines.append(f"  {role:6s} {names[j]} ({how})")
    window = take.duration_s - source.start_s if duration_s is None else duration_s
    times = np.linspace(0.0, window, 200)
    ground = source.ground.position(times)[:, [0, 2]]
    lo, hi = ground.min(axis=0), ground.max(axis=0)
    lines += [f"ground path (scene metres, x z, smoothed over {GROUND_SMOOTHING_S:g} s; position [0, 0, 0], "
              f"heading_deg {heading_deg:g}; scene time 0-{window:.2f} s):",
              f"  start {_vector(ground[0], 2)}  end {_vector(ground[-1], 2)}  "
              f"heading {source.ground.heading_deg(times[:1])[0]:.0f} -> {source.ground.heading_deg(times[-1:])[0]:.0f} deg",
              f"  box x {lo[0]:.2f}..{hi[0]:.2f}  z {lo[1]:.2f}..{hi[1]:.2f}"]
    if duration_s is not None:       # where he is each second of the scene, facing which way
        seconds = np.arange(0.0, duration_s + 1e-9, 1.0)
        at = source.ground.position(seconds)[:, [0, 2]]
        lines.append("  " + "  ".join(f"{t:g}s {_vector(p, 2)} {h:.0f}deg"
                                      for t, p, h in zip(seconds, at, source.ground.heading_deg(seconds))))
    return lines


def _vector(v, decimals: int = 3) -> str:
    return "[" + ", ".join(f"{x:.{decimals}f}" for x in v) + "]"
