"""The benchmark's reference path for pairs, as `stock` is for rendering: how gazeiga composed a pair
before it used an ffmpeg filter graph (issue 22). Both clips are decoded to numpy frames, pasted under
the header with the timeline bar drawn in Python, and piped back through an encoder; it draws the same
layout. Not used by gazeiga; `bench_farm.py` times it beside `compose.compose_pair`.

    python benchmarks/compose_reference.py advance RUN --silent    # `gazeiga advance` composing the old way
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gazeiga.render import compose  # noqa: E402
from gazeiga.render.video import VideoInfo, iter_frames, write_clip  # noqa: E402


def compose_pair_python(clip_a, clip_b, out_path, *, match_id: str, fps: float, label_a: str = "A",
                        label_b: str = "B", clips: VideoInfo | None = None) -> Path:
    """compose.compose_pair with every frame through Python (the checks are compose_pair's)."""
    if clips is None:
        clips = compose._same_clips(clip_a, clip_b, out_path)
    w, h = clips.width, clips.height
    header = compose.pair_header(w, compose.header_height(h), match_id, label_a, label_b)
    return write_clip(out_path, _pair_frames(clip_a, clip_b, header, clips), fps, size=compose.pair_size(w, h),
                      expected_frames=clips.n_frames)


def _pair_frames(clip_a, clip_b, header, clips: VideoInfo):
    hh, width = header.shape[:2]
    n = clips.n_frames
    with contextlib.closing(iter_frames(clip_a)) as fa, contextlib.closing(iter_frames(clip_b)) as fb:
        for i, (a, b) in enumerate(zip(fa, fb)):
            w = a.shape[1]
            out = np.empty((hh + a.shape[0], width, 3), np.uint8)
            out[:hh] = header
            out[hh - compose.BAR_PX:hh, :round(width * (i + 1) / n)] = compose.BAR_FG
            out[hh:, :w] = a
            out[hh:, w:width - w] = compose.HEADER_BG
            out[hh:, width - w:] = b
            yield out


def install() -> None:
    """Make this process's gazeiga compose pairs the old way, one after the other (for the reference
    `advance`)."""
    from gazeiga.review import rendering

    compose.compose_pair = compose_pair_python
    rendering.cpu_count = lambda: 1     # one composing thread: a pair at a time


if __name__ == "__main__":
    install()
    from gazeiga.cli import main

    main()
