"""A set made and exported by Blender itself (Debian's `blender -b`, its own glTF exporter: one animation per
object, its own camera axes and yfov): gazeiga's set reader puts the car, the door and the camera where Blender's
own evaluated world matrices put them, at times inside and after the animations. `make test-blender` runs it."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gazeiga.formats.gltf_set import load_set

HERE = Path(__file__).resolve().parent
BLENDER = shutil.which("blender")
pytestmark = [pytest.mark.blender, pytest.mark.skipif(BLENDER is None, reason="no blender (make test-blender installs it)")]
TO_BLENDER = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])   # glTF's y up -> Blender's z up
TIMES = (0.0, 1.0, 2.5, 3.5, 5.0)                                 # 5.0: after both animations end


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("blender-set")
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                           str(HERE / "blender_make_set.py"), "--", str(folder / "set.glb"), str(folder / "set.json"),
                           *map(str, TIMES)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return load_set(folder / "set.glb"), json.loads((folder / "set.json").read_text())


@pytest.mark.parametrize("name", ["Car", "Door", "Camera"])
def test_each_object_is_where_blender_puts_it(made, name):
    s, blender = made
    node = s.index(name)
    ours = s.world(node, np.array(TIMES))
    for t, m in zip(TIMES, ours):
        theirs = np.array(blender["frames"][str(t)][name])
        np.testing.assert_allclose(TO_BLENDER @ m[:3, 3], theirs[:3, 3], atol=1e-3, err_msg=f"{name} at {t} s")
        if name == "Camera":        # both look down the camera's -z: glTF's in its node, Blender's in its object
            look = TO_BLENDER @ -s.rigid(node, [t])[0][:3, 2]
            np.testing.assert_allclose(look, -theirs[:3, 2] / np.linalg.norm(theirs[:3, 2]), atol=1e-3)


def test_the_camera_lens_and_what_is_ignored(made):
    s, blender = made
    (cam,) = s.cameras
    width, height = blender["resolution"]
    yfov = 2 * np.arctan(np.tan(blender["camera_angle_x"] / 2) * height / width)   # sensor fit auto: x is the wide side
    assert cam.yfov_deg == pytest.approx(np.degrees(yfov), abs=0.05)
    assert cam.aspect == pytest.approx(width / height, abs=1e-3)
    assert set(s.animated()) >= {s.index("Car"), s.index("Camera")} and s.index("Door") not in s.animated()
    assert any("light" in w for w in s.warnings) and s.units_problem() is None
