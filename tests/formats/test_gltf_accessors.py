"""glTF accessors as the spec lays them out (issue 34 item 3): byteOffset inside a shared bufferView,
accessors reused across primitives, byteStride (interleaved, with padding), normalised integer types,
sparse accessors; and an error that names the accessor and the field at fault."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim.character import place_character
from gazeiga.errors import MotionError
from gazeiga.formats.gltf_data import Buffers, Json, accessor
from gazeiga.formats.gltf_reader import load_gltf

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_gltf import glb, make_character  # noqa: E402
from synthetic_layouts import PAD, colours_of, interleaved, normals_of, shared_views, sparse_positions  # noqa: E402


def _read(tmp_path, doc, data, name="c.glb"):
    (tmp_path / name).write_bytes(glb(doc, data))
    return load_gltf(tmp_path / name)


def _plain(tmp_path, **kwargs):
    return _read(tmp_path, *make_character(**kwargs), name="plain.glb")


def _all_points(c) -> np.ndarray:
    return np.concatenate([p.positions for p in c.mesh.skinned + c.mesh.rigid])


def test_indices_at_byte_offsets_in_one_view_and_accessors_reused_across_primitives(tmp_path):
    plain, c = _plain(tmp_path), _read(tmp_path, *shared_views())
    body = c.mesh.skinned
    assert len(body) == 2 and len(c.mesh.rigid) == 1
    np.testing.assert_array_equal(body[0].positions, plain.mesh.skinned[0].positions)   # one POSITION, reused
    np.testing.assert_array_equal(body[1].positions, plain.mesh.skinned[0].positions)
    np.testing.assert_array_equal(np.concatenate([body[0].faces, body[1].faces]), plain.mesh.skinned[0].faces)
    np.testing.assert_array_equal(c.mesh.rigid[0].faces, plain.mesh.rigid[0].faces)
    np.testing.assert_array_equal(body[1].inverse_bind, plain.mesh.skinned[0].inverse_bind)  # IBM at an offset
    assert c.clips[0].channels[0][3].tolist() == plain.clips[0].channels[0][3].tolist()      # the clip's keys too
    s = place_character(c, clip="Idle")
    assert s.height_m == pytest.approx(1.75, abs=0.02)


@pytest.mark.parametrize("weights", ["float", "u8"])
def test_interleaved_attributes_with_a_byte_stride(tmp_path, weights):
    plain, c = _plain(tmp_path, weights=weights), _read(tmp_path, *interleaved(weights=weights))
    np.testing.assert_array_equal(_all_points(c), _all_points(plain))     # a stride-blind read gets the padding
    part, before = c.mesh.skinned[0], plain.mesh.skinned[0]
    np.testing.assert_array_equal(part.joints, before.joints)
    np.testing.assert_allclose(part.weights, before.weights, atol=1e-7)
    assert place_character(c, clip="Idle").height_m == pytest.approx(1.75, abs=0.02)


def test_normalised_integers_as_the_spec_maps_them(tmp_path):
    doc, data = interleaved()
    c = _read(tmp_path, doc, data)
    part = c.mesh.skinned[0]
    q = normals_of(part.positions).astype(float)
    np.testing.assert_allclose(part.normals, np.maximum(q / 127.0, -1.0), atol=1e-7)   # signed: c / 127, >= -1
    assert part.normals[0, 0] == -1.0 and np.abs(part.normals).max() == 1.0
    colour = colours_of(len(part.positions)) / 65535.0
    skin = np.array([0.8, 0.6, 0.5])                       # the material's factor times COLOR_0 in [0, 1]
    np.testing.assert_array_equal(part.colors[:, :3], np.round(colour * skin * 255).astype(np.uint8))


@pytest.mark.parametrize("index_type,base", [(5121, True), (5123, True), (5125, True), (5123, False)])
def test_sparse_positions(tmp_path, index_type, base):
    plain, c = _plain(tmp_path), _read(tmp_path, *sparse_positions(index_type, base))
    np.testing.assert_array_equal(c.mesh.skinned[0].positions, plain.mesh.skinned[0].positions)


def _message(tmp_path, doc, data) -> str:
    with pytest.raises(MotionError) as e:
        _read(tmp_path, doc, data, name="bad.glb")
    text = str(e.value)
    assert "\n" not in text and text.startswith(str(tmp_path / "bad.glb"))
    return text


def test_errors_name_the_accessor_and_its_field(tmp_path):
    doc, data = shared_views()
    k = doc["meshes"][0]["primitives"][1]["indices"]
    bad = json.loads(json.dumps(doc))
    bad["accessors"][k]["byteOffset"] += 4000
    said = _message(tmp_path, bad, data)
    assert f"accessors[{k}]" in said and "byteOffset" in said and "export it again" in said
    bad = json.loads(json.dumps(doc))
    bad["accessors"][k]["componentType"] = 5130
    said = _message(tmp_path, bad, data)
    assert f"accessors[{k}].componentType 5130" in said
    doc, data = interleaved()
    v = doc["accessors"][0]["bufferView"]
    bad = json.loads(json.dumps(doc))
    bad["bufferViews"][v]["byteStride"] = 8
    assert f"bufferViews[{v}].byteStride 8" in _message(tmp_path, bad, data)
    doc, data = sparse_positions()
    bad = json.loads(json.dumps(doc))
    sparse = bad["accessors"][0]["sparse"]
    sparse["indices"]["componentType"] = 5126
    assert "accessors[0].sparse.indices.componentType 5126" in _message(tmp_path, bad, data)
    sparse["indices"]["componentType"] = 5121
    sparse["indices"]["byteOffset"] = sparse["values"]["byteOffset"]     # floats read as indices: out of range
    assert "accessors[0].sparse.indices" in _message(tmp_path, bad, data)


@pytest.mark.parametrize("kind,component,rows", [("MAT2", 5121, 2), ("MAT3", 5122, 3), ("MAT3", 5126, 3)])
def test_matrix_columns_of_small_components_are_padded_to_four_bytes(kind, component, rows):
    dtype = np.dtype({5121: np.uint8, 5122: np.int16, 5126: np.float32}[component])
    values = np.arange(2 * rows * rows).reshape(2, rows, rows).astype(dtype)    # 2 matrices, column by column
    column = -(-rows * dtype.itemsize // 4) * 4
    raw = np.full((2, rows, column), PAD, np.uint8)
    raw[:, :, :rows * dtype.itemsize] = values.view(np.uint8).reshape(2, rows, -1)
    data = b"\0" * 4 + raw.tobytes()
    doc = Json({"accessors": [{"bufferView": 0, "byteOffset": 4, "componentType": component, "count": 2, "type": kind}],
                "bufferViews": [{"buffer": 0, "byteLength": len(data)}], "buffers": [{"byteLength": len(data)}]})
    out = accessor(doc, Buffers(doc, Path("m.glb"), data), 0, Path("m.glb"), "test")
    np.testing.assert_array_equal(out, values.reshape(2, -1))
