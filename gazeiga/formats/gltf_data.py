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
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
# Extensions a file may require that change nothing we read.
HARMLESS = {"KHR_materials_unlit", "KHR_texture_transform", "KHR_materials_emissive_strength", "KHR_mesh_quantization"}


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


def load_document(path: Path):
    """(the JSON document, the file's bytes, Buffers) of a .gltf, .glb or .vrm, checked."""
    raw = read_input(path, "character (glTF)", registry.GLTF.max_bytes, error=MotionError)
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


def accessor(doc, buffers: Buffers, k, path: Path, what: str, normalize: bool = True) -> np.ndarray:
    """(count, width) array of accessors[k] (width 1 arrays stay 2-D); normalised integers (and, with
    `normalize`, any integer accessor marked normalized) as floats in [0, 1] or [-1, 1]."""
    accessors = doc.accessors or []
    if not isinstance(k, int) or not 0 <= k < len(accessors):
        raise MotionError(f"{path}: {what} names accessor {k}, which does not exist; export it again")
    a = accessors[k]
    dtype, width = COMPONENTS.get(a.componentType), WIDTH.get(a.type)
    count = a.count or 0
    if dtype is None or width is None or count < 0:
        raise MotionError(f"{path}: accessors[{k}] ({what}): component type {a.componentType} / type {a.type} is not "
                          "one gazeiga reads; export it again")
    if a.bufferView is None:
        out = np.zeros((count, width), dtype)
    else:
        out = _view(doc, buffers, a.bufferView, a.byteOffset or 0, count, dtype, width, path, f"accessors[{k}]")
    if a.sparse is not None and a.sparse.count:
        out = out.copy()
        s = a.sparse
        itype = COMPONENTS.get(s.indices.componentType)
        idx = _view(doc, buffers, s.indices.bufferView, s.indices.byteOffset or 0, s.count, itype, 1, path,
                    f"accessors[{k}].sparse.indices").ravel().astype(np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= count):
            raise MotionError(f"{path}: accessors[{k}].sparse.indices reach past its {count} elements; export it again")
        out[idx] = _view(doc, buffers, s.values.bufferView, s.values.byteOffset or 0, s.count, dtype, width, path,
                         f"accessors[{k}].sparse.values")
    if a.normalized and normalize and np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        return np.maximum(out.astype(np.float64) / info.max, -1.0)
    return out


def _view(doc, buffers, v, offset, count, dtype, width, path, what) -> np.ndarray:
    views = doc.bufferViews or []
    if not isinstance(v, int) or not 0 <= v < len(views):
        raise MotionError(f"{path}: {what} names bufferView {v}, which does not exist; export it again")
    view = views[v]
    data = buffers[view.buffer]
    start = (view.byteOffset or 0)
    item = np.dtype(dtype).itemsize * width
    stride = view.byteStride or item
    need = offset + (count - 1) * stride + item if count else 0
    if start + view.byteLength > len(data) or need > view.byteLength or stride < item:
        raise MotionError(f"{path}: {what} reaches past the end of its buffer (bufferView {v} is {view.byteLength} bytes "
                          f"at {start}, the buffer {len(data)}): the file is damaged; export it again")
    if count == 0:
        return np.zeros((0, width), dtype)
    raw = np.frombuffer(data, np.uint8, count=need, offset=start + offset)
    if stride == item:
        return raw.view(dtype).reshape(count, width)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(count, item), strides=(stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(count, width)
