"""A scene with a set: [set] file, targets by node (mixed with a target on a path), the gaze point following
the node (against the node's motion computed from synthetic_gltf's constants), the set in the scene's digest
and in a run's copied files, and each bad input one line naming the file, line and key."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import with_genes
from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.errors import GazeigaError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.space import GenomeSpace
from gazeiga.review.create import RunOptions, create_run
from gazeiga.review.run import Run

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import synthetic_gltf as sg  # noqa: E402

SIGN = sg.sign_target(position=(-3.0, 0.0, 0.0))
DOOR = """[[target]]
name = "door"
node = "Door"
offset_min = [0.0, 1.5, 0.0]
offset_max = [0.0, 1.6, 0.0]
"""


def test_a_node_target_takes_its_box_as_offsets_mixed_with_a_path_target(tmp_path):
    scene = load_scene(sg.write_set_scene(tmp_path, sg.CAR_TARGET + SIGN + DOOR))
    assert scene.target_names == ("car", "sign", "door") and scene.ground is None and scene.set.file_name == "set.glb"
    car, door = scene.targets[0], scene.targets[2]
    np.testing.assert_allclose([car.offset_min, car.offset_max], sg.CAR_BOX, atol=1e-6)
    np.testing.assert_allclose([door.offset_min, door.offset_max], [[0, 1.5, 0], [0, 1.6, 0]])   # given: kept
    space = GenomeSpace.from_scene(scene)
    np.testing.assert_allclose(space.offset_min[0], sg.CAR_BOX[0], atol=1e-6)


def test_the_gaze_point_follows_the_car_node(tmp_path):
    scene = place(load_scene(sg.write_set_scene(tmp_path, sg.CAR_TARGET + SIGN)))
    offset = (0.5, 0.7, 0.2)
    genome = genome_from_dict({"target": "car", "offset": list(offset), "t_start": 0.2, "t_in": 0.6, "t_out": 3.6,
                               "t_end": 3.9, "blend": {"eye": 1.0, "head": 0.5, "chest": 0.2},
                               "threshold": {"eye": 0.0, "head": 0.0, "chest": 0.0},
                               "max": {"eye": 45.0, "head": 60.0, "chest": 30.0}}, GenomeSpace.from_scene(scene))
    result = animate(scene, genome, 30)
    keep = (result.times >= 0.6) & (result.times <= 3.6)
    expect = sg.car_position(result.times[keep]) + np.array(offset)    # the car does not turn: offset in world axes
    np.testing.assert_allclose(result.gaze_point[keep], expect, atol=1e-5)
    other = animate(scene, with_genes(genome, target="sign"), 30)
    assert np.abs(other.gaze_point[keep] - result.gaze_point[keep]).max() > 1.0


def test_the_set_is_in_the_scene_digest(tmp_path):
    path = sg.write_set_scene(tmp_path)
    before = load_scene(path).digest
    sg.write_set(tmp_path / "set.glb", units=1.001)
    assert load_scene(path).digest != before


def _error(tmp_path, **kwargs) -> str:
    with pytest.raises(GazeigaError) as e:
        load_scene(sg.write_set_scene(tmp_path, **kwargs))
    assert "\n" not in str(e.value)
    return str(e.value)


def test_a_node_not_in_the_set_is_refused_with_its_nodes(tmp_path):
    message = _error(tmp_path, targets=sg.CAR_TARGET.replace('"Car"', '"Taxi"'))
    assert message.endswith("shot.toml:19: target[0].node: " + str(tmp_path / "set.glb") + ": there is no node "
                            "'Taxi'; its nodes are Ground, Street, Car, Door, Camera, Sun")


def test_a_node_with_no_place_in_the_scene_is_refused(tmp_path):
    message = _error(tmp_path, targets=sg.CAR_TARGET.replace('"Car"', '"Lost"'), orphan=True)
    assert "shot.toml:19: target[0].node:" in message and "no position over time; link it into the scene" in message


def test_a_set_not_in_metres_is_refused_naming_the_file_and_the_fix(tmp_path):
    message = _error(tmp_path, units=100.0)
    assert "shot.toml:4: set.file:" in message and "210 m tall, so the set is not in metres" in message


@pytest.mark.parametrize("targets,head,expect", [
    (sg.CAR_TARGET + 'size = [1.0, 1.0, 1.0]\n', sg.SET_SCENE, "shot.toml:20: target[0].size: is for a target on a "
                                                                 "path; a node target moves and is drawn as its node"),
    (sg.CAR_TARGET, sg.SET_SCENE.replace('[set]\nfile = "set.glb"\n', ""), "target[0].node: names a node of the "
                                                                          "scene's set, and the scene has none"),
    (sg.CAR_TARGET, sg.SET_SCENE.replace('"set.glb"', '"set.bvh"'), "set.file: set.bvh: a BVH file is a take"),
    (sg.CAR_TARGET, sg.SET_SCENE.replace('"set.glb"', '"gone.glb"'), "gone.glb: cannot read the set (glTF) file"),
    (sg.CAR_TARGET, sg.SET_SCENE.replace('file = "set.glb"', 'file = "set.glb"\nscale = 2'), "shot.toml:5: "
                                                                                            "set.scale: unknown key"),
])
def test_bad_set_keys_are_one_line(tmp_path, targets, head, expect):
    assert expect in _error(tmp_path, targets=targets, head=head)


def test_a_run_copies_the_set_beside_its_scene(tmp_path):
    (tmp_path / "in").mkdir()
    scene_path = sg.write_set_scene(tmp_path / "in", sg.CAR_TARGET + SIGN)
    create_run(tmp_path / "run", scene_path, RunOptions(seed=3, ga=IGAConfig(generations=2)))
    assert (tmp_path / "run" / "set.glb").read_bytes() == (tmp_path / "in" / "set.glb").read_bytes()
    assert Run(tmp_path / "run").scene.set.file.names[2] == "Car"     # the copy reads back, with its digest


def test_the_example_shot_is_the_scripts_set_and_loads(tmp_path):
    """scenes/shot.toml reads scenes/sets/kerb-set.glb, which its script writes byte for byte (the file is
    generated, not hand-edited)."""
    import importlib.util

    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("make_kerb_set", root / "scenes" / "sets" / "make_kerb_set.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.kerb_set() == (root / "scenes" / "sets" / "kerb-set.glb").read_bytes()
    scene = place(load_scene(root / "scenes" / "shot.toml"))
    assert scene.target_names == ("taxi", "pedestrian", "sign", "door")
    taxi = scene.targets[0]
    np.testing.assert_allclose(taxi.gaze_point([0.0, 3.0, 6.0, 7.0], [0, 0, 0]),
                               [[-25, 0, 1.75], [-2.5, 0, 1.75], [20, 0, 1.75], [20, 0, 1.75]], atol=1e-5)


def test_a_node_with_no_mesh_is_a_point_target_at_its_origin(tmp_path):
    """A node with no mesh in or under it (an empty, a light) is looked at at its origin: its offset range is
    that point; one with meshes under it (Street holds the car) takes their box."""
    scene = load_scene(sg.write_set_scene(tmp_path, sg.CAR_TARGET.replace('"Car"', '"Sun"')
                                          + sg.CAR_TARGET.replace('"car"', '"street"').replace('"Car"', '"Street"')))
    sun, street = scene.targets
    np.testing.assert_array_equal([sun.offset_min, sun.offset_max], np.zeros((2, 3)))
    np.testing.assert_allclose(sun.gaze_point([0.0, 3.0], [0, 0, 0]), [[3, 10, 2]] * 2)
    np.testing.assert_allclose([street.offset_min, street.offset_max],
                               np.array(sg.CAR_BOX) + [sg.CAR_KEYS[0][1], 0, 0], atol=1e-6)   # the car at t = 0
