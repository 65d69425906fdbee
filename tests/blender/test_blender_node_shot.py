"""The shot export of a character inside the set ([character] node = "Hero", tests/synthetic_gltf.make_set(hero=True))
opened by Blender's own glTF importer: his armature plays the export's first animation ("gazeiga shot", the gaze
on his own nodes), his head bone where an FK of the export puts it, the car moving as the set moves it.
`make test-blender` runs it (skipped without Blender)."""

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
import synthetic_gltf as sg  # noqa: E402
from test_blender_shot import TO_BLENDER, _rotation  # noqa: E402
from test_gltf_shot import worlds  # noqa: E402
from test_node_character import DOOR, GENOME, hero_scene  # noqa: E402

from gazeiga.anim.character import Clip  # noqa: E402
from gazeiga.anim.gaze import animate  # noqa: E402
from gazeiga.anim.placed import place  # noqa: E402
from gazeiga.formats.genome_json import genome_from_dict  # noqa: E402
from gazeiga.formats.gltf_reader import load_gltf  # noqa: E402
from gazeiga.formats.gltf_shot import SHOT_ANIMATION, scene_shot_glb  # noqa: E402
from gazeiga.formats.gltf_writer import ANIMATION_NAME, glb_motion  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402
from gazeiga.ga.space import GenomeSpace  # noqa: E402

BLENDER = shutil.which("blender")
pytestmark = [pytest.mark.blender, pytest.mark.skipif(BLENDER is None, reason="no blender (make test-blender installs it)")]


def test_blender_opens_the_node_characters_shot_with_his_armature_on_the_gaze(tmp_path):
    scene = place(load_scene(hero_scene(tmp_path, targets=DOOR)))
    g = genome_from_dict({**GENOME, "target": "door", "offset": [0.0, 1.0, 0.0]}, GenomeSpace.from_scene(scene))
    base = glb_motion(scene, 30)
    raw, _ = scene_shot_glb(scene, base, animate(scene, g, 30, base=base).motion, 30)
    exported = tmp_path / "shot.glb"
    exported.write_bytes(raw)
    times = [0.1, 1.6, 2.0]
    out = tmp_path / "blender.json"
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                           str(HERE / "blender_shot.py"), "--", str(exported), "Head", str(out), *map(str, times)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    blender = json.loads(out.read_text())
    objects = blender["objects"]
    assert all(objects[n]["action"] and objects[n]["action"].startswith(SHOT_ANIMATION)
               for n in ("Car", blender["armature"])), objects
    shot = load_gltf(exported)
    k = shot.names.index("Head")
    gaze = next(c for c in shot.clips if c.name == ANIMATION_NAME)        # his gaze clip alone, read by us
    head, rest = worlds(shot, gaze, times)[:, k], worlds(shot, Clip("rest", ()), [0.0])[0, k]
    for t, m in zip(times, head):
        seen = blender["frames"][str(t)]
        np.testing.assert_allclose(np.array(seen["head"])[:3, 3], TO_BLENDER @ m[:3, 3], atol=1e-3, err_msg=str(t))
        ours = TO_BLENDER @ _rotation(m) @ _rotation(rest).T @ TO_BLENDER.T       # his head's turn from rest
        theirs = _rotation(seen["head"]) @ _rotation(blender["rest"]).T
        assert np.degrees(np.arccos(np.clip((np.trace(ours.T @ theirs) - 1) / 2, -1, 1))) < 0.5, t
        np.testing.assert_allclose(np.array(seen["objects"]["Car"])[:3, 3], TO_BLENDER @ sg.car_position([t])[0],
                                   atol=1e-3)
