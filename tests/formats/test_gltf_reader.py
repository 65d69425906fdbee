"""The glTF reader and the character it places: synthetic characters (every accessor type, odd axes and
units, a matrix node, rigid parts, every sampler), the bundled CC0 robot, VRM maps and bad input."""

from __future__ import annotations

import json
import struct
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim import geometry
from gazeiga.anim.character import place_character, rest_points, sample_channel
from gazeiga.anim.rig import map_humanoid
from gazeiga.errors import MotionError
from gazeiga.formats.bvh_reader import parse_bvh, take_of
from gazeiga.formats.gltf_reader import _node, gltf_files, load_gltf

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_gltf import glb, make_character, parts_rig, write_glb, write_gltf  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "scenes" / "characters" / "RobotExpressive.glb"


def head_height(source) -> float:
    world = source.sample([0.0]).world()[0]
    return float(world[source.rig.index("head"), 1, 3])


@pytest.mark.parametrize("weights,joints", [("float", "u8"), ("u8", "u16"), ("u16", "u8")])
def test_every_weight_and_joint_type_reads_the_same(tmp_path, weights, joints):
    write_glb(tmp_path / "c.glb", weights=weights, joints=joints)
    c = load_gltf(tmp_path / "c.glb")
    part = c.mesh.skinned[0]
    assert part.joints.dtype.kind == "i" and part.weights.dtype == np.float32
    np.testing.assert_allclose(part.weights.sum(axis=1), 1.0, atol=1e-6)      # 0.7 + 0.2 renormalised
    np.testing.assert_allclose(part.weights[0, :2], [0.7 / 0.9, 0.2 / 0.9], atol=3e-3)
    assert c.names[part.joint_index[part.joints[8, 0]]] == "Head"


def test_placed_in_metres_on_the_ground_with_its_mapping(tmp_path):
    write_glb(tmp_path / "c.glb")
    s = place_character(load_gltf(tmp_path / "c.glb"), clip="Idle")
    assert s.height_m == pytest.approx(1.75, abs=0.02)
    assert head_height(s) == pytest.approx(1.6, abs=1e-6)
    names = {r: s.skeleton.names[j] for r, j in s.rig.joints.items()}
    assert names == {"chest": "Chest", "neck": "Neck", "head": "Head", "eye_l": "gazeiga:eye_l",
                     "eye_r": "gazeiga:eye_r"}
    world = s.sample([0.0]).world()[0]
    lo = min(p[:, 1].min() for p in rest_points(s.mesh, world))
    assert lo == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(s.rig.look_frames(world[None], "head")[0, :3, :3], np.eye(3), atol=1e-6)


def test_odd_axes_and_centimetres_under_a_scaled_armature_are_the_same_character(tmp_path):
    write_glb(tmp_path / "plain.glb")
    write_glb(tmp_path / "odd.glb", odd_axes=True, matrix_node=True)
    plain = place_character(load_gltf(tmp_path / "plain.glb"), clip="Idle")
    odd = place_character(load_gltf(tmp_path / "odd.glb"), clip="Idle")
    assert odd.height_m == pytest.approx(plain.height_m, abs=1e-4)
    for t in (0.0, 0.3, 0.61):
        wp, wo = plain.sample([t]).world()[0], odd.sample([t]).world()[0]
        hp, ho = plain.rig.look_frames(wp[None], "head")[0], odd.rig.look_frames(wo[None], "head")[0]
        np.testing.assert_allclose(ho, hp, atol=1e-5)       # the face's axes from the rest pose, in metres
        pts_p = np.concatenate(rest_points(plain.mesh, wp))
        pts_o = np.concatenate(rest_points(odd.mesh, wo))
        np.testing.assert_allclose(np.sort(pts_o, axis=0), np.sort(pts_p, axis=0), atol=1e-5)  # the hat too


def test_a_matrix_node_is_decomposed():
    R = geometry.rot_y(0.4) @ geometry.rot_x(-0.3)
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = R * 2.0, (1.0, 2.0, 3.0)

    class N:
        name, matrix, translation, rotation, scale = "m", m.T.ravel().tolist(), None, None, None

    node = _node(N, 0, Path("x.glb"))
    np.testing.assert_allclose(node.translation, (1, 2, 3))
    np.testing.assert_allclose(node.scale, (2, 2, 2))
    np.testing.assert_allclose(geometry.quaternion_matrix(node.rotation), R, atol=1e-9)


def test_samplers_linear_step_cubicspline():
    keys = np.array([0.0, 1.0])
    v = np.array([[0.0, 0, 0], [2.0, 0, 0]])
    t = np.array([-1.0, 0.25, 0.5, 1.0, 3.0])
    np.testing.assert_allclose(sample_channel(keys, v, "LINEAR", t, False)[:, 0], [0, 0.5, 1.0, 2.0, 2.0])
    np.testing.assert_allclose(sample_channel(keys, v, "STEP", t, False)[:, 0], [0, 0, 0, 2.0, 2.0])
    tangents = np.stack([np.zeros_like(v), v, np.zeros_like(v)], axis=1)
    cubic = sample_channel(keys, tangents, "CUBICSPLINE", t, False)[:, 0]
    np.testing.assert_allclose(cubic, [0, 2 * (3 * 0.25**2 - 2 * 0.25**3), 1.0, 2.0, 2.0])
    q = geometry.quaternions(geometry.rot_y(np.array([0.0, 1.0])))
    half = sample_channel(keys, q, "LINEAR", np.array([0.5]), True)
    np.testing.assert_allclose(geometry.quaternion_matrix(half)[0], geometry.rot_y(0.5), atol=1e-9)


@pytest.mark.parametrize("kind", ["LINEAR", "STEP", "CUBICSPLINE"])
def test_the_clip_turns_the_head_and_loops(tmp_path, kind):
    write_glb(tmp_path / "c.glb", interpolation=kind, clip_s=1.0)
    s = place_character(load_gltf(tmp_path / "c.glb"), clip="Idle")
    m = s.sample([0.25, 1.25, 0.75])
    head = m.world()[:, s.rig.index("head"), :3, :3]
    yaw = np.degrees(np.arctan2(head[:, 0, 2], head[:, 2, 2]))
    assert yaw[0] == pytest.approx(20.0 if kind != "STEP" else 20.0, abs=1e-4)   # a key: every sampler hits it
    assert yaw[1] == pytest.approx(yaw[0], abs=1e-6)                              # looped
    assert yaw[2] == pytest.approx(-20.0, abs=1e-4)


def test_gltf_with_bin_beside_it_and_data_uris_read_the_same(tmp_path):
    path = write_gltf(tmp_path)
    write_glb(tmp_path / "u.glb", data_uri=True)
    a, b = load_gltf(path), load_gltf(tmp_path / "u.glb")
    np.testing.assert_array_equal(a.mesh.skinned[0].positions, b.mesh.skinned[0].positions)
    assert gltf_files(path) == [path, (tmp_path / "hero.bin").resolve()]
    hat = a.mesh.rigid[0].joint
    assert len(a.mesh.rigid) == 1 and a.names[hat] == "Hat" and a.names[a.parents[hat]] == "Head"
    assert a.mesh.rigid[0].colors[0].tolist() == [26, 51, 178, 255]


@pytest.mark.parametrize("version", ["0", "1"])
def test_vrm_humanoid_map_comes_first(tmp_path, version):
    neck = 3                          # the node named Neck: the map says it is the head
    bones = {"head": neck, "chest": 1, "neck": 0}
    ext = ({"VRM": {"humanoid": {"humanBones": [{"bone": b, "node": n} for b, n in bones.items()]}}} if version == "0"
           else {"VRMC_vrm": {"humanoid": {"humanBones": {b: {"node": n} for b, n in bones.items()}}}})
    write_glb(tmp_path / "a.vrm", extra={"extensions": ext}, turned=version == "0")    # VRM 0.x: facing -z, left at -x
    c = load_gltf(tmp_path / "a.vrm")
    s = place_character(c)
    assert s.skeleton.names[s.rig.index("head")] == "Neck" and s.rig.how["head"] == "VRM humanoid map"
    world = s.sample([0.0]).world()
    forward = s.rig.look_frames(world, "head")[0, :3, 2]
    np.testing.assert_allclose(forward, [0, 0, 1], atol=1e-6)    # VRM 0.x faces -z in its file: turned about


@pytest.mark.parametrize("head_draws", [False, True])
def test_roles_map_to_the_skins_joints_never_to_mesh_nodes_named_like_body_parts(tmp_path, head_draws):
    """Skinned mesh nodes `Robot_Head`, `Robot_ArmLeft` ... under the armature beside the bones `head`,
    `chest`, `upperarm.l`: the roles are the bones; a bone that also draws a mesh (head_draws) is a joint."""
    doc, data = parts_rig()
    if head_draws:
        head = next(k for k, n in enumerate(doc["nodes"]) if n["name"] == "head")
        doc["nodes"][head]["mesh"] = 1
    (tmp_path / "parts.glb").write_bytes(glb(doc, data))
    s = place_character(load_gltf(tmp_path / "parts.glb"), clip="Idle")
    names = {r: s.skeleton.names[j] for r, j in s.rig.joints.items() if r in ("chest", "neck", "head")}
    assert names == {"chest": "chest", "neck": "neck", "head": "head"}
    roles = {r: s.skeleton.names[j] for r, j in map_humanoid(s.skeleton)[0].items()}
    assert roles["hips"] == "hips" and roles["upper_arm_l"] == "upperarm.l" and roles["hand_r"] == "hand.r"
    take = take_of(parse_bvh((ROOT / "scenes" / "motions" / "cmu-131_01-walk.bvh").read_text()))
    driven = place_character(load_gltf(tmp_path / "parts.glb"), take=take, duration_s=1.0)   # retargeted onto it
    assert driven.skeleton.names[driven.rig.index("head")] == "head"


def test_the_bundled_robot():
    c = load_gltf(ROBOT)
    assert len(c.clips) == 14 and c.mesh.skinned and c.mesh.rigid
    with pytest.raises(MotionError, match=r"4\.4\d m tall .* scale = 0\.39"):
        place_character(c, clip="Idle")
    s = place_character(c, clip="Idle", scale=0.4)
    assert s.skeleton.names[s.rig.index("head")] == "Head" and s.rig.virtual_eyes
    t0 = time.perf_counter()
    load_gltf(ROBOT)
    assert time.perf_counter() - t0 < 5.0      # the speed goal is in benchmarks/; this catches a 10x slip


def _bad(tmp_path, raw: bytes, *match, name="bad.glb"):
    path = tmp_path / name
    path.write_bytes(raw)
    with pytest.raises(MotionError) as e:
        load_gltf(path)
    message = str(e.value)
    assert "\n" not in message and message.startswith(str(path))
    for m in match:
        assert m in message, message
    return message


def test_bad_input_is_one_line_with_what_to_do(tmp_path):
    doc, data = make_character()
    good = glb(doc, data)
    _bad(tmp_path, b"Kaydara FBX Binary  \0" + b"x" * 100, "not a glTF file", "export")
    _bad(tmp_path, good[:-10], "cut short")
    _bad(tmp_path, good[:12] + struct.pack("<II", 10**6, 0x4E4F534A) + good[20:], "past the file's end")
    _bad(tmp_path, b'{"asset": {"version": "2.0"},\n "nodes": [\n', "broken JSON at line 3", name="bad.gltf")
    for key, value, said in (("extensionsRequired", ["KHR_draco_mesh_compression"], "without compression"),
                             ("extensionsRequired", ["EXT_meshopt_compression"], "does not read")):
        _bad(tmp_path, glb({**doc, key: value}, data), said)
    short = json.loads(json.dumps(doc))
    short["accessors"][0]["count"] = 10**6
    _bad(tmp_path, glb(short, data), "accessors[0]: byteOffset 0 + 1000000 elements of 12 bytes", "past the 192 "
         "bytes of its bufferViews[0]")
    outside = json.loads(json.dumps(doc))
    outside["buffers"][0]["uri"] = "../secret.bin"
    (tmp_path.parent / "secret.bin").write_bytes(data)
    _bad(tmp_path, json.dumps(outside).encode(), "leaves the file's folder", name="out.gltf")


def test_clip_head_and_skin_errors(tmp_path):
    write_glb(tmp_path / "c.glb")
    c = load_gltf(tmp_path / "c.glb")
    with pytest.raises(MotionError, match="clip 'Walk' is not in .*its clips are 'Idle'"):
        place_character(c, clip="Walk")
    doc, data = make_character()
    for k, n in enumerate(doc["nodes"]):
        n["name"] = f"bone{k}"
    (tmp_path / "nohead.glb").write_bytes(glb(doc, data))
    with pytest.raises(MotionError, match="which joint is the (head|chest).*joints ="):
        place_character(load_gltf(tmp_path / "nohead.glb"))
    doc, data = make_character()
    del doc["nodes"][-2]["skin"]                 # the body without its skin: one rigid part at the root
    doc["nodes"][-1].pop("mesh")
    (tmp_path / "noskin.glb").write_bytes(glb(doc, data))
    with pytest.raises(MotionError, match="no skin"):
        place_character(load_gltf(tmp_path / "noskin.glb"))


def test_more_bad_input(tmp_path):
    doc, data = make_character()
    huge = tmp_path / "huge.glb"
    with open(huge, "wb") as f:
        f.truncate(65 << 20)
    with pytest.raises(MotionError, match=r"huge\.glb: 65\.0 MB is too large .*at most 64 MB"):
        load_gltf(huge)
    image = json.loads(json.dumps(doc))
    image["images"] = [{"uri": "/etc/passwd"}]
    image["textures"] = [{"source": 0}]
    image["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    image["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = 0     # any VEC accessor will do
    _bad(tmp_path, glb(image, data), "leaves the file's folder", "nothing outside")
    _bad(tmp_path, glb({**doc, "asset": {"version": "1.0"}}, data), "glTF version '1.0'", "2.0")
    _bad(tmp_path, b'{"nodes": []}', "no glTF", name="x.gltf")
    wrong = json.loads(json.dumps(doc))
    wrong["accessors"][0]["count"] = "many"
    _bad(tmp_path, glb(wrong, data), "accessors[0].count is 'many', not a whole number")
    wrong["accessors"][0]["count"] = 16
    wrong["meshes"][0]["primitives"] = 5
    _bad(tmp_path, glb(wrong, data), "does not follow the glTF schema")


def test_a_bad_character_makes_no_run(tmp_path):
    from click.testing import CliRunner

    from gazeiga.cli import cli

    (tmp_path / "hero.glb").write_bytes(b"glTF" + struct.pack("<II", 2, 999) + b"\0" * 8)
    scene = (ROOT / "scenes" / "character.toml").read_text().replace("characters/RobotExpressive.glb", "hero.glb")
    (tmp_path / "s.toml").write_text(scene)
    done = CliRunner().invoke(cli, ["new", str(tmp_path / "run"), "--scene", str(tmp_path / "s.toml"), "--no-render"])
    assert done.exit_code == 1 and "hero.glb" in done.output and "export it again" in done.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hero.glb", "s.toml"]
