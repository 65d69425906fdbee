"""[character] node = "Hero": the skinned man of tests/synthetic_gltf.make_set(hero=True) read from inside the
set, standing where the set has him (checked against a forward kinematics of the set's JSON written here), his
gaze exported on his own nodes of the set file, and the bad keys refused in one line each."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim import geometry
from gazeiga.anim.gaze import animate
from gazeiga.anim.placed import place
from gazeiga.anim.scene import NodeCharacter
from gazeiga.errors import SceneError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.gltf_reader import load_gltf
from gazeiga.formats.gltf_shot import CHARACTER_ROOT, SHOT_ANIMATION, scene_shot_glb
from gazeiga.formats.gltf_writer import ANIMATION_NAME, glb_motion
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import synthetic_gltf as sg  # noqa: E402
from test_gltf_export import GENOME  # noqa: E402
from test_gltf_shot import worlds  # noqa: E402

FPS = 30
HEAD = sg.SET_SCENE.split("[character]")[0]
DOOR = '[[target]]\nname = "door"\nnode = "Door"\n'


def hero_scene(folder: Path, character: str = 'node = "Hero"', targets: str = DOOR, **set_kwargs) -> Path:
    """folder/set.glb (the set with him) and folder/shot.toml: the set's camera-less shot, [character] as given."""
    sg.write_set(folder / "set.glb", **{"hero": True, **set_kwargs})
    path = folder / "shot.toml"
    path.write_text(f"{HEAD}[character]\n{character}\n{targets}")
    return path


def fk(doc: dict, name: str, head_yaw_deg: float = 0.0) -> np.ndarray:
    """(4, 4) world transform of node `name` from the JSON's TRS, parents first; the head turned head_yaw_deg
    about its up (the Idle clip's key)."""
    nodes = doc["nodes"]
    parent = {c: k for k, n in enumerate(nodes) for c in n.get("children", [])}
    k, out = next(i for i, n in enumerate(nodes) if n.get("name") == name), np.eye(4)
    while k is not None:
        n, m = nodes[k], np.eye(4)
        x, y, z, w = n.get("rotation", [0, 0, 0, 1])
        m[:3, :3] = geometry.quaternion_matrix(np.array([w, x, y, z]))
        if n.get("name") == "Head":
            m[:3, :3] = geometry.rot_y(np.radians(head_yaw_deg))
        m[:3, 3] = n.get("translation", [0, 0, 0])
        out, k = m @ out, parent.get(k)
    return out


def test_he_is_read_from_the_set_with_his_clip(tmp_path):
    scene = load_scene(hero_scene(tmp_path))
    c = scene.character
    assert isinstance(c, NodeCharacter) and c.placement.clip == "HeroAction"
    assert {scene.set.file.names[k] for k in c.set_nodes} == {"Hero", "Hips", "Spine", "Chest", "Neck", "Head", "Hat",
                                                             "ShoulderL", "ShoulderR", "UpperLegL", "UpperLegR", "Body"}
    assert [cl.name for cl in c.mesh.clips] == ["HeroAction"]      # the car's and the camera's are not his
    assert scene.camera.mode == "static" and c.files() == ()       # the set file is copied as [set] file


def test_he_stands_where_the_set_puts_him(tmp_path):
    doc, _ = sg.make_set(hero=True)
    scene = place(load_scene(hero_scene(tmp_path)))
    names = scene.motion_source.skeleton.names
    world = scene.sample([0.0, 0.25]).world()
    np.testing.assert_allclose(world[0, names.index("Hips")], fk(doc, "Hips"), atol=1e-6)
    np.testing.assert_allclose(world[1, names.index("Head")], fk(doc, "Head", 20.0), atol=1e-6)   # his clip plays
    np.testing.assert_allclose(fk(doc, "Hips")[:3, 3], [1.0, 1.1, 0.0], atol=1e-9)   # Kerb's and Hero's turns in
    ground = scene.motion_source.ground.transforms([0.0])[0]
    np.testing.assert_allclose(ground[:3, 3], [1.0, 0.15, 0.0], atol=1e-6)            # his soles, 0.15 m up
    np.testing.assert_allclose(ground[:3, 2], [0.0, 0.0, -1.0], atol=1e-6)           # facing the street


def test_the_gaze_turns_his_face_to_a_node_target_in_the_shot_export(tmp_path):
    """A head-led genome at the door: in the keep phase his face (an FK of the export's first animation)
    points at the door's gaze point within 5 degrees; the export is the set file with his clip on his own
    nodes (no appended copy)."""
    scene = place(load_scene(hero_scene(tmp_path)))
    g = {**GENOME, "target": "door", "offset": [0.0, 1.0, 0.0]}
    base = glb_motion(scene, FPS)
    gazed = animate(scene, genome_from_dict(g, GenomeSpace.from_scene(scene)), FPS, base=base).motion
    raw, notes = scene_shot_glb(scene, base, gazed, FPS)
    (tmp_path / "shot.glb").write_bytes(raw)
    doc, _ = sg.read_glb(raw)
    before, _ = sg.make_set(hero=True)
    assert doc["nodes"] == before["nodes"] and CHARACTER_ROOT not in [n.get("name") for n in doc["nodes"]]
    assert [a["name"] for a in doc["animations"]] == [SHOT_ANIMATION, "CarAction", "CameraAction", "HeroAction",
                                                     ANIMATION_NAME]
    his = {k for k, n in enumerate(before["nodes"]) if n.get("name") in
           {"Hero", "Hips", "Spine", "Chest", "Neck", "Head", "Hat", "ShoulderL", "ShoulderR", "UpperLegL",
            "UpperLegR", "Body"}}
    assert {c["target"]["node"] for c in doc["animations"][-1]["channels"]} <= his
    out = load_gltf(tmp_path / "shot.glb")
    source, head = scene.motion_source, scene.motion_source.rig.index("head")
    times = np.array([0.1, 1.2, 1.6, 2.0])                 # before the shift, then its keep phase (1.0-2.2 s)
    m = worlds(out, out.clips[0], times)[:, out.names.index("Head")]
    face = np.array([geometry.unit(r[:3, :3] @ source.rig.look[head][:, 2]) for r in m])
    to = geometry.unit(scene.targets[0].gaze_point(times, g["offset"]) - m[:, :3, 3])
    angles = np.degrees(np.arccos(np.clip(np.sum(face * to, axis=1), -1, 1)))
    assert angles[0] > 10.0 and angles[1:].max() <= 5.0, angles
    car = out.names.index("Car")       # the set's own clips still play in the first animation
    np.testing.assert_allclose(worlds(out, out.clips[0], [2.0])[0, car, :3, 3], sg.car_position([2.0])[0], atol=1e-5)
    assert any("his own nodes" in n for n in notes)


@pytest.mark.parametrize("character, targets, key, says", [
    ('node = "Hero"\nposition = [1.0, 0.0, 0.0]', DOOR, "character.position", "the set places him and gives his "
     "size; move him in the set or use mesh = \"hero.glb\" (remove position)"),
    ('node = "Hero"\nmesh = "hero.glb"', DOOR, "character.mesh", "from his own file (mesh) or from the set (node), "
     "not both; remove one"),
    ('node = "Nobody"', DOOR, "character.node", "there is no node 'Nobody'; its nodes are Ground, Street, Car"),
    ('node = "Door"', DOOR, "character.node", "node 'Door' is a mesh with no skinned mesh on or under it, so no "
     "character; give node = one of the nodes that hold skins: Body"),
    ('node = "Hero"', '[[target]]\nname = "hat"\nnode = "Hat"\n', "target[0].node", "'Hat' is part of the "
     "character (node = 'Hero'), who cannot look at himself; give a node of the set outside him"),
])
def test_bad_keys_are_refused_in_one_line(tmp_path, character, targets, key, says):
    path = hero_scene(tmp_path, character, targets)
    with pytest.raises(SceneError) as e:
        load_scene(path)
    lines = path.read_text().splitlines()
    start = lines.index("[character]" if key.startswith("character") else "[[target]]")
    line = next(k for k in range(start, len(lines)) if lines[k].startswith(key.split(".")[-1])) + 1
    message = str(e.value)
    assert "\n" not in message and message.startswith(f"{path}:{line}: {key}: ") and says in message, message


def test_a_node_character_needs_a_set(tmp_path):
    path = tmp_path / "shot.toml"
    path.write_text(HEAD.split("[set]")[0] + '[camera]\nmode = "auto"\n[character]\nnode = "Hero"\n'
                    + sg.sign_target())
    with pytest.raises(SceneError, match=rf"^{path}:6: character.node: names a character inside the scene's set, "
                                         r"and the scene has none; add \[set\] file = \"set.glb\", or give mesh = "):
        load_scene(path)


def test_a_take_drives_him_from_where_the_set_has_him(tmp_path):
    """motion = "walk.bvh" on a node character: the take placed at his ground point and heading in the set,
    every joint where the same character from his own file, placed there by position and heading_deg, has it."""
    from test_gltf_retarget import WALK
    shutil.copy(WALK, tmp_path / "walk.bvh")
    node = place(load_scene(hero_scene(tmp_path, 'node = "Hero"\nmotion = "walk.bvh"\nstart_s = 0.5',
                                       hero={"limbs": True})))
    sg.write_glb(tmp_path / "hero.glb", limbs=True)
    text = (tmp_path / "shot.toml").read_text()
    (tmp_path / "own.toml").write_text(text.replace('node = "Hero"', 'mesh = "hero.glb"\nposition = [1.0, 0.15, 0.0]'
                                                    '\nheading_deg = 180.0'))
    own = place(load_scene(tmp_path / "own.toml"))
    times = np.linspace(0.0, 3.0, 7)
    a, b = node.sample(times).world(), own.sample(times).world()
    names = own.motion_source.skeleton.names
    for j, name in enumerate(names):
        if name == "Body":             # a skinned mesh's node: its transform poses nothing (glTF ignores it)
            continue
        np.testing.assert_allclose(a[:, node.motion_source.skeleton.names.index(name), :3, 3], b[:, j, :3, 3],
                                   atol=1e-6, err_msg=name)
    assert np.ptp(b[:, names.index("Hips"), 0]) > 0.5          # he walks
