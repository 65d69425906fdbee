"""gazeiga.render.compose: pairs and contact sheets from real MP4 clips, small sizes."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from conftest import files_in, fill_disk, synth
from gazeiga.errors import ClipMismatch, FileError, VideoError
from gazeiga.render.compose import (
    BAR_FG,
    BAR_PX,
    HEADER_BG,
    compose_pair,
    contact_sheet,
    divider_width,
    header_height,
    pair_header,
    pair_size,
)
from gazeiga.render.video import VideoInfo, probe, read_frames, write_clip

FPS = 10


@pytest.fixture()
def clip(tmp_path) -> tuple[Path, np.ndarray]:
    frames = synth(12, 96, 72)
    return write_clip(tmp_path / "clip.mp4", frames, FPS), frames


@pytest.fixture()
def two_clips(tmp_path) -> tuple[Path, Path]:
    a = write_clip(tmp_path / "a.mp4", synth(10, 96, 72), FPS)
    b = write_clip(tmp_path / "b.mp4", 255 - synth(10, 96, 72, phase=37), FPS)
    return a, b


# ----------------------------------------------------------------------------------- sheets

def drawn_header(clip_width: int, clip_height: int, match_id: str, n: int) -> np.ndarray:
    """(n, header height, pair width, 3): the header pair_header draws, with frame i's timeline bar
    filled to (i + 1) / n of the width (to the nearest even px, as the chroma grid places it)."""
    head = pair_header(clip_width, header_height(clip_height), match_id)
    out = np.repeat(head[None], n, axis=0)
    width = head.shape[1]
    for i in range(n):
        out[i, -BAR_PX:, :2 * math.floor(width * (i + 1) / (2 * n) + 0.5)] = BAR_FG
    return out


def top_level_boxes(mp4: Path) -> list[str]:
    """The MP4's top-level box types in file order (ftyp, moov, mdat...)."""
    data, boxes, at = mp4.read_bytes(), [], 0
    while at + 8 <= len(data):
        size, kind = int.from_bytes(data[at:at + 4], "big"), data[at + 4:at + 8].decode("latin-1")
        if size == 1:
            size = int.from_bytes(data[at + 8:at + 16], "big")
        boxes.append(kind)
        at += size if size else len(data)
    return boxes


def video_stream_line(mp4: Path) -> str:
    """ffmpeg's description of the file's video stream ("Video: h264 (High) ... yuv420p(...) ...")."""
    log = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(mp4)], capture_output=True,
                         text=True).stderr
    return next(line for line in log.splitlines() if "Video:" in line)


def test_a_pair_decodes_to_its_clips_beside_each_other_under_the_drawn_header(tmp_path, two_clips):
    a, b = two_clips
    out = compose_pair(a, b, tmp_path / "pairs" / "g001-r1-m2.mp4", match_id="g001-r1-m2", fps=FPS)
    hh, d = header_height(72), divider_width(96)
    assert hh % 2 == 0 and hh > BAR_PX and d % 2 == 0 and d >= 4
    assert pair_size(96, 72) == (192 + d, 72 + hh)
    assert probe(out) == VideoInfo(n_frames=10, width=192 + d, height=72 + hh, fps=10.0)
    pair = read_frames(out)
    for half, clip in ((pair[:, hh:, :96], a), (pair[:, hh:, 96 + d:], b)):   # one H.264 generation apart
        err = np.abs(half.astype(int) - read_frames(clip))
        assert err.mean() < 2.5 and np.percentile(err, 99) <= 12
    divider = pair[:, hh:, 96 + 1:96 + d - 1].astype(int)           # (inner columns: H.264 blurs its edges)
    assert np.abs(divider - HEADER_BG).max() < 24                    # a dark strip between A and B
    err = np.abs(pair[:, :hh].astype(int) - drawn_header(96, 72, "g001-r1-m2", 10))
    assert err.mean() < 1.5 and np.percentile(err, 99) <= 12 and np.percentile(err, 99.9) <= 40  # text edges
    assert pair[:, : hh - BAR_PX].astype(int).std() > 10  # labels drawn
    assert files_in(tmp_path / "pairs") == [out]
    stream = video_stream_line(out)
    assert "h264 (High)" in stream and "yuv420p" in stream
    assert top_level_boxes(out).index("moov") < top_level_boxes(out).index("mdat")  # faststart: plays as it loads


def test_compose_pair_timeline_bar_grows(tmp_path, two_clips):
    a, b = two_clips
    pair = read_frames(compose_pair(a, b, tmp_path / "p.mp4", match_id="m", fps=FPS))
    bar = pair[:, header_height(72) - BAR_PX + 1: header_height(72) - 1].astype(int)
    orange = (bar[..., 0] > 180) & (bar[..., 2] < 100)  # (N, rows, pair width)
    filled = orange.all(axis=1).mean(axis=1)  # fraction of the width per frame
    assert filled[0] < 0.25 and filled[-1] > 0.95
    assert np.all(np.diff(filled) > -0.02)


def ink_columns(header: np.ndarray) -> np.ndarray:
    """(W,) bool: columns of the header's text rows with any text drawn (not the background)."""
    return (np.abs(header[:-BAR_PX].astype(int) - HEADER_BG).max(axis=2) > 40).any(axis=0)


def test_pair_header_draws_labels_and_empty_bar():
    head = pair_header(96, 40, "g001-r1-m2")
    assert head.shape == (40, 192 + divider_width(96), 3) and head.dtype == np.uint8
    assert not np.array_equal(head[:36, :64], head[:36, -64:])
    assert (head[-BAR_PX:] == head[-1, 0]).all()
    assert all(header_height(h) % 2 == 0 for h in range(2, 1200, 2))


@pytest.mark.parametrize("label_a, label_b, match_id", [
    ("A", "B", "g001-r1-m2"),
    ("A: a very long label for the left clip", "B: and another one, just as long", "g010-r3-m1 (the final)"),
])
def test_header_text_stays_in_its_column_whatever_its_length(label_a, label_b, match_id):
    """Label A over clip A, the match id over the divider, label B over clip B, none touching another."""
    w, hh = 480, header_height(360)
    head = pair_header(w, hh, match_id, label_a, label_b)
    width = pair_size(w, 360)[0]
    ink = ink_columns(head)
    assert ink.shape == (width,) and not ink[:w // 4].any() and not ink[width - w // 4:].any()
    edges = (w // 4, 3 * w // 4, width - 3 * w // 4, width - w // 4)     # A | id | B columns
    for lo, hi in zip(edges, edges[1:]):
        assert ink[lo + 1:hi - 1].any()                                      # each column has its text...
    for edge in edges:
        assert not ink[edge - 1:edge + 1].any()                              # ...and none crosses into the next
    ink_rows = (np.abs(head.astype(int) - HEADER_BG).max(axis=2) > 40).any(axis=1)
    assert not ink_rows[:1].any() and not ink_rows[-BAR_PX - 1:-BAR_PX].any()  # inside the strip, above the bar


def test_compose_pair_rejects_mismatched_clips(tmp_path, two_clips):
    a, _ = two_clips
    shorter = write_clip(tmp_path / "short.mp4", synth(9, 96, 72), FPS)
    smaller = write_clip(tmp_path / "small.mp4", synth(10, 64, 48), FPS)
    for other, match in [(shorter, "short.mp4: 9 frames"), (smaller, "small.mp4: 10 frames of 64x48")]:
        with pytest.raises(VideoError, match=match):
            compose_pair(a, other, tmp_path / "p.mp4", match_id="m", fps=FPS)
    with pytest.raises(VideoError, match="no such video file"):
        compose_pair(a, tmp_path / "missing.mp4", tmp_path / "p.mp4", match_id="m", fps=FPS)
    assert not (tmp_path / "p.mp4").exists()
    assert not [p for p in files_in(tmp_path) if ".partial-" in p.name]


def test_contact_sheet_grid_size_and_tiles(tmp_path):
    frames = synth(5, 64, 48)
    out = contact_sheet(frames, tmp_path / "sheet.png", columns=3)
    img = np.asarray(Image.open(out))
    assert img.shape == (2 * 48 + 2, 3 * 64 + 2 * 2, 3)
    assert np.array_equal(img[:48, :64], frames[0])
    assert np.array_equal(img[50:, 66:130], frames[4])
    assert files_in(tmp_path) == [out]


def test_contact_sheet_labels(tmp_path):
    frames = synth(2, 64, 48)
    plain = np.asarray(Image.open(contact_sheet(frames, tmp_path / "a.png")))
    labelled = np.asarray(Image.open(contact_sheet(frames, tmp_path / "b.png", labels=["t=0", "t=1"])))
    assert plain.shape == labelled.shape == (48, 130, 3)
    assert not np.array_equal(plain[:16, :40], labelled[:16, :40])
    with pytest.raises(VideoError, match="1 labels for 2 frames"):
        contact_sheet(frames, tmp_path / "c.png", labels=["x"])
    with pytest.raises(VideoError, match="no frames"):
        contact_sheet([], tmp_path / "c.png")
    assert not (tmp_path / "c.png").exists()


def test_compose_pair_with_known_clips_decodes_each_once_and_still_checks(tmp_path, two_clips):
    a, b = two_clips
    known = VideoInfo(n_frames=10, width=96, height=72, fps=10.0)
    fast = compose_pair(a, b, tmp_path / "fast.mp4", match_id="m", fps=FPS, clips=known)
    slow = compose_pair(a, b, tmp_path / "slow.mp4", match_id="m", fps=FPS)
    assert np.array_equal(read_frames(fast), read_frames(slow))
    wrong = {"short.mp4": (synth(9, 96, 72), "ends at frame 9"), "long.mp4": (synth(11, 96, 72), "is too long at frame 10"),
             "small.mp4": (synth(10, 64, 48), "is 64x48 at frame 0"), "wide.mp4": (synth(10, 128, 72), "is 128x72 at frame 0"),
             "tall.mp4": (synth(10, 96, 80), "is 96x80 at frame 0")}
    for name, (frames, says) in wrong.items():
        other = write_clip(tmp_path / name, frames, FPS)
        for first, second in ((a, other), (other, b)):
            with pytest.raises(ClipMismatch, match=f"{other.name} {says}, not 10 frames of 96x72") as e:
                compose_pair(first, second, tmp_path / "p.mp4", match_id="m", fps=FPS, clips=known)
            assert e.value.clip == other  # which clip to render again
    assert not (tmp_path / "p.mp4").exists()
    assert not [p for p in files_in(tmp_path) if ".partial-" in p.name]


def test_a_pair_written_on_a_full_disk_says_the_disk_is_full(tmp_path, small_disk):
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (40, 64, 64, 3), dtype=np.uint8) for _ in range(2)]  # noise: a big pair
    clips = [write_clip(tmp_path / f"{side}.mp4", f, FPS) for side, f in zip("ab", frames)]
    fill_disk(small_disk)
    with pytest.raises(FileError, match=r"pair.mp4: the disk is full; free some space and run the command again"):
        compose_pair(*clips, small_disk / "pair.mp4", match_id="g000-r1-m1", fps=FPS)
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler"]


def test_an_ffmpeg_whose_report_lacks_the_frame_counts_writes_nothing_and_says_which_to_use(tmp_path, two_clips,
                                                                                           monkeypatch):
    """Another ffmpeg (IMAGEIO_FFMPEG_EXE) that reports less than the bundled one: here the bundled one
    made quiet, so the frames it decoded cannot be checked."""
    import imageio_ffmpeg

    quiet = tmp_path / "quiet-ffmpeg"
    quiet.write_text(f'#!/bin/sh\nfor a in "$@"; do [ "$a" = verbose ] && a=error; set -- "$@" "$a"; shift; done\n'
                     f'exec {imageio_ffmpeg.get_ffmpeg_exe()} "$@"\n')
    quiet.chmod(0o755)
    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", lambda: str(quiet))
    with pytest.raises(VideoError, match="use imageio-ffmpeg's bundled ffmpeg"):
        compose_pair(*two_clips, tmp_path / "pairs" / "p.mp4", match_id="m", fps=FPS,
                     clips=VideoInfo(n_frames=10, width=96, height=72, fps=10.0))
    assert files_in(tmp_path / "pairs") == []
