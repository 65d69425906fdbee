"""A glTF primitive's base colour as the renderer draws it: per vertex, its material's base colour factor x
COLOR_0; per pixel, its base colour texture (the image decoded with Pillow, the texture's sampler, the
texCoord set the material names, KHR_texture_transform applied to the UVs here, once) multiplying them."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from gazeiga.anim.skin import CLAMP_TO_EDGE, LINEAR, MIN_FILTERS, MIRRORED_REPEAT, NEAREST, REPEAT, Texture
from gazeiga.errors import MotionError
from gazeiga.formats.gltf_data import Buffers, accessor, uri_bytes

MAX_TEXELS = 8192 * 8192
WRAPS = (REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT)


def base_color(doc, buffers: Buffers, prim, v: int, path: Path, where: str) -> tuple:
    """((V, 4) uint8 colours: factor x COLOR_0, (V, 2) float32 UVs or None, Texture or None)."""
    rgba = np.ones((v, 4))
    material = None
    if prim.material is not None:
        if not isinstance(prim.material, int) or not 0 <= prim.material < len(doc.materials or []):
            raise MotionError(f"{path}: {where} names material {prim.material}, which does not exist; export it again")
        material = doc.materials[prim.material]
    pbr = material.pbrMetallicRoughness if material is not None else None
    if pbr is not None and pbr.baseColorFactor is not None:
        rgba *= np.clip(np.asarray(pbr.baseColorFactor, float)[:4], 0.0, 1.0)
    if prim.attributes.COLOR_0 is not None:
        c = accessor(doc, buffers, prim.attributes.COLOR_0, path, f"{where}.COLOR_0").astype(float)
        if len(c) == v and c.shape[1] in (3, 4):
            rgba[:, :c.shape[1]] *= np.clip(c, 0.0, 1.0)
    colors = np.round(np.clip(rgba, 0.0, 1.0) * 255).astype(np.uint8)
    info = pbr.baseColorTexture if pbr is not None else None
    if info is None or info.index is None:
        return colors, None, None
    what = f"materials[{prim.material}].pbrMetallicRoughness.baseColorTexture"
    texture = _texture(doc, buffers, info.index, path, what)
    return colors, _uv(doc, buffers, prim, info, v, path, where, what), texture


def _uv(doc, buffers: Buffers, prim, info, v: int, path: Path, where: str, what: str) -> np.ndarray:
    """(V, 2) float32 the texture's UVs, its KHR_texture_transform applied (an affine map: exact per vertex)."""
    transform = (info.extensions.KHR_texture_transform if info.extensions is not None else None)
    k = transform.texCoord if transform is not None and transform.texCoord is not None else (info.texCoord or 0)
    attr = getattr(prim.attributes, f"TEXCOORD_{k}", None) if isinstance(k, int) else None
    if attr is None:
        raise MotionError(f"{path}: {where}: its {what} reads TEXCOORD_{k}, which the primitive does not have; "
                          "export the mesh again with its UV map")
    uv = accessor(doc, buffers, attr, path, f"{where}.TEXCOORD_{k}").astype(np.float64)
    if uv.shape != (v, 2) or not np.all(np.isfinite(uv)):
        raise MotionError(f"{path}: {where}.TEXCOORD_{k} must be VEC2 finite numbers for each of {v} vertices; "
                          "export the mesh again")
    if transform is not None:
        m = _transform(transform, path, what)
        uv = uv @ m[:, :2].T + m[:, 2]
    return uv.astype(np.float32)


def _transform(t, path: Path, what: str) -> np.ndarray:
    """(2, 3) KHR_texture_transform's offset x rotation x scale (the rotation counter-clockwise in the image)."""
    offset = np.asarray(t.offset if t.offset is not None else (0.0, 0.0), float)
    scale = np.asarray(t.scale if t.scale is not None else (1.0, 1.0), float)
    r = t.rotation if t.rotation is not None else 0.0
    if offset.shape != (2,) or scale.shape != (2,) or not isinstance(r, (int, float)) or \
            not np.all(np.isfinite([*offset, *scale, r])):
        raise MotionError(f"{path}: {what}.extensions.KHR_texture_transform: offset and scale must be 2 numbers and "
                          "rotation a number; export it again")
    c, s = np.cos(r), np.sin(r)
    return np.array([[c * scale[0], s * scale[1], offset[0]], [-s * scale[0], c * scale[1], offset[1]]])


def _texture(doc, buffers: Buffers, k, path: Path, what: str) -> Texture:
    """textures[k] as a Texture (made once per file, so primitives that share it share the object)."""
    cache = buffers.cache.setdefault("textures", {})
    if k in cache:
        return cache[k]
    textures = doc.textures or []
    if not isinstance(k, int) or not 0 <= k < len(textures):
        raise MotionError(f"{path}: {what} names texture {k}, which does not exist (the file has {len(textures)}); "
                          "export it again")
    t = textures[k]
    if t.source is None:
        raise MotionError(f"{path}: textures[{k}] has no source image (a texture of an extension gazeiga does not "
                          "read, e.g. KTX2 or WebP); export its image as PNG or JPEG")
    sampler = _sampler(doc, t.sampler, path, f"textures[{k}]")
    cache[k] = Texture(_image(doc, buffers, t.source, path), *sampler, name=t.name or f"texture{k}")
    return cache[k]


def _sampler(doc, k, path: Path, what: str) -> tuple:
    """((wrap s, wrap t), mag filter, min filter) of samplers[k] (None: glTF's default, repeat and our choice)."""
    if k is None:
        return (REPEAT, REPEAT), None, None
    samplers = doc.samplers or []
    if not isinstance(k, int) or not 0 <= k < len(samplers):
        raise MotionError(f"{path}: {what} names sampler {k}, which does not exist (the file has {len(samplers)}); "
                          "export it again")
    s = samplers[k]
    wrap = tuple(REPEAT if w is None else w for w in (s.wrapS, s.wrapT))
    if any(w not in WRAPS for w in wrap) or s.magFilter not in (None, NEAREST, LINEAR) or \
            s.minFilter not in (None, *MIN_FILTERS):
        raise MotionError(f"{path}: samplers[{k}]: wrapS/wrapT must be 10497, 33071 or 33648, magFilter 9728 or 9729, "
                          f"minFilter 9728, 9729 or 9984-9987 (got {s.wrapS}, {s.wrapT}, {s.magFilter}, {s.minFilter}); "
                          "export it again")
    return wrap, s.magFilter, s.minFilter


def _image(doc, buffers: Buffers, k, path: Path) -> np.ndarray:
    """(H, W, 4) uint8 RGBA of images[k]."""
    from PIL import Image

    images = doc.images or []
    if not isinstance(k, int) or not 0 <= k < len(images):
        raise MotionError(f"{path}: image {k} does not exist (the file has {len(images)}); export it again")
    image = images[k]
    if image.bufferView is not None:
        views = doc.bufferViews or []
        if not isinstance(image.bufferView, int) or not 0 <= image.bufferView < len(views):
            raise MotionError(f"{path}: images[{k}] names bufferView {image.bufferView}, which does not exist; "
                              "export it again")
        view = views[image.bufferView]
        data = buffers[view.buffer][(view.byteOffset or 0):(view.byteOffset or 0) + view.byteLength]
    elif image.uri:
        data = uri_bytes(path, image.uri, f"images[{k}]")
    else:
        raise MotionError(f"{path}: images[{k}] has neither a uri nor a bufferView; export it again")
    try:
        with Image.open(io.BytesIO(data)) as im:
            if im.width * im.height > MAX_TEXELS:
                raise MotionError(f"{path}: images[{k}] is {im.width}x{im.height}, larger than gazeiga reads; "
                                  "export smaller textures")
            return np.ascontiguousarray(np.asarray(im.convert("RGBA"), np.uint8))
    except MotionError:
        raise
    except Exception:   # Pillow raises many kinds for a damaged or unknown image
        raise MotionError(f"{path}: images[{k}] cannot be decoded (PNG and JPEG are read); export it again") from None
