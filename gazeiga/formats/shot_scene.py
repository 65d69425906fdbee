"""What a set file holds, as lines (`describe_set`), and a starter scene TOML around it (`starter_scene`): its
camera, a man standing in its view, and every node an animation moves as a target by node. `gazeiga shot` is
the front end."""

from __future__ import annotations

import re

import numpy as np

from gazeiga.anim.shot_set import SetFile

MAX_LISTED = 40             # nodes listed one a line; the rest counted
STAND_M = 4.0               # the starter's man stands this far in front of the file's camera
DEFAULT_DURATION_S = 4.0    # a starter scene's length when nothing in the set moves
MAX_DURATION_S = 120.0      # the scene format's longest


def describe_set(f: SetFile) -> list:
    """Its nodes (kind, animated over what times), cameras, size and units, and what it ignores, as lines."""
    animated = f.animated()
    depth = []
    for p in f.parents:
        depth.append(0 if p < 0 else depth[p] + 1)
    lines = [f"file:      {f.path}", f"nodes:     {len(f.names)} ({_counts(f.kinds)})"]
    for k, name in enumerate(f.names[:MAX_LISTED]):
        moves = f", animated {animated[k][0]:.2f}-{animated[k][1]:.2f} s" if k in animated else ""
        lines.append(f"  {'  ' * depth[k]}{name} ({f.kinds[k]}{moves})")
    if len(f.names) > MAX_LISTED:
        lines.append(f"  ... and {len(f.names) - MAX_LISTED} more")
    for cam in f.cameras:
        aspect = "the frame's" if cam.aspect is None else f"{cam.aspect:.3f}"
        lines.append(f"camera:    {cam.name}: yfov {cam.yfov_deg:.1f} deg, aspect {aspect}, znear {cam.znear:g} m")
    if not f.cameras:
        lines.append("camera:    none (the scene needs a camera of its own)")
    size = f.size_m()
    lines.append(f"size:      {size[0]:.1f} x {size[1]:.1f} x {size[2]:.1f} m (x, y up, z) at t = 0; "
                 f"{f.mesh.n_triangles} triangles")
    lines.append(f"units:     {f.units_problem() or 'metres, y up (glTF): the scene is in its frame'}")
    lines.append(f"animation: {len(f.clips)} clip(s), all played together from 0 s to {f.duration_s:.2f} s, each "
                 "node holding its last pose after its keys end" if f.clips else "animation: none (a still set)")
    lines.extend(f"ignored:   {w}" for w in f.warnings)
    if f.unplaced:
        lines.append(f"ignored:   {len(f.unplaced)} node(s) in no scene of the file: {', '.join(f.unplaced[:5])}")
    return lines


def _counts(kinds: tuple) -> str:
    return ", ".join(f"{kinds.count(k)} {k}" for k in ("mesh", "camera", "light", "empty") if k in kinds)


def target_nodes(f: SetFile, skip=()) -> list:
    """Positions of the nodes a starter scene looks at: each node an animation moves (not a camera or a light,
    not one in `skip`: the character's) and not riding on one already chosen (a car's wheels ride with the
    car); a still set: its mesh nodes but the largest (its ground)."""
    own, chosen = f.channel_times(), []
    for k in range(len(f.names)):
        if k in own and k not in skip and f.kinds[k] in ("mesh", "empty") and not _under(f, k, chosen):
            chosen.append(k)
    if chosen:
        return chosen
    meshes = [k for k, kind in enumerate(f.kinds) if kind == "mesh" and k not in skip and not _under(f, k, [])]
    sizes = {k: float(np.prod(np.maximum(np.ptp(f.bounds(k, [0.0])[0], axis=0), 1e-3))) for k in meshes}
    return sorted(meshes, key=lambda k: sizes[k])[:-1][:4] if len(meshes) > 1 else meshes


def _under(f: SetFile, k: int, chosen: list) -> bool:
    p = f.parents[k]
    while p >= 0:
        if p in chosen:
            return True
        p = f.parents[p]
    return False


def target_names(f: SetFile, nodes: list) -> list:
    """A scene target name (lower-case letters, digits, _) for each node, unique."""
    out = []
    for k in nodes:
        base = re.sub(r"[^a-z0-9_]+", "_", f.names[k].lower()).strip("_") or "node"
        base = base if base[0].isalpha() else f"n_{base}"
        name, i = base, 2
        while name in out:
            name, i = f"{base}_{i}", i + 1
        out.append(name)
    return out


def starter_scene(f: SetFile, set_file: str, name: str) -> str:
    """A scene TOML around set `f` (named `set_file` relative to the scene): its first camera (mode = "file";
    an auto camera when it has none), its skinned character (`node`) if it holds one, else the procedural man
    standing STAND_M in front of that camera facing it; every other animated node a target."""
    hero = set_character(f)
    nodes = target_nodes(f, () if hero is None else hero[1])
    duration = min(MAX_DURATION_S, f.duration_s or DEFAULT_DURATION_S)
    at, heading = _stand(f)
    out = [f"# A starter scene for {set_file} (written by gazeiga shot): put the character where he stands in the",
           "# shot, and keep the targets he may look at.", f'name = "{name}"', f"duration_s = {duration:g}", "",
           "[set]", f'file = "{_escaped(set_file)}"', "", "[camera]"]
    out += ['mode = "file"', f'node = "{_escaped(f.cameras[0].name)}"'] if f.cameras else ['mode = "auto"']
    if hero is None:
        out += ["", "[character]", "height_m = 1.75", "[[character.path]]", "t = 0.0",
                f"position = [{at[0]:.2f}, {at[1]:.2f}, {at[2]:.2f}]", f"heading_deg = {heading:.1f}"]
    else:                               # the set's own skinned character, where the set stands him
        out += ["", "[character]", f'node = "{_escaped(f.names[hero[0]])}"']
    for k, target in zip(nodes, target_names(f, nodes)):
        out += ["", "[[target]]", f'name = "{target}"', f'node = "{_escaped(f.names[k])}"']
    return "\n".join(out) + "\n"


def set_character(f: SetFile) -> tuple | None:
    """(position of the set's first skinned mesh node, the positions of his nodes: that node's subtree and
    his skin joints'), or None for a set without one."""
    if not f.mesh.skinned:
        return None
    part = f.mesh.skinned[0]
    holder = f.node_index.index(part.node)
    joints = {int(j) for j in part.joint_index}
    tops = [j for j in joints if f.parents[j] not in joints]
    return holder, {k for top in [holder, *tops] for k in f.subtree(top)}


def _stand(f: SetFile) -> tuple:
    """(position (3,) on y = 0, heading deg) of the man: in front of the first camera at t = 0, facing it; at
    the origin facing +z without one."""
    if not f.cameras:
        return np.zeros(3), 0.0
    pose = f.rigid(f.cameras[0].node, [0.0])[0]
    ahead = -pose[:3, 2] * np.array([1.0, 0.0, 1.0])
    ahead = ahead / np.linalg.norm(ahead) if np.linalg.norm(ahead) > 1e-6 else np.array([0.0, 0.0, -1.0])
    at = pose[:3, 3] * np.array([1.0, 0.0, 1.0]) + STAND_M * ahead
    back = pose[:3, 3] - at
    return at, float(np.degrees(np.arctan2(back[0], back[2])))


def _escaped(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')
