"""A run's shot export opened by Blender's own glTF importer (Debian's `blender -b`), as a user opens it: the
car, the door and the camera of the set made in Blender (tests/data/shots/kerb-shot.glb) where the set file
puts them at each time, and the character's armature where the export's nodes put him, his head bone turned
as they turn it. `make test-blender` runs it (skipped without Blender)."""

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
sys.path.insert(0, str(HERE.parent / "review"))
from test_gltf_shot import SET, worlds  # noqa: E402
from test_shot_run import finished_run  # noqa: E402

from gazeiga.anim.character import Clip  # noqa: E402
from gazeiga.formats.gltf_reader import load_gltf  # noqa: E402
from gazeiga.formats.gltf_set import load_set  # noqa: E402
from gazeiga.formats.gltf_shot import SHOT_ANIMATION  # noqa: E402
from gazeiga.review.run import Run  # noqa: E402

BLENDER = shutil.which("blender")
pytestmark = [pytest.mark.blender, pytest.mark.skipif(BLENDER is None, reason="no blender (make test-blender installs it)")]
TO_BLENDER = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])   # glTF's y up -> Blender's z up


def test_blender_opens_the_runs_shot_export_with_the_set_and_the_armature_in_place(tmp_path):
    run_dir = finished_run(tmp_path)
    generation, ident = Run(run_dir).best()
    exported = run_dir / "export" / f"best-g{generation:03d}-id{ident}-shot.glb"
    scene = Run(run_dir).scene
    head = scene.motion_source.skeleton.names[scene.motion_source.rig.index("head")]
    times = [0.2, 1.6, 2.0, 3.4]          # key times of the run's 5 fps clip; the car before and past x = 0
    out = tmp_path / "blender.json"
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                           str(HERE / "blender_shot.py"), "--", str(exported), head, str(out), *map(str, times)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    blender = json.loads(out.read_text())
    objects = blender["objects"]
    assert [objects[n]["type"] for n in ("Car", "Door", "Camera")] == ["MESH", "MESH", "CAMERA"]
    assert all(objects[n]["action"] and objects[n]["action"].startswith(SHOT_ANIMATION) for n in
               ("Car", "Camera", blender["armature"])), objects
    the_set = load_set(SET)                # the set file's own nodes, every animation at once
    for t in times:
        seen = {n: np.array(m) for n, m in blender["frames"][str(t)]["objects"].items()}
        for name in ("Car", "Door", "Camera"):
            at = the_set.world(the_set.index(name), [t])[0]
            np.testing.assert_allclose(seen[name][:3, 3], TO_BLENDER @ at[:3, 3], atol=1e-3, err_msg=f"{name} {t} s")
        camera = the_set.rigid(the_set.index("Camera"), [t])[0, :3, :3]   # a glTF camera looks down its -z
        np.testing.assert_allclose(seen["Camera"][:3, :3] @ [0, 0, -1.0] / np.linalg.norm(seen["Camera"][:3, 2]),
                                   TO_BLENDER @ camera @ [0, 0, -1.0], atol=1e-3)
    # His head bone where the export's nodes put it (an FK written in the tests), turned as they turn it.
    shot = load_gltf(exported)
    k = shot.names.index(head)
    posed, rest = worlds(shot, shot.clips[0], times)[:, k], worlds(shot, Clip("rest", ()), [0.0])[0, k]
    b_rest = np.array(blender["rest"])
    for t, m in zip(times, posed):
        b = np.array(blender["frames"][str(t)]["head"])
        np.testing.assert_allclose(b[:3, 3], TO_BLENDER @ m[:3, 3], atol=1e-3)
        ours = TO_BLENDER @ _rotation(m) @ _rotation(rest).T @ TO_BLENDER.T
        theirs = _rotation(b) @ _rotation(b_rest).T
        assert np.degrees(np.arccos(np.clip((np.trace(ours.T @ theirs) - 1) / 2, -1, 1))) < 0.5


def _rotation(m) -> np.ndarray:
    r = np.asarray(m, float)[:3, :3]
    return r / np.linalg.norm(r, axis=0)
