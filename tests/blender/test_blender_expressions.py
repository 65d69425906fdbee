"""The GLB export of a VRM whose eyes are expressions (eyes = "expressions": no eye bones, VRM look-at
expressions bound to morph targets), imported by Blender's own glTF importer (Debian's `blender -b`): the gaze
clip's weights channel is an action on the irises' shape keys, and in the keep phase of an eye-only gaze to his
left it moves `lookLeft` by what gazeiga's weights say (within 0.01), `lookRight` not at all, and before the
shift neither. `make test-blender` runs it (skipped without Blender)."""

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
sys.path.insert(0, str(HERE.parent / "render"))
from test_eye_expressions import exported_weights, genome, scene_of  # noqa: E402

from gazeiga.formats.gltf_writer import ANIMATION_NAME  # noqa: E402
from gazeiga.formats.registry import GLB_RESULT  # noqa: E402

BLENDER = shutil.which("blender")
pytestmark = [pytest.mark.blender, pytest.mark.skipif(BLENDER is None, reason="no blender (make test-blender installs it)")]


@pytest.mark.parametrize("shapes", ["vrm1", "vrm0"])
def test_blender_moves_the_look_at_shape_keys_by_the_exported_weights(tmp_path, shapes):
    scene = scene_of(tmp_path, shapes)
    assert scene.motion_source.eyes == "expressions"
    raw, _ = GLB_RESULT.result(scene, genome(scene), 30)
    exported = tmp_path / "export.glb"
    exported.write_bytes(raw)
    keys, weights = exported_weights(raw)
    times = [0.1, 1.2, 1.6, 2.0]            # before the shift, then its keep phase (t_in 1.0 to t_out 2.2)
    out = tmp_path / "blender.json"
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                           str(HERE / "blender_shape_keys.py"), "--", str(exported), str(out), ANIMATION_NAME,
                           str(scene.frame_times(30)[-1]), *map(str, times)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    blender = json.loads(out.read_text())
    [(mesh, _)] = blender["frames"]["1.2"].items()            # one mesh's shape keys moved: the irises'
    looks = ("lookLeft", "lookRight", "lookUp", "lookDown")
    read = np.array([[blender["frames"][str(t)][mesh][n] for n in looks] for t in times])
    ours = np.array([weights[np.argmin(np.abs(keys - t))] for t in times])
    assert np.all(read[0] == 0.0) and np.all(read[1:, 0] > 0.2) and np.all(read[1:, 1] == 0.0), (read, blender)
    np.testing.assert_allclose(read, ours, atol=0.01)
