"""The set reader (`formats.gltf_set`) and the set's pure API (`anim.shot_set`) on the synthetic set: its node
tree and matrices, every animation played together, the hold after each one's end, cameras, and bad input
(each one line naming the file and what to do). Expected values come from synthetic_gltf's constants."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim import geometry
from gazeiga.errors import MotionError, SceneError
from gazeiga.formats.gltf_set import load_set

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import synthetic_gltf as sg  # noqa: E402


@pytest.fixture
def set_file(tmp_path):
    sg.write_set(tmp_path / "set.glb")
    return load_set(tmp_path / "set.glb")


def test_nodes_their_kinds_and_the_hierarchy(set_file):
    s = set_file
    assert dict(zip(s.names, s.kinds)) == {"Ground": "mesh", "Street": "empty", "Car": "mesh", "Door": "mesh",
                                           "Camera": "camera", "Sun": "light"}
    assert s.names[s.parents[s.index("Car")]] == "Street"
    assert any("light" in w and "ignored" in w for w in s.warnings)


def test_the_car_drives_under_its_parent_and_holds_after_its_end(set_file):
    times = np.array([0.0, 1.0, 2.5, 4.0, 5.5])
    got = set_file.world(set_file.index("Car"), times)[:, :3, 3]
    np.testing.assert_allclose(got, sg.car_position(times), atol=1e-5)
    assert set_file.animated() == {set_file.index("Car"): (0.0, 4.0), set_file.index("Camera"): (0.0, 3.0)}
    assert set_file.duration_s == 4.0


def test_a_matrix_node_is_placed_by_its_matrix(set_file):
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (0.0, 2.1) for z in (-0.05, 0.05)])
    world = corners @ geometry.rot_y(np.radians(sg.DOOR_YAW_DEG)).T + np.array(sg.DOOR_AT)
    box = set_file.bounds(set_file.index("Door"), [0.0, 3.0])
    for b in box:            # static: the same at every time
        np.testing.assert_allclose(b, [world.min(axis=0), world.max(axis=0)], atol=1e-5)
    np.testing.assert_allclose(set_file.extent(set_file.index("Door")), sg.DOOR_BOX, atol=1e-5)


def test_animations_play_together_each_by_its_sampler(set_file):
    """The camera's CUBICSPLINE dolly (zero tangents: Hermite's 3s^2 - 2s^3) and STEP turn run alongside the
    car's LINEAR drive, all from t = 0."""
    cam = set_file.cameras[0]
    times = np.array([0.0, 0.75, 1.5, 1.99, 2.0, 3.0, 4.0])
    pose = set_file.rigid(cam.node, times)
    s = np.clip(times / 3.0, 0, 1)
    expect = np.array(sg.CAMERA_FROM) + (3 * s**2 - 2 * s**3)[:, None] * np.subtract(sg.CAMERA_TO, sg.CAMERA_FROM)
    np.testing.assert_allclose(pose[:, :3, 3], expect, atol=1e-5)
    look = -pose[:, :3, 2]                      # a glTF camera looks down its -z: rot_y(yaw) @ (0, 0, -1)
    yaw = np.degrees(np.arctan2(-look[:, 0], -look[:, 2]))
    np.testing.assert_allclose(yaw, np.where(times >= 2.0, sg.CAMERA_YAW_DEG, 0.0), atol=1e-4)
    assert (cam.name, cam.aspect, cam.znear, cam.zfar) == ("Camera", sg.SET_ASPECT, 0.1, None)
    assert cam.yfov_deg == pytest.approx(np.degrees(sg.SET_YFOV))


def test_a_name_not_in_the_file_is_refused_with_the_names_it_has(set_file):
    with pytest.raises(SceneError, match=r"set\.glb: there is no node 'Taxi'; its nodes are Ground, Street, Car"):
        set_file.index("Taxi")


def test_a_node_outside_the_scene_has_no_position(tmp_path):
    sg.write_set(tmp_path / "set.glb", orphan=True)
    s = load_set(tmp_path / "set.glb")
    assert "Lost" not in s.names
    with pytest.raises(SceneError, match=r"set\.glb: node 'Lost' is in the file but in none of its scene's .*"
                                         "no position over time; link it into the scene"):
        s.index("Lost")


def test_a_set_in_centimetres_is_named_with_the_fix(tmp_path, set_file):
    assert set_file.units_problem() is None
    sg.write_set(tmp_path / "cm.glb", units=100.0)
    message = load_set(tmp_path / "cm.glb").units_problem()
    assert "cm.glb: its contents are 210 m tall, so the set is not in metres" in message
    assert "export it in metres" in message and "\n" not in message


def test_an_orthographic_camera_is_listed_as_ignored_and_refused_only_when_a_scene_looks_through_it(tmp_path):
    """A set may hold an orthographic camera beside its shot's (Khronos' Cameras sample does): the set loads
    without it, saying so; a file camera on it is one line naming the node and the fix."""
    from gazeiga.formats.scene_toml import load_scene

    sg.write_set(tmp_path / "o.glb", camera="orthographic")
    f = load_set(tmp_path / "o.glb")
    assert f.cameras == () and f.kinds[f.index("Camera")] == "camera"
    assert any(w.startswith("orthographic camera(s) ignored: Camera") for w in f.warnings)
    scene = sg.write_set_scene(tmp_path, head=sg.SET_SCENE.replace('mode = "static"', 'mode = "file"\nnode = "Camera"')
                               .replace("position = [0.0, 3.0, 10.0]\n", "").replace("look_at = [0.0, 1.0, -4.0]\n", "")
                               .replace("yfov_deg = 50.0\n", ""), camera="orthographic")
    with pytest.raises(SceneError, match=r"camera.node: .*set\.glb: camera 'Camera' is orthographic, and gazeiga draws "
                                         r"a perspective camera only; make it perspective"):
        load_scene(scene)


def _gltf(tmp_path, edit) -> Path:
    doc, data = sg.make_set()
    doc["buffers"][0]["uri"] = "set.bin"
    (tmp_path / "set.bin").write_bytes(data)
    edit(doc)
    (tmp_path / "set.gltf").write_text(json.dumps(doc))
    return tmp_path / "set.gltf"


def test_a_gltf_with_its_bin_reads_as_the_glb_and_its_digest_covers_the_bin(tmp_path, set_file):
    path = _gltf(tmp_path, lambda d: None)
    s = load_set(path)
    np.testing.assert_allclose(s.world(s.index("Car"), [2.0]), set_file.world(set_file.index("Car"), [2.0]))
    before = s.digest
    raw = bytearray((tmp_path / "set.bin").read_bytes())
    raw[-1] ^= 1
    (tmp_path / "set.bin").write_bytes(bytes(raw))
    assert load_set(path).digest != before


@pytest.mark.parametrize("edit,message", [
    (lambda d: d["buffers"][0].update(uri="../outside.bin"), r"set\.gltf: the uri '\.\./outside\.bin' leaves the "
                                                            "file's folder"),
    (lambda d: d.update(extensionsRequired=["KHR_draco_mesh_compression"]), r"set\.gltf: it requires "
                                                                           "KHR_draco_mesh_compression"),
    (lambda d: d["accessors"][0].update(count=10_000), r"set\.gltf: accessors\[0\]: .* past the .* export it again"),
    (lambda d: d["cameras"][0]["perspective"].update(yfov=4.0), r"set\.gltf: cameras\[0\] .*yfov must be in \(0, "
                                                               r"pi\)"),
    (lambda d: d["animations"][0]["samplers"][0].update(interpolation="BEZIER"), r"set\.gltf: animations\[0\] "
                                                                                r"\(CarAction\).*BEZIER"),
])
def test_bad_input_is_one_line_naming_the_file_and_the_fix(tmp_path, edit, message):
    with pytest.raises(MotionError, match=message) as e:
        load_set(_gltf(tmp_path, edit))
    assert "\n" not in str(e.value)


def test_a_set_over_the_size_cap_is_refused_unread(tmp_path):
    path = tmp_path / "huge.glb"
    with open(path, "wb") as f:
        f.truncate((64 << 20) + 1)              # sparse: nothing is written, nor read
    with pytest.raises(MotionError, match=r"huge\.glb: 64\.0 MB is too large for a set \(glTF\) \(at most 64 MB\)"):
        load_set(path)


def test_a_skinned_mesh_in_a_set_stands_as_its_skin_poses_it(tmp_path):
    """A set holding a skinned character (the synthetic one): its skin at t = 0 as the reference linear blend
    skinning (`anim.skin.skin_positions`) poses it, and the box of its node the box of those vertices."""
    from gazeiga.anim.skin import skin_positions

    sg.write_glb(tmp_path / "hero.glb")
    s = load_set(tmp_path / "hero.glb")
    part = s.mesh.skinned[0]
    world = s.worlds([0.0])
    positions, normals = s.skinned(part, world)
    np.testing.assert_allclose(positions[0], skin_positions(part, world[0]), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(normals[0], axis=1), 1.0, atol=1e-9)
    assert any(w.startswith("skinned meshes are drawn in the pose their skin has at t = 0 (one is the gazing "
                            "character with [character] node = ") for w in s.warnings), s.warnings


def test_a_skinned_node_s_box_holds_its_skinned_mesh_whatever_the_file_s_node_order(tmp_path):
    """The skinned man inside the set, his "Kerb" listed as the scene's first root though his nodes come last in
    the file (so depth-first positions and file indices differ, as in Blender's files): the box of "Hero" is
    his body's, 1.75 m tall, where the set stands him (x 1, z 0 in the world), not his armature's origin alone."""
    doc, blob = sg.make_set(hero=True)
    roots = doc["scenes"][0]["nodes"]
    doc["scenes"][0]["nodes"] = roots[-1:] + roots[:-1]
    (tmp_path / "set.glb").write_bytes(sg.glb(doc, blob))
    f = load_set(tmp_path / "set.glb")
    lo, hi = f.bounds(f.index("Hero"), [0.0])[0]
    assert hi[1] - lo[1] == pytest.approx(1.75, abs=0.1)
    np.testing.assert_allclose((lo + hi)[[0, 2]] / 2, [1.0, 0.0], atol=0.3)


def test_one_node_s_world_is_its_column_of_every_node_s(tmp_path):
    """`world` poses a node's chain of parents only; it must equal the whole set's `worlds` for every node,
    the skinned man's bones three and more levels deep included."""
    sg.write_set(tmp_path / "set.glb", hero=True)
    f = load_set(tmp_path / "set.glb")
    t = np.linspace(0.0, 5.0, 23)
    every = f.worlds(t)
    for k in range(len(f.names)):
        np.testing.assert_allclose(f.world(k, t), every[:, k], atol=1e-12, err_msg=f.names[k])
