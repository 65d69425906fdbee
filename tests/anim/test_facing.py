"""Where a glTF character's face points (`gazeiga.anim.facing`): from its skin's bind pose and the pose its
base motion starts from, not its nodes' rest TRS, and cross-checked against where its body faces. The
failing case of issue 34: a re-exported robot whose head node rest is turned half a turn about up from the
pose its skin and clip show; its head-led gaze turned 75 deg away from the target (the face ended 114 deg
off), and its added eyes sat in the back of its head. Measured here on what is drawn (the skinned head's
vertices) and on the GLB export by a forward kinematics of this file's own (not gazeiga's code path)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from synthetic_gltf import float_accessor, gaze_clip, glb, posed_rest, rigid_parts, sign_target, write_glb

from gazeiga.anim.character import posed_mesh
from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.cli import cli
from gazeiga.errors import SceneError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.gltf_writer import ANIMATION_NAME
from gazeiga.formats.registry import GLB_RESULT
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

ASIDE_DEG = 40.0
TARGET = np.array([3.0 * np.sin(np.radians(ASIDE_DEG)), 1.6, 3.0 * np.cos(np.radians(ASIDE_DEG))])
SCENE = """name = "robot"
duration_s = 3.0
[camera]
position = [0.0, 1.6, 4.0]
look_at = [0.0, 1.2, 0.0]
yfov_deg = 45.0
[character]
mesh = "r.glb"
clip = "Idle"
{keys}
""" + sign_target(1.6, ("{x}", 0.0, "{z}"))
HEAD_LED = {"target": "sign", "offset": [0.0, 1.6, 0.0], "t_start": 0.3, "t_in": 1.0, "t_out": 2.2, "t_end": 2.8,
            "blend": {"eye": 1.0, "head": 1.0, "chest": 0.0}, "threshold": {"eye": 0.0, "head": 0.0, "chest": 15.0},
            "max": {"eye": 35.0, "head": 75.0, "chest": 30.0}}
KEEP = (1.2, 2.0)


def robot(tmp_path, keys="", **kwargs):
    write_glb(tmp_path / "r.glb", **kwargs)
    (tmp_path / "s.toml").write_text(SCENE.format(keys=keys, x=TARGET[0], z=TARGET[2]))
    return tmp_path / "s.toml"


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    cos = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def drawn_face(source, motion, frame: int, nose: float = 1.0) -> tuple:
    """(the head box's centre, its face's direction) as drawn: its skinned vertices (the synthetic head is
    a box skinned to the head alone, its front at z = +0.12 in the bind pose, its back at -0.1; nose -1:
    the file turned about, its front at -0.12)."""
    bind = source.mesh.skinned[0].positions[8:]
    posed = posed_mesh(source, motion, frame)[0][8:]
    front, back = bind[:, 2] * nose > 0.0, bind[:, 2] * nose < 0.0
    return posed.mean(axis=0), posed[front].mean(axis=0) - posed[back].mean(axis=0)


def export_faces(raw: bytes, head: str = "Head", face=(0.0, 0.0, 1.0)) -> tuple:
    """(key times, head positions (K, 3), face directions (K, 3)) in the file's frame, from a GLB's
    "gazeiga gaze" clip by this test's own forward kinematics: each node's TRS (its channel's key where
    the clip has one), parents first, the head's world transform times its inverse bind matrix (the
    bind space, where the synthetic face looks along `face`: +z unless it was bound turned; a head
    outside every skin: its own frame, as modelled)."""
    doc, blob, keys, channels = gaze_clip(raw, ANIMATION_NAME)
    parent = {c: n for n, node in enumerate(doc["nodes"]) for c in node.get("children", [])}
    h = next(n for n, node in enumerate(doc["nodes"]) if node.get("name") == head)
    skin = doc.get("skins", [{"joints": []}])[0]
    ibm = np.eye(4) if h not in skin["joints"] else \
        float_accessor(doc, blob, skin["inverseBindMatrices"])[skin["joints"].index(h)].reshape(4, 4).T
    positions, faces = [], []
    for k in range(len(keys)):
        def world(n):
            node = doc["nodes"][n]
            t = channels.get((n, "translation"), [node.get("translation", [0, 0, 0])] * len(keys))[k]
            x, y, z, w = channels.get((n, "rotation"), [node.get("rotation", [0, 0, 0, 1])] * len(keys))[k]
            s = channels.get((n, "scale"), [node.get("scale", [1, 1, 1])] * len(keys))[k]
            r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                          [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                          [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
            m = np.eye(4)
            m[:3, :3], m[:3, 3] = r * np.asarray(s), t
            return m if n not in parent else world(parent[n]) @ m
        head_world = world(h)
        positions.append(head_world[:3, 3])
        faces.append((head_world @ ibm)[:3, :3] @ face)
    return keys, np.array(positions), np.array(faces)


def test_a_head_whose_rest_node_is_turned_about_looks_at_the_target_as_drawn_and_as_exported(tmp_path):
    scene = place(load_scene(robot(tmp_path, head_rest_deg=180.0)))
    source = scene.motion_source
    np.testing.assert_allclose(source.placement, np.eye(4), atol=1e-6)       # file frame = scene world here
    genome = genome_from_dict(HEAD_LED, GenomeSpace.from_scene(scene))
    gazed = animate(scene, genome, 10).motion
    keep = [k for k, t in enumerate(gazed.times) if KEEP[0] <= t <= KEEP[1]]
    drawn = [drawn_face(source, gazed, k) for k in keep]
    misses = angle_deg(np.array([f for _, f in drawn]), TARGET - np.array([c for c, _ in drawn]))
    assert misses.max() < 5.0, misses                                       # before: 114 deg
    raw, _ = GLB_RESULT.result(scene, genome, 10)
    keys, heads, faces = export_faces(raw)
    kept = (keys >= KEEP[0]) & (keys <= KEEP[1])
    misses = angle_deg(faces[kept], TARGET - heads[kept])
    assert kept.sum() >= 5 and misses.max() < 5.0, misses


def test_a_rest_pose_over_a_t_pose_bind_faces_as_its_skin_root_says(tmp_path):
    # A Ready Player Me "pose-standing" avatar's layout: every joint's rest is posed over its bind but the
    # hips', and an arm turned 30 deg carries the largest group of joints that agree on a mesh-to-root map
    # (there, a hand's 21 fingers). Taking the map most joints agree on turned the bind pose 30 deg from the
    # file's +z while the face stayed on +z: a silent 30 deg miss, under the 45 deg the cross-check refuses.
    (tmp_path / "r.glb").write_bytes(glb(*posed_rest(30.0)))
    (tmp_path / "s.toml").write_text(SCENE.replace('clip = "Idle"\n', "").format(keys="", x=TARGET[0], z=TARGET[2]))
    scene = place(load_scene(tmp_path / "s.toml"))
    source = scene.motion_source
    assert source.facing.angle_deg < 2.0, source.facing            # before: 30 deg
    genome = genome_from_dict(HEAD_LED, GenomeSpace.from_scene(scene))
    gazed = animate(scene, genome, 10).motion
    keep = [k for k, t in enumerate(gazed.times) if KEEP[0] <= t <= KEEP[1]]
    drawn = [drawn_face(source, gazed, k) for k in keep]
    misses = angle_deg(np.array([f for _, f in drawn]), TARGET - np.array([c for c, _ in drawn]))
    assert misses.max() < 5.0, misses
    keys, heads, faces = export_faces(GLB_RESULT.result(scene, genome, 10)[0])
    kept = (keys >= KEEP[0]) & (keys <= KEEP[1])
    assert angle_deg(faces[kept], TARGET - heads[kept]).max() < 5.0


def test_a_character_bound_turned_from_plus_z_faces_where_its_eye_bones_say(tmp_path):
    # A Ready Player Me avatar's mesh and bind pose face 9 deg off the file's +Z (its eyes and hips with
    # them): the file's forward was taken as the face's, a silent miss of the turn (20 deg here), under the
    # 45 deg the cross-check against the body refuses. The eye bones' left to right is the face's own cue.
    scene = place(load_scene(robot(tmp_path, bound_yaw_deg=20.0, eye_bones=True, limbs=True)))
    source = scene.motion_source
    assert source.facing.angle_deg < 2.0 and "eye bones" in source.facing.how, source.facing   # before: 20 deg
    genome = genome_from_dict(HEAD_LED, GenomeSpace.from_scene(scene))
    gazed = animate(scene, genome, 10).motion
    keep = [k for k, t in enumerate(gazed.times) if KEEP[0] <= t <= KEEP[1]]
    drawn = [drawn_face(source, gazed, k) for k in keep]
    misses = angle_deg(np.array([f for _, f in drawn]), TARGET - np.array([c for c, _ in drawn]))
    assert misses.max() < 5.0, misses
    bound_face = [np.sin(np.radians(20.0)), 0.0, np.cos(np.radians(20.0))]
    keys, heads, faces = export_faces(GLB_RESULT.result(scene, genome, 10)[0], face=bound_face)
    kept = (keys >= KEEP[0]) & (keys <= KEEP[1])
    place_r, place_t = source.placement[:3, :3], source.placement[:3, 3]     # the file's frame -> the scene's
    assert angle_deg(faces[kept] @ place_r.T, TARGET - (heads[kept] @ place_r.T + place_t)).max() < 5.0


def test_a_character_bound_turned_without_eye_bones_is_refused_naming_face_forward(tmp_path):
    # The same 20 deg, no eye bones to say so: the file's +z is 20 deg from its hips, shoulders and toes in
    # its bind pose (which stands square), a silent 20 deg miss before; now refused, face_forward settles it.
    path = robot(tmp_path, bound_yaw_deg=20.0, limbs=True)
    with pytest.raises(SceneError, match=r"is 20 deg from where its body faces .*miss by up to 20 deg; give "
                                         r"\[character\] face_forward = \[0, 0, 1\]"):        # in the head's frame
        place(load_scene(path))
    scene = place(load_scene(robot(tmp_path, "face_forward = [0.0, 0.0, 1.0]", bound_yaw_deg=20.0, limbs=True)))
    assert scene.motion_source.facing.how == "[character] face_forward" and scene.motion_source.facing.angle_deg < 1.0


def test_eye_bones_mapped_the_wrong_way_round_leave_the_face_to_the_files_forward(tmp_path):
    keys = 'joints = { eye_l = "RightEye", eye_r = "LeftEye" }'
    facing = place(load_scene(robot(tmp_path, keys, eye_bones=True, limbs=True))).motion_source.facing
    assert "eye bones" not in facing.how and facing.angle_deg < 1.0, facing    # not turned half a turn, refused


def test_rigid_parts_whose_clip_leans_the_head_aim_the_face_as_modelled(tmp_path):
    # Kenney's platformer character: rigid parts, its head part of the torso, its idle leaning the torso
    # 5 deg at its first key. The face is the torso's +z as modelled, not the first frame's level forward
    # (the corpus measure that took the latter read 5.0 deg here; gazeiga's face ends on the target).
    (tmp_path / "r.glb").write_bytes(glb(*rigid_parts(lean_deg=5.0)))
    (tmp_path / "s.toml").write_text(SCENE.replace('clip = "Idle"', 'clip = "idle"').format(keys="", x=TARGET[0],
                                                                                            z=TARGET[2]))
    scene = place(load_scene(tmp_path / "s.toml"))
    source = scene.motion_source
    torso = source.rig.index("head")
    assert source.skeleton.names[torso] == "torso" and source.facing.angle_deg < 0.5
    genome = genome_from_dict(HEAD_LED, GenomeSpace.from_scene(scene))
    gazed = animate(scene, genome, 10).motion
    keep = [k for k, t in enumerate(gazed.times) if KEEP[0] <= t <= KEEP[1]]
    misses = []
    for k in keep:                       # as drawn: the torso box's front (z = 0.2) minus its back (-0.15)
        box = posed_mesh(source, gazed, k)[2]
        front, back = source.mesh.rigid[2].positions[:, 2] > 0, source.mesh.rigid[2].positions[:, 2] < 0
        misses.append(angle_deg(box[front].mean(0) - box[back].mean(0), TARGET - gazed.world()[k, torso, :3, 3])[0])
    assert max(misses) < 0.5, misses
    keys, heads, faces = export_faces(GLB_RESULT.result(scene, genome, 10)[0], head="torso")
    kept = (keys >= KEEP[0]) & (keys <= KEEP[1])
    place_r, place_t = source.placement[:3, :3], source.placement[:3, 3]
    assert angle_deg(faces[kept] @ place_r.T, TARGET - (heads[kept] @ place_r.T + place_t)).max() < 0.5


def test_its_added_eyes_sit_in_its_face(tmp_path):
    scene = place(load_scene(robot(tmp_path, 'eyes = "add"', head_rest_deg=180.0)))
    source = scene.motion_source
    world = source.sample([0.0]).world()[0]
    eyes = world[[source.rig.index("eye_l"), source.rig.index("eye_r")], :3, 3]
    assert np.all(eyes[:, 2] > 0.05), eyes                    # the head box spans z -0.1 .. 0.12; before: -0.09
    assert eyes[0, 0] > eyes[1, 0]                            # his left eye on his left (+x)


def test_a_body_facing_away_from_the_files_forward_is_refused_naming_face_forward(tmp_path):
    path = robot(tmp_path, turned=True)       # a VRM 0.x's -z facing kept, its VRM extension lost: glTF says +z
    with pytest.raises(SceneError) as e:
        place(load_scene(path))
    message = str(e.value)
    assert "\n" not in message and message.startswith(f"{path}:8: character.mesh:") and "face_forward = [0, 0, -1]" in message
    assert "180" in message and "joints" in message, message
    scene = place(load_scene(robot(tmp_path, "face_forward = [0.0, 0.0, -1.0]", turned=True)))
    genome = genome_from_dict(HEAD_LED, GenomeSpace.from_scene(scene))
    source, gazed = scene.motion_source, animate(scene, genome, 10).motion
    start = drawn_face(source, gazed, 0, nose=-1.0)
    assert angle_deg(start[1], [0.0, 0.0, 1.0])[0] < 2.0     # placed facing heading 0 (+z), as the scene says
    keep = [k for k, t in enumerate(gazed.times) if KEEP[0] <= t <= KEEP[1]]
    drawn = [drawn_face(source, gazed, k, nose=-1.0) for k in keep]
    assert angle_deg(np.array([f for _, f in drawn]), TARGET - np.array([c for c, _ in drawn])).max() < 5.0


def test_a_vrm0_facing_minus_z_as_declared_is_accepted(tmp_path):
    ext = {"VRM": {"humanoid": {"humanBones": [{"bone": "head", "node": 4}]}}}
    scene = place(load_scene(robot(tmp_path, turned=True, extra={"extensions": ext})))
    assert scene.motion_source.facing.angle_deg < 1.0


def test_a_clip_that_starts_looking_aside_is_explained_and_one_looking_back_refused(tmp_path):
    scene = place(load_scene(robot(tmp_path, idle_yaw_deg=60.0)))
    facing = scene.motion_source.facing
    assert facing.angle_deg < 1.0 and any("looks aside" in n and "60" in n for n in facing.notes), facing.notes
    with pytest.raises(SceneError, match=r"turned 150 deg from its body.*face_forward.*joints"):
        place(load_scene(robot(tmp_path, idle_yaw_deg=150.0)))


@pytest.mark.parametrize("value, said", [("[0.0, 0.0, 0.0]", "must not be zero"), ('"up"', "must be a list"),
                                         ("[0.0, 1.0]", "3 numbers")])
def test_bad_face_forward_is_refused_with_its_line(tmp_path, value, said):
    path = robot(tmp_path, f"face_forward = {value}")
    with pytest.raises(SceneError, match=rf"s.toml:10: character.face_forward: .*{said}"):
        place(load_scene(path))


def test_gazeiga_character_prints_the_face_and_takes_face_forward(tmp_path):
    write_glb(tmp_path / "r.glb", head_rest_deg=180.0)
    out = CliRunner().invoke(cli, ["character", str(tmp_path / "r.glb")])
    assert out.exit_code == 0, out.output
    assert "face:      forward (+0.00, +0.00, +1.00) in the file's axes" in out.output
    assert "0 deg from where its body faces" in out.output
    write_glb(tmp_path / "t.glb", turned=True)
    out = CliRunner().invoke(cli, ["character", str(tmp_path / "t.glb")])
    assert out.exit_code == 1 and "--face-forward 0 0 -1" in out.output and "--joint head=" in out.output, out.output
    out = CliRunner().invoke(cli, ["character", str(tmp_path / "t.glb"), "--face-forward", "0", "0", "-1"])
    assert out.exit_code == 0 and "forward (+0.00, +0.00, -1.00)" in out.output, out.output
