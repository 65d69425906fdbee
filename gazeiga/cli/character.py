"""`gazeiga character FILE.glb`: what gazeiga makes of a glTF/VRM character (meshes, skins, clips, its
height, axes and gaze mapping, and what it ignores), before a scene is built on it."""

from __future__ import annotations

import functools

import click
import numpy as np

from gazeiga.cli.common import cli, cli_words, user_errors
from gazeiga.cli.motion import ROLES, _joint_option
from gazeiga.errors import GazeigaError, Need

# The scene keys a library error may ask for (`errors.Need`), worded as this command's own options.
OPTIONS = {"character.scale": lambda v: f"--scale {v:g}",
           "character.face_forward": lambda v: "--face-forward " + " ".join(f"{x:g}" for x in v),
           "character.joints": lambda v: "--joint head=..."}


def _own_words(part) -> str:
    if isinstance(part, Need) and part.step in OPTIONS:
        return OPTIONS[part.step](part.value)
    return cli_words(part)


def own_options(fn):
    """A library error that asks for a [character] key this command has an option for says the option."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except GazeigaError as e:
            if not any(isinstance(p, Need) and p.step in OPTIONS for p in e.parts):
                raise
            raise click.ClickException(e.worded(_own_words)) from None

    return wrapper


@cli.command()
@click.argument("character_file", type=click.Path(dir_okay=False))
@click.option("--clip", default=None, help="Its animation to check as the base motion (as [character] clip).")
@click.option("--scale", type=click.FloatRange(0.0, min_open=True), default=None,
              help="File units to metres (as [character] scale), when the file is not in metres.")
@click.option("--heading", "heading_deg", type=float, default=0.0, show_default=True,
              help="Which way it faces in the scene, degrees (0 = +z; as [character] heading_deg).")
@click.option("--joint", "joints", multiple=True, callback=_joint_option,
              help="ROLE=JOINT, to override the mapping (roles: chest, neck, head, eye_l, eye_r; repeatable).")
@click.option("--eyes", type=click.Choice(("bones", "add", "none", "expressions")), default=None,
              help="Its eye bones, gazeiga's eyeballs in its head, none, or its expressions (VRM look-at "
                   "expressions, ARKit eye shapes) [default: bones if it has them, else expressions if it has those, "
                   "else add].")
@click.option("--eyes-offset", "eyes_offset", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar="OUT UP FORWARD",
              help="Move the added eyes (--eyes add): metres each eye moves out from the middle, up and forward "
                   "(as [character] eyes_offset_m).")
@click.option("--face-forward", "face_forward", type=float, nargs=3, default=None, metavar="X Y Z",
              help="The face's forward in the head's frame, when the file's forward is not where it looks (as "
                   "[character] face_forward).")
@click.option("--sheet", type=click.Path(dir_okay=False),
              help="Also write a PNG of it from four sides with the mapped joints marked.")
@user_errors
@own_options
def character(character_file, clip, scale, heading_deg, joints, eyes, eyes_offset, face_forward, sheet):
    """Print what gazeiga finds in a glTF character (.glb, .gltf or .vrm): meshes, triangles, materials,
    skins and joints, clips (name, length), height and units, up and forward, the face's forward in the
    file's axes and its angle to where the body faces, the gaze mapping (chest, neck, head, eyes) and how
    each was decided, and what it ignores.

    \b
    Examples:
      gazeiga character scenes/characters/RobotExpressive.glb --scale 0.4
      gazeiga character hero.vrm --clip Idle --joint head=J_Bip_C_Head --sheet hero.png
    """
    from gazeiga.anim.placed import place
    from gazeiga.anim.scene import Placement
    from gazeiga.formats.gltf_reader import load_gltf

    file = load_gltf(character_file)
    for line in describe_file(file):
        click.echo(line)
    placement = Placement(heading_deg=heading_deg, joints=joints, scale=scale, clip=clip, eyes=eyes,
                          eyes_offset_m=tuple(eyes_offset), face_forward=face_forward)
    scene = place(_bare_scene(file, placement, character_file))
    source = scene.motion_source
    for line in describe_placed(source):
        click.echo(line)
    if sheet:
        from gazeiga.render.stills import character_sheet

        click.echo(f"wrote {character_sheet(scene, sheet)}")


def describe_file(file) -> list:
    """What the file holds, as lines."""
    mesh = file.mesh
    skin_joints = sorted({int(j) for p in mesh.skinned for j in p.joint_index})
    clips = ", ".join(f"{c.name} ({c.duration_s:.2f} s)" for c in file.clips) or "none"
    vrm = f"VRM {file.vrm_version}.x humanoid map" if file.vrm_version else "no VRM map"
    return [f"file:      {file.path}",
            f"nodes:     {len(file.names)} ({', '.join(file.names[:10])}{', ...' if len(file.names) > 10 else ''})",
            f"meshes:    {len(mesh.skinned)} skinned and {len(mesh.rigid)} rigid primitive(s), "
            f"{mesh.n_triangles} triangles, {file.n_materials} material(s), {_textures(mesh)} base colour texture(s)",
            f"skins:     {file.n_skins}, {len(skin_joints)} joint(s); {vrm}",
            f"clips:     {clips}"]


def _textures(mesh) -> int:
    return len({p.texture for p in (*mesh.skinned, *mesh.rigid) if p.texture is not None})


def describe_placed(source) -> list:
    """Its size, axes and gaze mapping as the scene would place it, as lines."""
    rig = source.rig
    lines = [f"height:    {source.height_m:.2f} m (scale {source.scale:g}: {source.scale_how})",
             "axes:      up +y, forward " + ("-z (VRM 0.x)" if source.file.vrm_version == "0" else "+z") +
             " in the file (glTF's convention)",
             _face(source.facing),
             f"base:      {'clip ' + repr(source.clip.name) if source.clip else 'its rest pose (no clip given)'}",
             f"eyes:      {source.eyes}{_added_eyes(source)}{_look_at(source)}"]
    for role in ROLES:
        if role in rig.joints:
            lines.append(f"  {role:<6} {source.skeleton.names[rig.index(role)]:<24} {(rig.how or {}).get(role, '')}")
        else:
            lines.append(f"  {role:<6} {'-':<24} {(rig.how or {}).get(role, 'none')}")
    lines += [f"warning:   {w}" for w in source.file.warnings]
    return lines


def _look_at(source) -> str:
    """How its VRM says its eyes look: the bones' range maps gazeiga turns them by, or expressions."""
    kind, ranges = source.file.look_at
    if source.eye_shapes is not None:
        return f"; its {source.eye_shapes.kind} as morph weights"
    if kind == "expression":
        return "; its VRM looks by expressions, but none of them binds a morph target of a skinned mesh"
    if source.rig.eye_ranges is not None:
        return f"; the bones turn by its {ranges.describe()} (the look in, the bone's turn out)"
    return ""


def _face(facing) -> str:
    """The face's forward in the file's axes, how it was found and its angle to the body's facing."""
    x, y, z = facing.forward
    body = (f"{facing.angle_deg:.0f} deg from where its body faces ({', '.join(facing.cues)})" if facing.cues
            else "not checked: no hips, shoulders or toes to tell where its body faces")
    notes = "".join(f"; {n}" for n in facing.notes)
    return f"face:      forward ({x:+.2f}, {y:+.2f}, {z:+.2f}) in the file's axes ({facing.how}), {body}{notes}"


def _added_eyes(source) -> str:
    """Where gazeiga's added eyes sit in the head, for a user moving them (eyes_offset_m)."""
    if source.eyes != "add":
        return ""
    rig, sk = source.rig, source.skeleton
    head = rig.index("head")
    left, right = sk.offsets[[rig.index("eye_l"), rig.index("eye_r")]] @ rig.look[head]   # the face's axes
    middle = (left + right) / 2
    return (f": {np.linalg.norm(left - right):.3f} m apart, {middle[1]:+.3f} m up and {middle[2]:+.3f} m forward "
            "of the head joint (move them with [character] eyes_offset_m = [out, up, forward])")


def _bare_scene(file, placement, path):
    """A one-second scene around the character file as read, placed by `placement`."""
    from gazeiga.anim.scene import DEFAULT_LIMITS_DEG, Camera, MeshCharacter, Scene

    character = MeshCharacter(file, placement, dict(DEFAULT_LIMITS_DEG), {}, mesh_file=str(path), mesh_path=str(path))
    camera = Camera(np.array([0.0, 1.5, 3.0]), np.array([0.0, 1.0, 0.0]), 45.0)
    return Scene(name="character", duration_s=1.0, camera=camera, character=character, targets=(), props=(),
                 source=str(path), digest="")
