"""The GLB export of a glTF character (odd axes, centimetre bones under an armature scaled 0.01), imported
by Blender's own glTF importer (Debian's `blender -b`): in the added gaze animation's keep phase the head
bone's face points at the target within 2 degrees. `make test-blender` runs it (skipped without Blender)."""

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
from synthetic_gltf import write_glb  # noqa: E402
from test_gltf_export import GENOME, genome, scene_file  # noqa: E402

from gazeiga.anim import geometry  # noqa: E402
from gazeiga.anim.placed import place
from gazeiga.formats.gltf_writer import ANIMATION_NAME
from gazeiga.formats.registry import GLB_RESULT  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402

BLENDER = shutil.which("blender")
pytestmark = [pytest.mark.blender, pytest.mark.skipif(BLENDER is None, reason="no blender (make test-blender installs it)")]
TO_BLENDER = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])   # glTF's y up -> Blender's z up


def test_blender_reads_the_gaze_clip_and_the_head_looks_at_the_target(tmp_path):
    write_glb(tmp_path / "hero.glb", odd_axes=True)
    scene = place(load_scene(scene_file(tmp_path)))
    raw, _ = GLB_RESULT.result(scene, genome(scene), 30)
    exported = tmp_path / "export.glb"
    exported.write_bytes(raw)
    source = scene.motion_source
    head = source.rig.index("head")
    times = [0.1, 1.2, 1.6, 2.0]           # before the shift, then its keep phase (t_in 1.0 to t_out 2.2)
    last = scene.frame_times(30)[-1]
    out = tmp_path / "blender.json"
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                           str(HERE / "blender_gltf_heads.py"), "--", str(exported), source.skeleton.names[head],
                           str(out), ANIMATION_NAME, str(last), *map(str, times)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    blender = json.loads(out.read_text())
    # The face's forward at rest, in the file's root frame (metres), then in Blender's world.
    rest = source.sample([0.0])
    rotations = geometry.quaternion_matrix(source.file.rest()[1])
    rest = rest.with_local(np.concatenate([rotations[None], rest.local[:, len(rotations):]], axis=1))
    rest.root[:] = np.eye(4)
    face = rest.world()[0, head, :3, :3] @ source.rig.look[head][:, 2]
    m_rest = np.array(blender["rest"])[:3, :3]
    local = np.linalg.solve(m_rest, TO_BLENDER @ face)
    to_file = np.linalg.inv(source.placement)
    point = scene.targets[0].gaze_point(np.array(times), GENOME["offset"])
    angles = []
    for t, p in zip(times, point):
        m = np.array(blender["frames"][str(t)])
        direction = geometry.unit(m[:3, :3] @ local)
        target = TO_BLENDER @ geometry.apply(to_file, p)
        to = geometry.unit(target - m[:3, 3])
        angles.append(np.degrees(np.arccos(np.clip(direction @ to, -1, 1))))
    assert angles[0] > 10.0 and max(angles[1:]) < 2.0, (angles, blender["range"])
