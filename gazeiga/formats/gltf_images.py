"""A glTF primitive's colour per vertex: its material's base colour factor x COLOR_0 x its base colour
texture sampled at the vertex's UV (decoded with Pillow, nearest texel, repeat), so the renderer's fast
Lambert path draws it without a texture (pyrender's textured PBR path costs ~4x a pixel)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from gazeiga.errors import MotionError
from gazeiga.formats.gltf_data import Buffers, accessor, uri_bytes

MAX_TEXELS = 8192 * 8192


def vertex_colors(doc, buffers: Buffers, prim, v: int, path: Path, where: str) -> tuple[np.ndarray, bool]:
    """((V, 4) uint8 sRGB colours, whether a texture was baked in)."""
    rgba = np.ones((v, 4))
    baked = False
    material = None
    if prim.material is not None:
        if not 0 <= prim.material < len(doc.materials or []):
            raise MotionError(f"{path}: {where} names material {prim.material}, which does not exist; export it again")
        material = doc.materials[prim.material]
    pbr = material.pbrMetallicRoughness if material is not None else None
    if pbr is not None and pbr.baseColorFactor is not None:
        rgba *= np.clip(np.asarray(pbr.baseColorFactor, float)[:4], 0.0, 1.0)
    if prim.attributes.COLOR_0 is not None:
        c = accessor(doc, buffers, prim.attributes.COLOR_0, path, f"{where}.COLOR_0").astype(float)
        if len(c) == v and c.shape[1] in (3, 4):
            rgba[:, :c.shape[1]] *= np.clip(c, 0.0, 1.0)
    texture = pbr.baseColorTexture if pbr is not None else None
    if texture is not None and texture.index is not None:
        uv_attr = getattr(prim.attributes, f"TEXCOORD_{texture.texCoord or 0}", None)
        if uv_attr is not None:
            uv = accessor(doc, buffers, uv_attr, path, f"{where}.TEXCOORD").astype(float)
            texels = _texture(doc, buffers, texture.index, path)
            if texels is not None and len(uv) == v:
                rgba *= _sample(texels, uv)
                baked = True
    # Linear factors onto sRGB texels: close enough for a flat-shaded stand-in colour.
    return np.round(np.clip(rgba, 0.0, 1.0) * 255).astype(np.uint8), baked


def _texture(doc, buffers: Buffers, k: int, path: Path) -> np.ndarray | None:
    """(H, W, 4) float texels of textures[k]'s image, None when it has no image we can decode."""
    cache = buffers.cache.setdefault("images", {})
    if k in cache:
        return cache[k]
    textures = doc.textures or []
    source = textures[k].source if 0 <= k < len(textures) else None
    cache[k] = None if source is None else _image(doc, buffers, source, path)
    return cache[k]


def _image(doc, buffers: Buffers, k: int, path: Path) -> np.ndarray | None:
    from PIL import Image

    images = doc.images or []
    if not 0 <= k < len(images):
        raise MotionError(f"{path}: image {k} does not exist; export it again")
    image = images[k]
    if image.bufferView is not None:
        view = doc.bufferViews[image.bufferView]
        data = buffers[view.buffer][(view.byteOffset or 0):(view.byteOffset or 0) + view.byteLength]
    elif image.uri:
        data = uri_bytes(path, image.uri, f"images[{k}]")
    else:
        return None
    try:
        with Image.open(io.BytesIO(data)) as im:
            if im.width * im.height > MAX_TEXELS:
                raise MotionError(f"{path}: images[{k}] is {im.width}x{im.height}, larger than gazeiga reads; "
                                  "export smaller textures")
            return np.asarray(im.convert("RGBA"), float) / 255.0
    except MotionError:
        raise
    except Exception:   # Pillow raises many kinds for a damaged or unknown image
        raise MotionError(f"{path}: images[{k}] cannot be decoded (PNG and JPEG are read); export it again") from None


def _sample(texels: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(V, 4) nearest texels at UVs (V, 2) with repeat wrapping (glTF's default sampler)."""
    h, w = texels.shape[:2]
    x = np.floor(np.mod(uv[:, 0], 1.0) * w).astype(int).clip(0, w - 1)
    y = np.floor(np.mod(uv[:, 1], 1.0) * h).astype(int).clip(0, h - 1)
    return texels[y, x]
