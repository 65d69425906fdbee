"""A character inside a set made in Blender ([character] node = ...): tests/blender/blender_node_set.py builds the
set in Blender (an armature under a moved, turned empty, its skinned mesh parented to it, an action on its head)
and exports it with Blender's own glTF exporter, which binds the skin in the set's world; gazeiga reads him by
the armature's node or by his mesh's, stands him where Blender has his bones, facing where Blender's armature
faces, and his gaze in the shot export turns his face to the door. `make test-blender` runs it."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parent / "formats"))
from test_blender_shot import TO_BLENDER  # noqa: E402  (glTF -> Blender; .T: Blender -> glTF)
from test_gltf_export import GENOME  # noqa: E402
from test_gltf_shot import worlds  # noqa: E402

from gazeiga.anim import geometry  # noqa: E402
from gazeiga.anim.gaze import animate  # noqa: E402
from gazeiga.anim.placed import place  # noqa: E402
from gazeiga.formats.genome_json import genome_from_dict  # noqa: E402
from gazeiga.formats.gltf_reader import load_gltf  # noqa: E402
from gazeiga.formats.gltf_shot import scene_shot_glb  # noqa: E402
from gazeiga.formats.gltf_writer import glb_motion  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402
from gazeiga.ga.space import GenomeSpace  # noqa: E402

BLENDER = shutil.which("blender")
pytestmark = [pytest.mark.blender, pytest.mark.skipif(BLENDER is None, reason="no blender (make test-blender installs it)")]
SCENE = """name = "blender-hero"
duration_s = 3.0
[set]
file = "set.glb"
[camera]
mode = "static"
position = [0.0, 3.0, 10.0]
look_at = [0.0, 1.0, -4.0]
[character]
node = "{node}"
[[target]]
name = "door"
node = "Door"
"""


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("blender-hero")
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                           str(HERE / "blender_node_set.py"), "--", str(folder / "set.glb"), str(folder / "set.json")],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return folder, json.loads((folder / "set.json").read_text())


@pytest.mark.parametrize("node", ["Hero", "HeroBody"])
def test_he_stands_and_faces_where_blender_has_him_and_gazes_at_the_door(made, node):
    folder, blender = made
    (folder / f"{node}.toml").write_text(SCENE.format(node=node))
    scene = place(load_scene(folder / f"{node}.toml"))
    assert scene.character.placement.clip == "HeroAction"
    names = scene.motion_source.skeleton.names
    world = scene.sample([0.0]).world()[0]
    for bone, at in blender["bones"].items():
        np.testing.assert_allclose(world[names.index(bone), :3, 3], TO_BLENDER.T @ at, atol=1e-4, err_msg=bone)
    ahead = TO_BLENDER.T @ (np.array(blender["armature"])[:3, :3] @ [0.0, -1.0, 0.0])   # Blender's front is -y
    np.testing.assert_allclose(scene.motion_source.ground.transforms([0.0])[0, :3, 2], ahead, atol=1e-6)
    g = genome_from_dict({**GENOME, "target": "door", "offset": [0.0, 1.0, 0.0]}, GenomeSpace.from_scene(scene))
    base = glb_motion(scene, 30)
    raw, _ = scene_shot_glb(scene, base, animate(scene, g, 30, base=base).motion, 30)
    (folder / "shot.glb").write_bytes(raw)
    out = load_gltf(folder / "shot.glb")
    head = scene.motion_source.rig.index("head")
    times = np.array([0.1, 1.2, 1.6, 2.0])                   # before the shift, then its keep phase
    m = worlds(out, out.clips[0], times)[:, out.names.index("Head")]
    face = np.array([geometry.unit(r[:3, :3] @ scene.motion_source.rig.look[head][:, 2]) for r in m])
    to = geometry.unit(scene.targets[0].gaze_point(times, [0.0, 1.0, 0.0]) - m[:, :3, 3])
    angles = np.degrees(np.arccos(np.clip(np.sum(face * to, axis=1), -1, 1)))
    print(node, "face to the door in the keep phase (deg):", np.round(angles, 2))
    assert angles[0] > 10.0 and angles[1:].max() <= 5.0, angles
