"""The export onto a take's skeleton, imported by Blender's own BVH importer (Debian's `blender -b`): the
head bone points where our forward kinematics says, within 2 degrees, at frames in the gaze's keep phase.
`make test-blender` installs Blender and runs this; without /usr/bin/blender it is skipped."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from bvh import Bvh  # PyPI bvh (the test extra): an independent parser that reads the exports back

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "formats"))
from synthetic_bvh import make_take  # noqa: E402
from test_bvh_export import fk, genome, scene_over  # noqa: E402

from gazeiga.formats.registry import BVH_RESULT  # noqa: E402

BLENDER = shutil.which("blender")
pytestmark = [pytest.mark.blender, pytest.mark.timeout(1200), pytest.mark.skipif(BLENDER is None, reason="no blender (make test-blender installs it)")]


def bone_direction(parsed, name: str, frame: int) -> np.ndarray:
    """Where Blender's bone for joint `name` points (head to tail), by our FK: the joint's world rotation
    applied to its rest tail, the mean of its children's offsets (or its End Site)."""
    children = [j for j in parsed.get_joints_names() if (p := parsed.joint_parent(j)) is not None and p.name == name]
    if children:
        tail = np.mean([parsed.joint_offset(c) for c in children], axis=0)
    else:
        end = next(parsed.get_joint(name).filter("End"))
        tail = np.array(next(end.filter("OFFSET")).value[1:], float)
    d = fk(parsed, name, frame)[:3, :3] @ tail
    return d / np.linalg.norm(d)


@pytest.mark.parametrize("convention", ["cmu-3dsmax", "mixamo"])
def test_blender_reads_the_head_where_we_put_it(tmp_path, convention):
    # OFFSETs as the rest pose (Blender builds its bones from them, so not the decoy OFFSETs of 6 channels)
    take = make_take(convention, mixed_orders=convention == "mixamo", turn_deg_s=10.0, positions_everywhere=False)
    scene = scene_over(tmp_path, take)
    # he looks down at the post's foot: a pitch tilts the head bone (a yaw turns it about its own length)
    text, _ = BVH_RESULT.result(scene, genome(scene, head=1.0, chest=0.5, height=0.1), 30)
    exported = tmp_path / "export.bvh"
    exported.write_text(text)
    head = scene.motion_source.skeleton.names[scene.motion_source.rig.index("head")]
    frames = [60, 90, 120, 150]
    out = tmp_path / "blender.json"
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                           str(HERE / "blender_heads.py"), "--", str(exported), head, str(out), *map(str, frames)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    blender = json.loads(out.read_text())
    world = np.array(blender["world"])
    parsed, original = Bvh(text), Bvh(take.text)
    turned = []
    for f in frames:
        theirs = np.array(blender["directions"][str(f)])
        theirs /= np.linalg.norm(theirs)
        angle = np.degrees(np.arccos(np.clip(world @ bone_direction(parsed, head, f) @ theirs, -1, 1)))
        assert angle < 2.0, (f, angle)
        turned.append(np.degrees(np.arccos(np.clip(world @ bone_direction(original, head, f) @ theirs, -1, 1))))
    assert max(turned) > 10.0         # and in Blender too the head turned away from the take's own
