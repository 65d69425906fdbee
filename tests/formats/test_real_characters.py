"""A second real CC0 character of another convention than the bundled robot (Kenney's platformer
character: rigid parts only, animated node by node, an external texture): read with its texture and UVs,
mapped with the scene's joints, its gaze exported onto its own nodes."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim.placed import place
from gazeiga.errors import SceneError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.gltf_reader import gltf_files, load_gltf
from gazeiga.formats.gltf_writer import ANIMATION_NAME
from gazeiga.formats.registry import GLB_RESULT
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

DATA = Path(__file__).resolve().parents[1] / "data" / "characters"
KENNEY = DATA / "kenney-platformer-character.glb"


def _scene(tmp_path, joints: str):
    from test_gltf_export import SCENE as TEXT

    shutil.copy(KENNEY, tmp_path / "k.glb")
    shutil.copytree(DATA / "Textures", tmp_path / "Textures", dirs_exist_ok=True)
    path = tmp_path / "s.toml"
    path.write_text(TEXT.format(mesh="k.glb", extra=f'clip = "idle"\n{joints}'))
    return path


def test_kenney_reads_with_its_texture_and_uvs():
    c = load_gltf(KENNEY)
    assert not c.mesh.skinned and len(c.mesh.rigid) == 6 and [x.name for x in c.clips][:2] == ["static", "idle"]
    textures = {p.texture for p in c.mesh.rigid}
    assert len(textures) == 1 and None not in textures             # one colour map, shared by every part
    image = next(iter(textures)).image
    assert image.dtype == np.uint8 and image.shape[2] == 4 and len(np.unique(image.reshape(-1, 4), axis=0)) > 3
    assert all(p.uv.shape == (len(p.positions), 2) for p in c.mesh.rigid)
    assert gltf_files(KENNEY) == [KENNEY, (DATA / "Textures" / "colormap.png").resolve()]


def test_kenney_with_its_head_named_exports_its_gaze(tmp_path):
    with pytest.raises(SceneError, match="head = 'nose' is not a joint of this skeleton; its joints are character"):
        place(load_scene(_scene(tmp_path, 'joints = { head = "nose" }')))
    scene = place(load_scene(_scene(tmp_path, 'joints = { head = "torso", chest = "root" }')))
    source = scene.motion_source
    assert source.skeleton.names[source.rig.index("head")] == "torso" and 0.9 < source.height_m < 1.3
    g = dict(json.loads('{"target": "sign", "offset": [0, 1.4, 0], "t_start": 0.3, "t_in": 1.0, "t_out": 2.2, '
                        '"t_end": 2.8, "blend": {"eye": 1, "head": 1, "chest": 0.3}, "threshold": {"eye": 0, '
                        '"head": 0, "chest": 15}, "max": {"eye": 35, "head": 75, "chest": 30}}'))
    raw, _ = GLB_RESULT.result(scene, genome_from_dict(g, GenomeSpace.from_scene(scene)), 30)
    (tmp_path / "out.glb").write_bytes(raw)
    out = load_gltf(tmp_path / "out.glb")                     # the texture is inside it now
    assert [c.name for c in out.clips][-1] == ANIMATION_NAME
    for a, b in zip(out.mesh.rigid, load_gltf(KENNEY).mesh.rigid):
        np.testing.assert_array_equal(a.uv, b.uv)
        np.testing.assert_array_equal(a.texture.image, b.texture.image)
