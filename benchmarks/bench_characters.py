"""Any character a user brings (issue 34 item 5): every file of the corpus (`fetch_characters.py`; the
missing ones skipped) read, mapped, placed, given a head-led gaze at a target 40 degrees to its left at
its head's height 3 m away, exported as a GLB, and the export measured by a forward kinematics of its
own: where the face points in the keep phase against where the target is from the head joint (which
the controller turns about; the target at its height, so no pitch).

    .venv/bin/python benchmarks/fetch_characters.py      # once: copies the corpus from local mirrors
    .venv/bin/python benchmarks/bench_characters.py [--sheets] [NAME ...]

The face's forward in the head's frame is taken from the pose the export's mesh was modelled in,
independently of gazeiga's rig: each skin joint's bind pose (the inverse of its inverse bind matrix, in the
mesh's frame), a node outside every skin at its rest TRS; there the body's forward (left from its left/right
joints where the limbs leave the trunk, up the axis of that frame nearest its hips-to-head: forward = left x
up), carried into the head's frame. Not a clip's first frame: an idle that starts with the head pitched
(Kenney's leans its torso, which holds its head, 5 deg; the robot's Idle 3.3 deg) would count as a miss of a
face that aims true. A character is right when that face ends within 5 degrees of the target in
the keep phase (median over its frames), wrong when it does not (a silent wrong-way gaze), refused when
gazeiga says in one line what to set; a refusal that names a scale is followed (the scale it gives) and
the character measured with it. --sheets also writes each one's contact sheet (`gazeiga character FILE
--sheet`) into benchmarks/characters/sheets/.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from fetch_characters import CORPUS, FOLDER  # noqa: E402

from gazeiga.anim import geometry  # noqa: E402
from gazeiga.anim.character import place_character, rest_points  # noqa: E402
from gazeiga.anim.motion import Skeleton  # noqa: E402
from gazeiga.anim.placed import place  # noqa: E402
from gazeiga.anim.rig import side_pairs, trunk_pairs  # noqa: E402
from gazeiga.errors import GazeigaError  # noqa: E402
from gazeiga.formats.genome_json import genome_from_dict  # noqa: E402
from gazeiga.formats.gltf_reader import load_gltf  # noqa: E402
from gazeiga.formats.gltf_writer import ANIMATION_NAME  # noqa: E402
from gazeiga.formats.registry import GLB_RESULT  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402
from gazeiga.ga.space import GenomeSpace  # noqa: E402

ASIDE_DEG, DISTANCE_M, RIGHT_DEG, FPS = 40.0, 3.0, 5.0, 30
KEEP_S = (1.0, 2.2)
HEAD_CARRIES = 0.3
HEAD_SHARE = 0.1             # the top of him that is his head (10% of a 1.75 m man is his head above the chin)
GENOME = {"target": "sign", "offset": [0.0, 0.0, 0.0], "t_start": 0.3, "t_in": KEEP_S[0], "t_out": KEEP_S[1],
          "t_end": 2.8, "blend": {"eye": 1.0, "head": 1.0, "chest": 0.3},
          "threshold": {"eye": 0.0, "head": 0.0, "chest": 15.0}, "max": {"eye": 35.0, "head": 75.0, "chest": 30.0}}
SCENE = """name = "corpus"
duration_s = 3.0
[camera]
position = [0.0, 1.5, 5.0]
look_at = [0.0, 1.0, 0.0]
yfov_deg = 45.0
[character]
mesh = "{mesh}"
{keys}
[[target]]
name = "sign"
body = "marker"
size = [0.2, 0.2, 0.2]
color = [0.95, 0.75, 0.10]
offset_min = [0.0, 0.0, 0.0]
offset_max = [0.0, 0.0, 0.0]
[[target.path]]
t = 0.0
position = [{x:.4f}, {y:.4f}, {z:.4f}]
"""
IDLE_WORDS = ("idle", "stand", "breath")


def clip_of(file) -> str | None:
    """Its idle clip if it has one (the first whose name says idle), else its first clip, else none."""
    names = [c.name for c in file.clips if c.duration_s > 0]
    return next((n for n in names if any(w in n.lower() for w in IDLE_WORDS)), names[0] if names else None)


def placed(file):
    """(scale or None, what was said first or "") placing it as a user would, following a scale it asks for."""
    clip = clip_of(file)
    try:
        place_character(file, clip=clip)
        return None, ""
    except GazeigaError as e:
        if e.need is None or e.need.step != "character.scale":
            raise
        place_character(file, clip=clip, scale=e.need.value)
        return e.need.value, str(e).split("; ")[-1]


def export_fk(raw: bytes, folder: Path):
    """(names, parents, world (T, N, 4, 4) in the file's units, times (T,), the export as read) of the
    export's gaze clip, by a forward kinematics of its own: each key's TRS (a key a frame) down the tree."""
    (folder / "export.glb").write_bytes(raw)
    file = load_gltf(folder / "export.glb")
    clip = file.clip(ANIMATION_NAME)
    times = clip.channels[0][3]
    t, q, s = (np.broadcast_to(r, (len(times),) + r.shape).copy() for r in file.rest())
    for node, path, _, keys, values in clip.channels:
        k = np.searchsorted(keys, times).clip(0, len(keys) - 1)
        {"translation": t, "rotation": q, "scale": s}[path][:, node] = values[k]
    local = np.broadcast_to(np.eye(4), (len(times), len(file.nodes), 4, 4)).copy()
    local[..., :3, :3] = geometry.quaternion_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True)) * s[..., None, :]
    local[..., :3, 3] = t
    world = local.copy()
    for j, p in enumerate(file.parents):
        if p >= 0:
            world[:, j] = world[:, p] @ local[:, j]
    return file.names, file.parents, world, times, file


def modelled_pose(file) -> np.ndarray:
    """(N, 4, 4) every node as the mesh was modelled: a skin joint at its bind pose (inverse of its inverse
    bind matrix: the mesh's frame), any other node at its rest TRS under its parent's modelled pose."""
    t, q, sc = file.rest()
    local = np.broadcast_to(np.eye(4), (len(file.nodes), 4, 4)).copy()
    local[:, :3, :3] = geometry.quaternion_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True)) * sc[:, None, :]
    local[:, :3, 3] = t
    bind = {}
    for part in file.mesh.skinned:
        for j, ibm in zip(part.joint_index, part.inverse_bind):
            bind.setdefault(int(j), np.linalg.inv(ibm))
    world = local.copy()
    for j, p in enumerate(file.parents):
        world[j] = bind[j] if j in bind else world[p] @ local[j] if p >= 0 else local[j]
    return world


def modelled_face(file, head: int) -> np.ndarray:
    """(3,) the face's forward in the head's frame: the body's forward in the modelled pose (left from the
    left/right pairs where the limbs leave the trunk, not the head's own; up the axis nearest from them
    to the head), carried into the head's frame."""
    world = modelled_pose(file)
    skeleton = Skeleton(tuple(file.names), tuple(file.parents), np.zeros((len(file.names), 3)))
    pairs = [p for p in side_pairs(skeleton) if head not in skeleton.ancestors(p[0])]
    pairs = trunk_pairs(world[None], skeleton, pairs) if pairs else []
    if not pairs:
        return geometry.unit(np.linalg.inv(world[head, :3, :3]) @ [0.0, 0.0, 1.0])
    at = world[:, :3, 3]
    left = sum(geometry.unit(at[a] - at[b]) for a, b in pairs)
    rise = _head_rise(file, world, skeleton, head)
    rise[np.argmax(np.abs(left))] = 0.0             # up: of the other two axes, the one the head rises along
    up = np.zeros(3)
    up[np.argmax(np.abs(rise))] = np.sign(rise[np.argmax(np.abs(rise))])
    forward = geometry.unit(np.cross(left - (left @ up) * up, up))
    return geometry.unit(np.linalg.inv(world[head, :3, :3]) @ forward)


def _head_rise(file, world: np.ndarray, skeleton: Skeleton, head: int) -> np.ndarray:
    """(3,) from the middle of the modelled mesh to the middle of the vertices the head (or a node below it)
    carries most: the way up (a head joint may sit at the bottom of its head, Kenney's at its legs' height)."""
    below = {j for j in range(len(file.names)) if head in skeleton.ancestors(j)}
    points, on_head = [], []
    for part in file.mesh.skinned:
        points.append(part.positions)
        on_head.append(np.isin(part.joint_index[part.joints[np.arange(len(part.joints)), part.weights.argmax(1)]],
                               list(below)))
    for part in file.mesh.rigid:
        points.append(geometry.apply(world[part.joint], part.positions))
        on_head.append(np.full(len(part.positions), part.joint in below))
    points, on_head = np.concatenate(points), np.concatenate(on_head)
    return points[on_head].mean(axis=0) - points.mean(axis=0)


def head_share(source) -> tuple:
    """(gazeiga's head, the share of the top of the character that it and the nodes below it carry: of the
    skin weight, or rigid parts, of its vertices in its top HEAD_SHARE of height at time 0). Under
    HEAD_CARRIES the face may not hang on that head (a head mapped to a hair bone beside the face, or a
    character whose top is no head): the verdict is then "look" (see its contact sheet)."""
    world = source.sample([0.0]).world()[0]
    points = rest_points(source.mesh, world)
    top = max(p[:, 1].max() for p in points if len(p))
    floor = min(p[:, 1].min() for p in points if len(p))
    cut = top - HEAD_SHARE * (top - floor)
    weight = np.zeros(source.skeleton.n_joints)
    for part, p in zip(source.mesh.skinned + source.mesh.rigid, points):
        up = p[:, 1] >= cut
        if hasattr(part, "weights"):
            np.add.at(weight, part.joint_index[part.joints[up]].ravel(), part.weights[up].ravel())
        else:
            weight[part.joint] += up.sum()
    head = source.rig.index("head")
    below = [j for j in range(source.n_nodes) if head in source.skeleton.ancestors(j)]
    return head, float(weight[below].sum() / max(weight.sum(), 1e-12))


def measure(entry, work: Path, sheets: bool) -> dict:
    row = {"name": entry.name, "source": entry.source, "licence": entry.licence}
    t0 = time.perf_counter()
    try:
        file = load_gltf(entry.file)
        row["read_s"] = time.perf_counter() - t0
        scale, said = placed(file)
    except GazeigaError as e:
        return {**row, "verdict": "refused", "said": str(e).replace(str(entry.file), "FILE")}
    keys = f'clip = "{clip_of(file)}"' if clip_of(file) else ""
    keys += f"\nscale = {scale:g}" if scale else ""
    head_y = _head_height(entry.file, keys, work)
    a = np.radians(ASIDE_DEG)
    text = SCENE.format(mesh=entry.file, keys=keys, x=DISTANCE_M * np.sin(a), y=head_y, z=DISTANCE_M * np.cos(a))
    (work / "s.toml").write_text(text)
    scene = place(load_scene(work / "s.toml"))
    source = scene.motion_source
    rig, (carrier, share) = source.rig, head_share(source)
    row.update(said=said, scale=scale, clip=clip_of(file) or "-", eyes=source.eyes,
               head=source.skeleton.names[rig.index("head")], chest=source.skeleton.names[rig.index("chest")],
               share=share)
    raw, _ = GLB_RESULT.result(scene, genome_from_dict(GENOME, GenomeSpace.from_scene(scene)), FPS)
    names, parents, world, times, exported = export_fk(raw, work)
    head = list(names).index(source.file.names[carrier])
    face = modelled_face(exported, head)                                   # the face in the head's frame
    ours = source.rig.look[carrier][:, 2]                                  # gazeiga's, in the head's frame
    ours_deg = np.degrees(np.arccos(np.clip(geometry.unit(ours) @ face, -1.0, 1.0)))
    target = np.linalg.inv(source.placement) @ np.array([*scene.targets[0].gaze_point(np.array([0.0]),
                                                                                   GENOME["offset"])[0], 1.0])
    target = target[:3] / source.scale
    keep = (times >= KEEP_S[0]) & (times <= KEEP_S[1])
    looks = np.einsum("tab,b->ta", world[keep, head, :3, :3], face)
    to = geometry.unit(target - world[keep, head, :3, 3])
    angles = np.degrees(np.arccos(np.clip(np.sum(geometry.unit(looks) * to, axis=1), -1.0, 1.0)))
    start = np.degrees(np.arccos(np.clip(geometry.unit(world[0, head, :3, :3] @ face) @ geometry.unit(
        target - world[0, head, :3, 3]), -1.0, 1.0)))
    row.update(start_deg=float(start), ours_deg=float(ours_deg), keep_deg=float(np.median(angles)), keep_max_deg=float(angles.max()),
               verdict="look" if share < HEAD_CARRIES else "right" if np.median(angles) <= RIGHT_DEG else "WRONG")
    if sheets:
        from gazeiga.render.stills import character_sheet

        (FOLDER / "sheets").mkdir(parents=True, exist_ok=True)
        character_sheet(scene, FOLDER / "sheets" / f"{entry.name}.png")
    return row


def _head_height(path: Path, keys: str, work: Path) -> float:
    """The head joint's height in the scene at time 0, from a scene with a target anywhere."""
    (work / "s.toml").write_text(SCENE.format(mesh=path, keys=keys, x=0.0, y=1.0, z=3.0))
    source = place(load_scene(work / "s.toml")).motion_source
    return float(source.sample([0.0]).world()[0, source.rig.index("head"), 1, 3])


def table(rows: list) -> str:
    lines = ["| character | source | licence | clip | scale said | head / chest | eyes | gazeiga's face vs the modelled body's deg "
             "| start, keep (max) deg | verdict |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        if r["verdict"] == "refused":
            lines.append(f"| {r['name']} | {r['source']} | {r['licence']} | | | | | | | refused: {r['said'][:160]} |")
            continue
        scale = f"{r['scale']:g}" if r["scale"] else "-"
        head = r["head"] if r["share"] >= HEAD_CARRIES else f"{r['head']} (carries {100 * r['share']:.0f}% of the top)"
        r = {k: v.replace("|", "\\|") if isinstance(v, str) else v for k, v in r.items()}   # clip names
        lines.append(f"| {r['name']} | {r['source']} | {r['licence']} | {r['clip']} | {scale} | {head} / "
                     f"{r['chest']} | {r['eyes']} | {r['ours_deg']:.1f} | {r['start_deg']:.1f}, {r['keep_deg']:.1f} ({r['keep_max_deg']:.1f}) "
                     f"| {r['verdict']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="only these characters of the corpus")
    parser.add_argument("--sheets", action="store_true", help="also write each one's contact sheet")
    args = parser.parse_args(argv)
    rows, missing = [], []
    for entry in CORPUS:
        if args.names and entry.name not in args.names:
            continue
        if not entry.file.exists():
            missing.append(entry.name)
            continue
        with tempfile.TemporaryDirectory() as tmp:
            rows.append(measure(entry, Path(tmp), args.sheets))
        r = rows[-1]
        print(f"{r['name']}: {r['verdict']} " + (f"{r.get('keep_deg', 0):.1f} deg" if "keep_deg" in r else r.get("said", "")),
              file=sys.stderr)
    print(table(rows))
    counts = {v: sum(r["verdict"] == v for r in rows) for v in ("right", "refused", "WRONG", "look")}
    sources = len({r["source"].split()[0].split("-")[0] for r in rows})   # who made it: Quaternius, Mixamo, ...
    print(f"\n{len(rows)} characters ({sources} sources): {counts['right']} right, {counts['refused']} refused, "
          f"{counts['WRONG']} wrong, {counts['look']} to look at; missing (run fetch_characters.py): {', '.join(missing) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
