"""The shot export opened by Blender's own glTF importer (Debian's `blender -b`), as a user opens it: the car,
the door and the camera of the set made in Blender (tests/data/shots/kerb-shot.glb) where the set file puts
them at each time, and the character's armature where the scene places him, his head turned to the target
in the keep phase. `make test-blender` runs it (skipped without Blender)."""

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
from test_gltf_export import GENOME  # noqa: E402
from test_gltf_shot import SET, shot, worlds  # noqa: E402

from gazeiga.anim import geometry  # noqa: E402
from gazeiga.formats.gltf_reader import load_gltf  # noqa: E402
from gazeiga.formats.gltf_shot import SHOT_ANIMATION  # noqa: E402

BLENDER = shutil.which("blender")
pytestmark = [pytest.mark.blender, pytest.mark.skipif(BLENDER is None, reason="no blender (make test-blender installs it)")]
TO_BLENDER = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])   # glTF's y up -> Blender's z up


def test_blender_opens_the_shot_with_the_set_and_the_armature_in_place(tmp_path):
    scene, raw, _ = shot(tmp_path, extra='clip = "Idle"\nheading_deg = 30.0\nposition = [0.5, 0.0, 0.5]')
    exported = tmp_path / "shot.glb"
    source = scene.motion_source
    head = source.rig.index("head")
    times = [0.1, 1.6, 2.0, 3.5]          # before the gaze shift, its keep phase (1.0-2.2 s), the car past x = 0
    out = tmp_path / "blender.json"
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                           str(HERE / "blender_shot.py"), "--", str(exported), source.skeleton.names[head], str(out),
                           *map(str, times)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    blender = json.loads(out.read_text())
    objects = blender["objects"]
    assert {objects[n]["type"] for n in ("Car", "Door", "Camera")} == {"MESH", "CAMERA"}
    assert all(objects[n]["action"] and objects[n]["action"].startswith(SHOT_ANIMATION) for n in
               ("Car", "Camera", blender["armature"])), objects
    the_set = load_gltf(SET)
    set_world = worlds(the_set, _together(the_set), times)       # the set file's own nodes, all clips at once
    for t, at in zip(times, set_world):
        seen = {n: np.array(m) for n, m in blender["frames"][str(t)]["objects"].items()}
        for name in ("Car", "Door", "Camera"):
            np.testing.assert_allclose(seen[name][:3, 3], TO_BLENDER @ at[the_set.names.index(name), :3, 3], atol=1e-3,
                                       err_msg=f"{name} at {t} s")
        camera = at[the_set.names.index("Camera"), :3, :3]       # a glTF camera looks down its -z, as Blender's
        np.testing.assert_allclose(geometry.unit(seen["Camera"][:3, :3] @ [0, 0, -1.0]),
                                   TO_BLENDER @ geometry.unit(camera @ [0, 0, -1.0]), atol=1e-3)
    # His head bone where the scene's placement and gaze put it, its face turned to the target in the keep phase.
    shot_file = load_gltf(exported)
    gazed = worlds(shot_file, shot_file.clips[0], times)[:, shot_file.names.index(source.skeleton.names[head])]
    rest = source.sample([0.0])
    rotations = geometry.quaternion_matrix(source.file.rest()[1])
    rest = rest.with_local(np.concatenate([rotations[None], rest.local[:, len(rotations):]], axis=1))
    face = rest.world()[0, head, :3, :3] @ source.rig.look[head][:, 2]       # at rest, in the scene's world
    local = np.linalg.solve(np.array(blender["rest"])[:3, :3], TO_BLENDER @ face)
    point = scene.targets[0].gaze_point(np.array(times), GENOME["offset"])
    angles = []
    for t, p, g in zip(times, point, gazed):
        m = np.array(blender["frames"][str(t)]["head"])
        np.testing.assert_allclose(m[:3, 3], TO_BLENDER @ g[:3, 3], atol=1e-3)
        angles.append(np.degrees(np.arccos(np.clip(geometry.unit(m[:3, :3] @ local) @
                                                   geometry.unit(TO_BLENDER @ p - m[:3, 3]), -1, 1))))
    assert angles[0] > 10.0 and max(angles[1:3]) < 2.0, angles


def _together(char):
    """The set's clips as one (they play together: Blender wrote one per object)."""
    from gazeiga.anim.character import Clip

    return Clip("all", tuple(c for clip in char.clips for c in clip.channels))
