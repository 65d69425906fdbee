"""gazeiga.video: real MP4 files in tmp_path, real encode and decode, small sizes."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, files_in, mad, synth
from gazeiga.errors import VideoError
from gazeiga.render.video import VideoInfo, iter_frames, probe, read_frames, sample_frames, verify_clip, write_clip

FPS = 10


@pytest.fixture()
def clip(tmp_path) -> tuple[Path, np.ndarray]:
    frames = synth(12, 96, 72)
    return write_clip(tmp_path / "clip.mp4", frames, FPS), frames


# ---------------------------------------------------------------------------------- write and read

@pytest.mark.parametrize("w,h", [(96, 72), (480, 360), (66, 34)])
def test_round_trip_keeps_size_count_and_pixels(tmp_path, caplog, w, h):
    frames = synth(8, w, h)
    caplog.set_level(logging.DEBUG)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # imageio-ffmpeg's reader never closes ffmpeg's pipes when ffmpeg exits first (end of
        # stream), so every full decode ends in a ResourceWarning from its generator; not ours.
        warnings.filterwarnings("ignore", category=ResourceWarning)
        out = write_clip(tmp_path / "c.mp4", iter(frames), FPS, size=(w, h), expected_frames=8)
        got = read_frames(out)
    assert out == tmp_path / "c.mp4" and files_in(tmp_path) == [out]
    assert got.shape == (8, h, w, 3) and got.dtype == np.uint8   # 66x34: no resize to a multiple of 16
    assert mad(got, frames) < 4
    assert np.median(np.abs(got.astype(int) - frames)) <= 2
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], caplog.text


def test_probe_counts_frames_and_iter_frames_streams(clip):
    path, frames = clip
    assert probe(path) == VideoInfo(n_frames=12, width=96, height=72, fps=10.0)
    assert probe(path).duration_s == pytest.approx(1.2)
    streamed = list(iter_frames(path))
    assert len(streamed) == 12 and all(f.shape == (72, 96, 3) for f in streamed)
    assert np.array_equal(np.stack(streamed), read_frames(path))


def test_verify_clip_checks_count_and_size(clip):
    path, _ = clip
    assert verify_clip(path, 12, 96, 72).n_frames == 12
    for n, w, h in [(11, 96, 72), (13, 96, 72), (12, 94, 72), (12, 96, 70)]:
        with pytest.raises(VideoError, match="clip.mp4: decodes to 12 frames of 96x72"):
            verify_clip(path, n, w, h)


def test_missing_and_garbage_files_are_video_errors(tmp_path):
    with pytest.raises(VideoError, match="no such video file"):
        verify_clip(tmp_path / "nope.mp4", 1, 96, 72)
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video at all" * 100)
    with pytest.raises(VideoError, match="junk.mp4: cannot be decoded"):
        probe(junk)


def test_truncated_file_fails_verification(clip):
    path, _ = clip
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(VideoError, match="clip.mp4"):
        verify_clip(path, 12, 96, 72)


# ------------------------------------------------------------------------------ rejected writes

def test_odd_size_rejected_before_encoding(tmp_path):
    with pytest.raises(VideoError, match=r"95x72 has an odd side.*e\.g\. 96x72"):
        write_clip(tmp_path / "odd.mp4", synth(3, 95, 72), FPS)
    with pytest.raises(VideoError, match="odd side"):
        write_clip(tmp_path / "odd.mp4", iter(()), FPS, size=(96, 71))
    assert files_in(tmp_path) == []


def test_expected_frames_mismatch_leaves_nothing(tmp_path):
    for n in (4, 6):
        with pytest.raises(VideoError, match=f"got {n} frames, expected 5"):
            write_clip(tmp_path / "c.mp4", synth(n, 64, 48), FPS, expected_frames=5)
    assert files_in(tmp_path) == []


@pytest.mark.parametrize("bad, match", [
    (np.zeros((48, 62, 3), np.uint8), "frame 2 is 62x48, the clip is 64x48"),
    (np.zeros((48, 64, 3), np.float32), "frame 2 is float32"),
    (np.zeros((48, 64), np.uint8), r"frame 2 is uint8 \(48, 64\)"),
])
def test_inconsistent_frames_leave_nothing(tmp_path, bad, match):
    frames = [*synth(2, 64, 48), bad, *synth(2, 64, 48)]
    with pytest.raises(VideoError, match=match):
        write_clip(tmp_path / "c.mp4", frames, FPS)
    assert files_in(tmp_path) == []


def test_size_argument_is_checked(tmp_path):
    with pytest.raises(VideoError, match="frame 0 is 64x48, the clip is 96x72"):
        write_clip(tmp_path / "c.mp4", synth(2, 64, 48), FPS, size=(96, 72))
    assert files_in(tmp_path) == []


def test_generator_raising_midway_leaves_nothing(tmp_path):
    def frames():
        yield from synth(20, 64, 48)
        raise RuntimeError("renderer crashed")

    with pytest.raises(RuntimeError, match="renderer crashed"):
        write_clip(tmp_path / "c.mp4", frames(), FPS)
    assert files_in(tmp_path) == []


def test_no_frames_and_bad_settings_are_errors(tmp_path):
    with pytest.raises(VideoError, match="no frames"):
        write_clip(tmp_path / "c.mp4", [], FPS)
    with pytest.raises(VideoError, match="unknown x264 preset 'quick'"):
        write_clip(tmp_path / "c.mp4", synth(2, 64, 48), FPS, preset="quick")
    with pytest.raises(VideoError, match="crf must be in 0..51"):
        write_clip(tmp_path / "c.mp4", synth(2, 64, 48), FPS, crf=60)
    with pytest.raises(VideoError, match="fps must be > 0"):
        write_clip(tmp_path / "c.mp4", synth(2, 64, 48), 0)
    assert files_in(tmp_path) == []


# ---------------------------------------------------------------------------------- killed encoder

CHILD = """
import sys
import numpy as np
from gazeiga.render.video import write_clip

pool = np.random.default_rng(0).integers(0, 256, (16, 72, 96, 3), dtype=np.uint8)

def frames(n):
    for i in range(n):
        if i == 40:
            print("writing", flush=True)
        yield pool[i % 16]

write_clip(sys.argv[1], frames(int(sys.argv[2])), 10, expected_frames=int(sys.argv[2]))
"""
LONG = 200_000


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] not in "ZX"
    except OSError:
        return False


def _wait_for(predicate, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


@pytest.mark.parametrize("scope", ["encoder too", "python only"])
def test_killed_encoder_leaves_no_final_file(tmp_path, scope):
    """SIGKILL mid-write. imageio-ffmpeg starts ffmpeg in its own process group (setpgrp), so
    killing Python (or its group) orphans ffmpeg, which then finishes the temp file as a playable
    but short MP4: only its .partial- name and verify_clip's frame count reject it."""
    final = tmp_path / "long.mp4"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(final), str(LONG)], env=env,
                            stdout=subprocess.PIPE, text=True)
    encoders: list[int] = []
    try:
        assert proc.stdout.readline().strip() == "writing"
        assert _wait_for(lambda: any(p.stat().st_size > 0 for p in files_in(tmp_path)), 20)
        encoders = _children(proc.pid)
        assert encoders, "ffmpeg subprocess not found"
        os.kill(proc.pid, signal.SIGKILL)
        if scope == "encoder too":
            for pid in encoders:
                os.kill(pid, signal.SIGKILL)
        proc.wait(timeout=10)
        assert _wait_for(lambda: not any(_running(p) for p in encoders), 30)
    finally:
        for pid in [proc.pid, *encoders]:
            if _running(pid):
                os.kill(pid, signal.SIGKILL)
        proc.wait(timeout=10)
        proc.stdout.close()
    assert not final.exists()
    leftovers = files_in(tmp_path)
    assert len(leftovers) == 1 and ".partial-" in leftovers[0].name
    with pytest.raises(VideoError):
        verify_clip(leftovers[0], LONG, 96, 72)


# ------------------------------------------------------------------------------------------ pairs

def test_sample_frames_picks_evenly_spaced_frames(clip):
    path, _ = clip
    idx, frames = sample_frames(path, 4)
    assert idx.tolist() == [0, 4, 7, 11]
    assert np.array_equal(frames, read_frames(path)[idx])
    idx_all, all_frames = sample_frames(path, 50)
    assert idx_all.tolist() == list(range(12)) and all_frames.shape == (12, 72, 96, 3)
