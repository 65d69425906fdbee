"""What a rater and an operator look at, built from finished clips: the side-by-side pair (A | B with
a dark divider between them, under a header with the labels, the match id and a timeline bar) and
contact sheets. Frames are `(H, W, 3) uint8` RGB; every file is written atomically.

The labels and the match id are fitted into the header, each in its own column (A over clip A, the id
over the divider, B over clip B), so no text ever runs into another or into a view.
"""

from __future__ import annotations

import contextlib
import itertools
import math
from pathlib import Path
from typing import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont, PngImagePlugin

from gazeiga.errors import ClipMismatch, VideoError
from gazeiga.fsio import atomic_output
from gazeiga.render.video import FilterReport, VideoInfo, iter_frames, probe, write_filtered

BAR_PX = 4  # height of the timeline bar at the bottom of a pair's header
# A pair is encoded once, then only watched: x264's superfast takes 0.89 s of CPU for a 960-wide 6 s pair against
# veryfast's 1.34 s, and keeps more of the clips (41.6 against 39.0 dB PSNR), for 2.2x the bytes (1.7 against 0.76 MB)
PAIR_PRESET = "superfast"
HEADER_BG = (24, 24, 24)
LABEL_FG = (240, 240, 240)
MATCH_FG = (170, 170, 170)
BAR_BG = (64, 64, 64)
BAR_FG = (255, 170, 0)


def divider_width(clip_width: int) -> int:
    """Width in px (even, so the pair's width stays even) of the dark strip between clip A and clip B."""
    return max(4, 2 * round(clip_width / 120))


def pair_size(clip_width: int, clip_height: int) -> tuple[int, int]:
    """(width, height) px of the pair of two clips of this size: A, divider, B; header on top."""
    return 2 * clip_width + divider_width(clip_width), clip_height + header_height(clip_height)


def header_height(clip_height: int) -> int:
    """Height in px (even) of the label strip `compose_pair` puts above clips `clip_height` px tall."""
    h = max(24, clip_height // 8)
    return h + h % 2


def compose_pair(clip_a: Path | str, clip_b: Path | str, out_path: Path | str, *, match_id: str,
                 fps: float, label_a: str = "A", label_b: str = "B", clips: VideoInfo | None = None) -> Path:
    """Write A | B side by side under a header (labels, match id, timeline bar), atomically.

    Both clips must decode to the same frame count and size (W, H); the output is pair_size(W, H):
    clip A at x = 0 and clip B at x = W + divider_width(W), below header_height(H) rows, each its
    decoded frames as they are (one H.264 generation more; no colour conversion on the way).
    One ffmpeg process decodes both, lays them out under the drawn header and draws the bar
    (`_pair_graph`); no frame passes through Python. `clips`, when the caller knows what both clips
    are (a run knows its render settings), saves decoding each one up front; ffmpeg's report of the
    frames it decoded is then checked instead, and a clip that is not `clips` is ClipMismatch.
    """
    if clips is None:
        clips = _same_clips(clip_a, clip_b, out_path)
    w, h, n = clips.width, clips.height, clips.n_frames

    def check(report: FilterReport) -> None:
        if report.sizes == ((w, h),) * 2 and report.decoded == (n, n) and report.encoded == n:
            return
        _find_mismatch(clip_a, clip_b, clips, out_path)     # which clip is wrong, and how: decodes both
        if not report.error and None not in report.decoded + report.sizes:  # (else write_filtered says why)
            raise VideoError(f"{out_path}: ffmpeg wrote {report.encoded} frames from clips of "
                             f"{report.decoded} frames, expected {n}; nothing was written")

    header = pair_header(w, header_height(h), match_id, label_a, label_b)
    write_filtered(out_path, [clip_a, clip_b], _pair_graph(w, h, n, fps), fps, still=header, check=check,
                   preset=PAIR_PRESET)
    return Path(out_path)


def _pair_graph(clip_width: int, clip_height: int, n_frames: int, fps: float) -> str:
    """The ffmpeg filter graph of a pair: inputs 0 and 1 the clips, input 2 the header (one frame,
    repeated); output [out]. hstack and vstack run to their longest input, so a clip that is too long
    shows in the frame count, and refuse inputs whose heights (widths) differ."""
    d, hh = divider_width(clip_width), header_height(clip_height)
    width = pair_size(clip_width, clip_height)[0]
    rate = repr(float(fps))
    # Frame i of n fills (i + 1) / n of the width, to the nearest even px (ffmpeg's round: halves away
    # from zero): a yuv420p overlay sits on the chroma grid, and ffmpeg would round an odd x down itself.
    bar_x = f"2*round(W*(round(t*{rate})+1)/{2 * n_frames})-W"
    return (f"[0:v]pad=iw+{d}:ih:0:0:color={_hex(HEADER_BG)}[a];"
            f"[a][1:v]hstack=inputs=2[ab];"
            f"[2:v]format=yuv420p[head];"       # else vstack would meet the RGB header in RGB: every frame converted twice
            f"[head][ab]vstack=inputs=2,setpts=N/({rate}*TB)[hv];"
            f"color=c={_hex(BAR_FG)}:s={width}x{BAR_PX}:r={rate}[bar];"
            f"[hv][bar]overlay=x='{bar_x}':y={hh - BAR_PX}:shortest=1,format=yuv420p[out]")


def _hex(rgb: tuple[int, int, int]) -> str:
    return "0x" + "".join(f"{c:02X}" for c in rgb)


def _same_clips(clip_a: Path | str, clip_b: Path | str, out_path: Path | str) -> VideoInfo:
    info_a, info_b = probe(clip_a), probe(clip_b)
    if (info_a.n_frames, info_a.width, info_a.height) != (info_b.n_frames, info_b.width, info_b.height):
        raise VideoError(f"{out_path}: clips differ ({clip_a}: {info_a.n_frames} frames of "
                         f"{info_a.width}x{info_a.height}, {clip_b}: {info_b.n_frames} frames of "
                         f"{info_b.width}x{info_b.height}); render both with the same settings")
    return info_a


def _find_mismatch(clip_a: Path | str, clip_b: Path | str, clips: VideoInfo, out_path: Path | str) -> None:
    """ClipMismatch naming the first clip that is not `clips`, frame for frame; returns if both are."""
    n, count = clips.n_frames, 0
    with contextlib.closing(iter_frames(clip_a)) as fa, contextlib.closing(iter_frames(clip_b)) as fb:
        for count, frames in enumerate(itertools.zip_longest(fa, fb)):
            sides = list(zip((clip_a, clip_b), frames))
            for clip, frame in sides:          # (the one with frames left over, not the one that ended)
                if frame is not None and count >= n:
                    _mismatch(out_path, clip, f"is too long at frame {count}", clips)
            for clip, frame in sides:
                if frame is None or frame.shape[:2] != (clips.height, clips.width):
                    what = "ends" if frame is None else f"is {frame.shape[1]}x{frame.shape[0]}"
                    _mismatch(out_path, clip, f"{what} at frame {count}", clips)
            count += 1
    if count < n:
        _mismatch(out_path, clip_a, f"ends at frame {count}", clips)


def _mismatch(out_path: Path | str, clip: Path | str, what: str, clips: VideoInfo):
    raise ClipMismatch(f"{out_path}: {clip} {what}, not {clips.n_frames} frames of {clips.width}x{clips.height}; "
                       "render it again with the run's settings", clip)


def pair_header(clip_width: int, height: int, match_id: str, label_a: str = "A",
                label_b: str = "B") -> np.ndarray:
    """The static header strip over a pair of clips clip_width px wide: (height, pair width, 3) uint8.
    Label A is centred over clip A, label B over clip B, the match id over the divider, each shrunk to
    fit its column (half a clip wide for a label; the rest for the id); an empty timeline bar fills the
    bottom BAR_PX rows."""
    width = pair_size(clip_width, 2)[0]
    img = Image.new("RGB", (width, height), HEADER_BG)
    draw = ImageDraw.Draw(img)
    text_h = height - BAR_PX
    columns = ((clip_width / 2, clip_width / 2, label_a, 0.8, LABEL_FG),
               (width / 2, width - 2 * clip_width + clip_width / 2, match_id, 0.45, MATCH_FG),
               (width - clip_width / 2, clip_width / 2, label_b, 0.8, LABEL_FG))
    for x, column_w, text, size, colour in columns:
        font = _fitted_font(draw, text, int(text_h * size), column_w - 4, text_h - 4)
        _text_centred(draw, (x, text_h / 2), text, font, colour)
    out = np.asarray(img).copy()
    out[-BAR_PX:] = BAR_BG
    return out


def _fitted_font(draw: ImageDraw.ImageDraw, text: str, size: int, max_w: float, max_h: float):
    """The default font at `size` px, or smaller until `text` fits in max_w x max_h."""
    while True:
        font = _font(size)
        left, top, right, bottom = draw.textbbox((0, 0), text, font=font)
        if (right - left <= max_w and bottom - top <= max_h) or size <= 6 or not hasattr(font, "size"):
            return font
        size -= 1


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)  # scalable on Pillow >= 10.1 with FreeType
    except (TypeError, OSError, ImportError):
        return ImageFont.load_default()


def _text_centred(draw: ImageDraw.ImageDraw, centre: tuple[float, float], text: str, font,
                  fill: tuple[int, int, int]) -> None:
    left, top, right, bottom = draw.textbbox((0, 0), text, font=font)
    x = centre[0] - (left + right) / 2
    y = centre[1] - (top + bottom) / 2
    draw.text((round(x), round(y)), text, font=font, fill=fill)


# ---------------------------------------------------------------------------------------------- sheet

def contact_sheet(frames: Sequence[np.ndarray] | np.ndarray, out_png: Path | str, *, columns: int = 4,
                  labels: Sequence[str] | None = None, gap: int = 2, text: dict | None = None) -> Path:
    """Tile K frames (each (H, W, 3) uint8, same shape) into a PNG, row by row, atomically.

    The sheet is (cols*W + (cols-1)*gap) x (rows*H + (rows-1)*gap) px, cols = min(columns, K),
    rows = ceil(K / cols). labels (K strings) are drawn in each tile's top-left corner. text: PNG text
    chunks (key -> str) to store, read back with `sheet_text`.
    """
    out_png = Path(out_png)
    tiles = [np.asarray(f) for f in frames]
    _check_sheet(out_png, tiles, columns, labels)
    h, w = tiles[0].shape[:2]
    cols = min(columns, len(tiles))
    rows = math.ceil(len(tiles) / cols)
    sheet = Image.new("RGB", (cols * w + (cols - 1) * gap, rows * h + (rows - 1) * gap), HEADER_BG)
    draw = ImageDraw.Draw(sheet)
    font = _font(max(10, h // 10))
    for k, tile in enumerate(tiles):
        x, y = (k % cols) * (w + gap), (k // cols) * (h + gap)
        sheet.paste(Image.fromarray(tile), (x, y))
        if labels is not None:
            box = draw.textbbox((x + 3, y + 2), labels[k], font=font)
            draw.rectangle((box[0] - 2, box[1] - 1, box[2] + 2, box[3] + 1), fill=HEADER_BG)
            draw.text((x + 3, y + 2), labels[k], font=font, fill=LABEL_FG)
    info = PngImagePlugin.PngInfo()
    for key, value in (text or {}).items():
        info.add_itxt(key, value)
    with atomic_output(out_png) as tmp:
        sheet.save(tmp, format="PNG", pnginfo=info)
    return out_png


def sheet_text(png: Path | str) -> dict:
    """The PNG text chunks `contact_sheet` stored ({} if the file is missing or not a PNG)."""
    try:
        with Image.open(png) as img:
            return dict(getattr(img, "text", {}))
    except (OSError, SyntaxError, ValueError):
        return {}


def _check_sheet(out_png: Path, tiles: list[np.ndarray], columns: int,
                 labels: Sequence[str] | None) -> None:
    if not tiles:
        raise VideoError(f"{out_png}: no frames for the contact sheet")
    if columns < 1:
        raise VideoError(f"{out_png}: columns must be >= 1, got {columns}")
    shape = tiles[0].shape
    for k, t in enumerate(tiles):
        if t.dtype != np.uint8 or t.ndim != 3 or t.shape[2] != 3 or t.shape != shape:
            raise VideoError(f"{out_png}: frame {k} is {t.dtype} {t.shape}; need (H, W, 3) uint8, "
                             f"all {shape}")
    if labels is not None and len(labels) != len(tiles):
        raise VideoError(f"{out_png}: {len(labels)} labels for {len(tiles)} frames; give one per frame")
