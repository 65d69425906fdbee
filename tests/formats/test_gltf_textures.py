"""Base colour textures as the glTF reader hands them to the renderer (formats/gltf_images.py): the image, its
sampler, the texCoord set, KHR_texture_transform applied to the UVs, one Texture per texture index, colours
without texels baked in; and bad textures refused in one line naming the file and what to do."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gazeiga.cli import cli
from gazeiga.errors import MotionError
from gazeiga.formats.gltf_reader import load_gltf

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_gltf import checker_png, glb, make_character, write_glb  # noqa: E402

CORNER_UV = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)     # the panel's TL, TR, BL, BR


def _panel(path: Path, **panel):
    write_glb(path, panel=panel)
    c = load_gltf(path)
    return c, next(p for p in c.mesh.skinned if p.name == "panel")


def test_the_texture_its_sampler_and_uvs_reach_the_part(tmp_path):
    sampler = {"magFilter": 9728, "minFilter": 9987, "wrapS": 33071, "wrapT": 33648}
    c, part = _panel(tmp_path / "a.glb", image=checker_png(texels=2), sampler=sampler, uv_max=(2.0, 3.0),
                     colors=np.tile([1.0, 0.5, 0.25], (4, 1)))
    t = part.texture
    assert t.image.shape == (8, 8, 4) and t.image.dtype == np.uint8
    assert t.image[0, 0, :3].tolist() == [220, 40, 40] and t.image[0, 2, :3].tolist() == [40, 80, 220]   # row 0: top
    assert (t.wrap, t.mag_filter, t.min_filter) == ((33071, 33648), 9728, 9987)
    np.testing.assert_array_equal(part.uv, CORNER_UV * (2.0, 3.0))
    assert part.colors.tolist() == [[255, 128, 64, 255]] * 4            # COLOR_0 x factor: no texel baked in
    assert not any("baked" in w for w in c.warnings)
    body = next(p for p in c.mesh.skinned if p.name == "body")
    assert body.texture is None and body.uv is None


def test_a_texture_shared_by_two_primitives_is_one_object(tmp_path):
    doc, data = make_character(panel={})
    doc["nodes"].append({"name": "Panel2", "mesh": len(doc["meshes"]) - 1, "skin": 0})
    doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)
    (tmp_path / "two.glb").write_bytes(glb(doc, data))
    panels = [p for p in load_gltf(tmp_path / "two.glb").mesh.skinned if p.name == "panel"]
    assert len(panels) == 2 and panels[0].texture is panels[1].texture      # the renderer uploads it once


def test_texture_transform_and_texcoord_sets(tmp_path):
    """KHR_texture_transform: uv' = offset + R(rotation) (scale * uv), R turning the UVs counter-clockwise in
    the image (u' = cos u + sin v, v' = -sin u + cos v), written out here for rotation 90 deg."""
    transform = {"offset": [0.5, 0.25], "rotation": float(np.pi / 2), "scale": [2.0, 3.0]}
    _, part = _panel(tmp_path / "t.glb", transform=transform)
    su, sv = CORNER_UV[:, 0] * 2.0, CORNER_UV[:, 1] * 3.0
    np.testing.assert_allclose(part.uv, np.stack([0.5 + sv, 0.25 - su], axis=1), atol=1e-6)
    _, part = _panel(tmp_path / "one.glb", tex_coord=1, uv_max=(4.0, 4.0))         # TEXCOORD_0 all zeros
    np.testing.assert_array_equal(part.uv, CORNER_UV * 4.0)
    _, part = _panel(tmp_path / "over.glb", tex_coord=1, transform={"texCoord": 0})   # the extension's set wins
    np.testing.assert_array_equal(part.uv, np.zeros((4, 2)))


def _bad(tmp_path, doc, data, *said, name="bad.glb") -> str:
    path = tmp_path / name
    path.write_bytes(glb(doc, data))
    with pytest.raises(MotionError) as e:
        load_gltf(path)
    message = str(e.value)
    assert "\n" not in message and message.startswith(str(path)) and "export" in message, message
    for s in said:
        assert s in message, message
    return message


def test_bad_textures_are_one_line_naming_the_file_and_the_fix(tmp_path):
    doc, data = make_character(panel={"texture_index": 5})
    _bad(tmp_path, doc, data, "materials[2].pbrMetallicRoughness.baseColorTexture names texture 5, which does not "
         "exist (the file has 1)")
    doc, data = make_character(panel={"image": b"\x89PNG\r\n\x1a\n not really"})
    _bad(tmp_path, doc, data, "images[0] cannot be decoded (PNG and JPEG are read)")
    doc, data = make_character(panel={"sampler": {"wrapS": 1234}})
    _bad(tmp_path, doc, data, "samplers[0]: wrapS/wrapT must be 10497, 33071 or 33648")
    doc, data = make_character(panel={})
    doc["textures"][0]["sampler"] = 3
    _bad(tmp_path, doc, data, "textures[0] names sampler 3, which does not exist")
    doc, data = make_character(panel={})
    doc["textures"][0]["source"] = 2
    _bad(tmp_path, doc, data, "image 2 does not exist (the file has 1)")
    doc, data = make_character(panel={})
    doc["materials"][2]["pbrMetallicRoughness"]["baseColorTexture"]["texCoord"] = 1
    _bad(tmp_path, doc, data, "reads TEXCOORD_1, which the primitive does not have", "with its UV map")
    doc, data = make_character(panel={"transform": {"scale": [1.0]}})
    _bad(tmp_path, doc, data, "KHR_texture_transform: offset and scale must be 2 numbers")


def test_the_character_command_says_a_bad_texture_in_one_line(tmp_path):
    doc, data = make_character(panel={"texture_index": 5})
    (tmp_path / "c.glb").write_bytes(glb(doc, data))
    done = CliRunner().invoke(cli, ["character", str(tmp_path / "c.glb")])
    lines = done.output.strip().splitlines()
    assert done.exit_code == 1 and len(lines) == 1 and "c.glb" in lines[0] and "texture 5" in lines[0], done.output
    assert "export it again" in lines[0]
    write_glb(tmp_path / "ok.glb", panel={})
    done = CliRunner().invoke(cli, ["character", str(tmp_path / "ok.glb")])
    assert done.exit_code == 0 and "3 material(s), 1 base colour texture(s)" in done.output, done.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.glb", "ok.glb"]          # nothing written
