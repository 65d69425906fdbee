"""glTF containers and data: a GLB's chunks or a .gltf's JSON, its buffers (the GLB's BIN chunk, data URIs,
files beside it, never outside its folder) and accessors decoded with numpy (every component type,
normalised integers, byte strides, sparse substitution), each read checked against its buffer's end."""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from gazeiga.errors import MotionError
from gazeiga.formats import registry
from gazeiga.fsio import read_input

GLB_MAGIC, JSON_CHUNK, BIN_CHUNK = b"glTF", 0x4E4F534A, 0x004E4942
COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
MATRIX = {"MAT2": 2, "MAT3": 3, "MAT4": 4}     # columns
# Extensions a file may require that change nothing we read (lights: a set's are listed and ignored; Blender's
# exporter marks KHR_lights_punctual required).
HARMLESS = {"KHR_materials_unlit", "KHR_texture_transform", "KHR_materials_emissive_strength", "KHR_mesh_quantization",
            "KHR_lights_punctual"}


class Buffers:
    """The bytes of each of the document's buffers, read when first needed."""

    def __init__(self, doc, path: Path, glb_bin: bytes | None):
        self.doc, self.path, self.glb_bin, self.cache = doc, path, glb_bin, {}

    def __getitem__(self, k: int) -> bytes:
        if k not in self.cache:
            self.cache[k] = self._read(k)
        return self.cache[k]

    def _read(self, k: int) -> bytes:
        buffers = self.doc.buffers or []
        if not 0 <= k < len(buffers):
            raise MotionError(f"{self.path}: buffer {k} does not exist (the file has {len(buffers)}); export it again")
        b = buffers[k]
        if b.uri is None:
            if k != 0 or self.glb_bin is None:
                raise MotionError(f"{self.path}: buffers[{k}] has no uri and no GLB BIN chunk; export it again")
            data = self.glb_bin
        else:
            data = uri_bytes(self.path, b.uri, f"buffers[{k}]")
        if len(data) < (b.byteLength or 0):
            raise MotionError(f"{self.path}: buffers[{k}] is {len(data)} bytes but says byteLength {b.byteLength}: "
                              "the file is cut short; export it again")
        return data


def resolve_uri(path: Path, uri: str) -> Path:
    """The file a relative URI names beside `path`; MotionError if it leaves the file's folder."""
    name = unquote(uri)
    folder = path.parent.resolve()
    target = (folder / name).resolve()
    if "://" in name or Path(name).is_absolute() or folder not in (target, *target.parents):
        raise MotionError(f"{path}: the uri {uri[:60]!r} leaves the file's folder, and gazeiga reads nothing outside "
                          "it; put the .bin and images beside the .gltf, or export a .glb")
    return target


def uri_bytes(path: Path, uri: str, what: str) -> bytes:
    """The bytes of a data URI, or of a file beside `path`."""
    if uri.startswith("data:"):
        head, _, data = uri.partition(",")
        if ";base64" not in head:
            raise MotionError(f"{path}: {what}: a data URI must be base64; export it again")
        try:
            return base64.b64decode(data, validate=True)
        except ValueError:
            raise MotionError(f"{path}: {what}: its data URI is not valid base64; export it again") from None
    return read_input(resolve_uri(path, uri), f"glTF {what}", registry.GLTF.max_bytes, error=MotionError)


def load_document(path: Path, what: str = "character (glTF)"):
    """(the JSON document, the file's bytes, Buffers) of a .gltf, .glb or .vrm (a `what`), checked."""
    raw = read_input(path, what, registry.GLTF.max_bytes, error=MotionError)
    if raw[:4] == GLB_MAGIC:
        text, glb_bin = _glb_chunks(raw, path)
    elif raw.lstrip()[:1] == b"{":
        text, glb_bin = raw, None
    else:
        raise MotionError(f"{path}: not a glTF file (neither a GLB nor glTF JSON); export the character as .glb or "
                          ".gltf (FBX, OBJ and .blend are not read)")
    doc = _parse_json(text, path)
    return doc, raw, Buffers(doc, path, glb_bin)


def _glb_chunks(raw: bytes, path: Path) -> tuple[bytes, bytes | None]:
    if len(raw) < 20:
        raise MotionError(f"{path}: the GLB is {len(raw)} bytes, shorter than its header; export it again")
    _, version, length = struct.unpack_from("<4sII", raw)
    if version != 2:
        raise MotionError(f"{path}: GLB version {version}; gazeiga reads glTF 2.0: export it again as glTF 2.0")
    if length != len(raw):
        raise MotionError(f"{path}: the GLB header says {length} bytes but the file has {len(raw)}: it is cut short or "
                          "has bytes after it; export it again")
    chunks, at = [], 12
    while at < length:
        if at + 8 > length:
            raise MotionError(f"{path}: a GLB chunk header at byte {at} runs past the file's end; export it again")
        size, kind = struct.unpack_from("<II", raw, at)
        if at + 8 + size > length:
            raise MotionError(f"{path}: a GLB chunk at byte {at} says {size} bytes, past the file's end; export it again")
        chunks.append((kind, raw[at + 8:at + 8 + size]))
        at += 8 + size
    if not chunks or chunks[0][0] != JSON_CHUNK:
        raise MotionError(f"{path}: the GLB's first chunk is not its JSON; export it again")
    return chunks[0][1], next((d for k, d in chunks[1:] if k == BIN_CHUNK), None)


def _parse_json(text: bytes, path: Path):
    try:
        data = json.loads(text.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise MotionError(f"{path}: its JSON is not UTF-8 text; export it again") from None
    except json.JSONDecodeError as e:
        raise MotionError(f"{path}: broken JSON at line {e.lineno} column {e.colno}: {e.msg}; fix it or export "
                          "it again") from None
    except RecursionError:
        raise MotionError(f"{path}: its JSON is nested too deeply to be glTF; export it again") from None
    if not isinstance(data, dict) or not isinstance(data.get("asset"), dict):
        raise MotionError(f"{path}: the JSON is no glTF (it has no \"asset\"); export the character as glTF 2.0")
    version = str(data["asset"].get("version", ""))
    if not version.startswith("2."):
        raise MotionError(f"{path}: glTF version {version[:10]!r}; gazeiga reads glTF 2.0: export it again as 2.0")
    required = [e for e in data.get("extensionsRequired") or [] if e not in HARMLESS]
    if required:
        raise MotionError(f"{path}: it requires {', '.join(map(str, required[:3]))}, which gazeiga does not read (Draco "
                          "or meshopt compression, ...); export it again without compression")
    return Json(data)


class Json:
    """Attribute access to a glTF JSON object by pygltflib's (the schema's) field names, None where a
    field is absent. pygltflib's own classes take 2.0 s to build for a 0.5 MB GLB with 14 clips (the
    dataclasses_json conversion), four times the read-speed goal, so the reader walks the JSON itself."""

    __slots__ = ("raw", "_cache")

    def __init__(self, raw: dict):
        self.raw, self._cache = raw, {}

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        if name not in self._cache:
            self._cache[name] = _wrapped(self.raw.get(name))
        return self._cache[name]


def _wrapped(value):
    if isinstance(value, dict):
        return Json(value)
    if isinstance(value, list):
        return [_wrapped(v) for v in value]
    return value


class Layout:
    """How one element of an accessor lies in its bufferView: component dtype, rows x columns (a vector
    is one column), a matrix column of 1- or 2-byte components padded to 4 bytes as the spec says."""

    def __init__(self, dtype, kind: str):
        self.dtype, self.columns = np.dtype(dtype), MATRIX.get(kind, 1)
        self.rows = WIDTH[kind] // self.columns
        self.width = self.rows * self.columns
        packed = self.rows * self.dtype.itemsize
        self.column_bytes = -(-packed // 4) * 4 if kind in MATRIX else packed
        self.size = self.columns * self.column_bytes


def accessor(doc, buffers: Buffers, k, path: Path, what: str, normalize: bool = True) -> np.ndarray:
    """(count, width) array of accessors[k] (width 1 arrays stay 2-D, a matrix column after column); an
    integer accessor marked normalized as floats, unsigned c / max in [0, 1], signed max(c / max, -1) in
    [-1, 1] (glTF 2.0 3.11), unless `normalize` is False (JOINTS_0: its integers are indices)."""
    accessors = doc.accessors or []
    if not isinstance(k, int) or not 0 <= k < len(accessors):
        raise MotionError(f"{path}: {what} names accessor {k}, which does not exist (the file has {len(accessors)}); "
                          "export it again")
    a, name = accessors[k], f"accessors[{k}]"
    layout = _layout(a.componentType, a.type, path, name)
    count = _whole(a.count, f"{name}.count", path)
    if a.bufferView is None:                       # all zeros (a sparse accessor may put values in)
        out = np.zeros((count, layout.width), layout.dtype)
    else:
        out = _elements(doc, buffers, a.bufferView, _whole(a.byteOffset or 0, f"{name}.byteOffset", path), count,
                        layout, path, name, strided=True)
    if a.sparse is not None:
        out = _sparse(doc, buffers, a.sparse, out, layout, path, name)
    if a.normalized and normalize and layout.dtype.kind in "iu":
        return np.maximum(out.astype(np.float64) / np.iinfo(layout.dtype).max, -1.0)
    return out


def _layout(component, kind, path: Path, name: str) -> Layout:
    if component not in COMPONENTS:
        raise MotionError(f"{path}: {name}.componentType {component} is none of glTF's (5120-5123, 5125, 5126); "
                          "export it again")
    if kind not in WIDTH:
        raise MotionError(f"{path}: {name}.type {kind!r} is none of glTF's (SCALAR, VEC2-4, MAT2-4); export it again")
    return Layout(COMPONENTS[component], kind)


def _whole(value, field: str, path: Path) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise MotionError(f"{path}: {field} is {value!r}, not a whole number >= 0; export it again")
    return value


def _sparse(doc, buffers, s, out: np.ndarray, layout: Layout, path: Path, name: str) -> np.ndarray:
    """`out` with the sparse substitution of `s` (indices and values tightly packed, glTF 2.0 3.6.2.3)."""
    n = _whole(s.count, f"{name}.sparse.count", path)
    itype = s.indices.componentType
    if itype not in (5121, 5123, 5125):
        raise MotionError(f"{path}: {name}.sparse.indices.componentType {itype} is not an unsigned byte, short or int "
                          "(5121, 5123, 5125); export it again")
    idx = _elements(doc, buffers, s.indices.bufferView, _whole(s.indices.byteOffset or 0,
                    f"{name}.sparse.indices.byteOffset", path), n, Layout(COMPONENTS[itype], "SCALAR"), path,
                    f"{name}.sparse.indices").ravel().astype(np.int64)
    if idx.size and idx.max() >= len(out):
        raise MotionError(f"{path}: {name}.sparse.indices name element {idx.max()} of its {len(out)}; export it again")
    values = _elements(doc, buffers, s.values.bufferView, _whole(s.values.byteOffset or 0,
                       f"{name}.sparse.values.byteOffset", path), n, layout, path, f"{name}.sparse.values")
    out = out.copy()
    out[idx] = values
    return out


def _elements(doc, buffers, v, offset: int, count: int, layout: Layout, path: Path, name: str,
              strided: bool = False) -> np.ndarray:
    """(count, width) elements from byte `offset` of bufferViews[v], one every byteStride bytes (`strided`:
    an accessor's own data; sparse indices and values are always tightly packed)."""
    views = doc.bufferViews or []
    if not isinstance(v, int) or not 0 <= v < len(views):
        raise MotionError(f"{path}: {name} names bufferView {v}, which does not exist (the file has {len(views)}); "
                          "export it again")
    view, where = views[v], f"bufferViews[{v}]"
    data = buffers[_whole(view.buffer, f"{where}.buffer", path)]
    start, length = _whole(view.byteOffset or 0, f"{where}.byteOffset", path), _whole(view.byteLength, f"{where}"
                                                                                      ".byteLength", path)
    if start + length > len(data):
        raise MotionError(f"{path}: {where} (bytes {start}-{start + length}) reaches past the end of buffer "
                          f"{view.buffer} ({len(data)} bytes): the file is damaged; export it again")
    stride = (view.byteStride or layout.size) if strided else layout.size
    if stride < layout.size:
        raise MotionError(f"{path}: {where}.byteStride {stride} is less than one element of {name} ({layout.size} "
                          "bytes); export it again")
    end = offset + (count - 1) * stride + layout.size if count else offset
    if end > length:
        raise MotionError(f"{path}: {name}: byteOffset {offset} + {count} elements of {layout.size} bytes every "
                          f"{stride} end at byte {end}, past the {length} bytes of its {where}: the file is damaged; "
                          "export it again")
    if count == 0:
        return np.zeros((0, layout.width), layout.dtype)
    raw = np.frombuffer(data, np.uint8, count=end - offset, offset=start + offset)
    if stride == layout.size == layout.width * layout.dtype.itemsize:     # tightly packed: a view, no copy
        return raw.view(layout.dtype).reshape(count, layout.width)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(count, layout.columns, layout.column_bytes),
                                           strides=(stride, layout.column_bytes, 1))
    packed = rows[:, :, :layout.rows * layout.dtype.itemsize]     # a padded matrix column without its padding
    return np.ascontiguousarray(packed).view(layout.dtype).reshape(count, layout.width)
