"""MP4 clips: write, read and verify.

The only module that writes or reads video. Encoding is H.264 (libx264 High, yuv420p, ``+faststart``)
through imageio-ffmpeg's bundled ffmpeg: frames from Python through imageio (`write_clip`), or made by
ffmpeg itself from other videos and a still with a filter graph (`write_filtered`), no frame passing
through Python. Frames are ``(H, W, 3) uint8`` RGB arrays; sizes are given as ``(width, height)``.

Every write goes through `gazeiga.fsio.atomic_output`: a file under its final name is complete and
decodes to exactly the frames that were written. A leftover ``.partial-`` file (a killed process)
may still be a playable MP4 with fewer frames: never trust one, `verify_clip` rejects it.
"""

from __future__ import annotations

import contextlib
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator, Sequence

import imageio.v2 as imageio
import imageio_ffmpeg
import numpy as np

from gazeiga.errors import VideoError
from gazeiga.fsio import atomic_output

X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower",
                "veryslow", "placebo")
# imageio pads (resizes!) any side that is not a multiple of macro_block_size, 16 by default.
# yuv420p needs even sides and odd sizes are rejected, so 2 never resizes anything.
MACRO_BLOCK = 2


@dataclass(frozen=True)
class VideoInfo:
    """What a clip decodes to: frame count (counted, not read from metadata), size in px, fps."""

    n_frames: int
    width: int
    height: int
    fps: float

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps if self.fps else 0.0


# ---------------------------------------------------------------------------------------------- write

def write_clip(path: Path | str, frames: Iterable[np.ndarray], fps: float, *,
               size: tuple[int, int] | None = None, expected_frames: int | None = None,
               preset: str = "veryfast", crf: int = 20, verify: bool = True) -> Path:
    """Encode `frames` (each (H, W, 3) uint8, all the same shape) as H.264 MP4 at `path`, atomically.

    size : (width, height) the frames must have (optional; checked before encoding starts).
    expected_frames : if given, any other count is an error and nothing is left behind.
    verify : decode the finished temp file and check count and size before it takes the final name
        (imageio ignores ffmpeg's exit status, so this is what guarantees a complete file).
    """
    path = Path(path)
    _check_encode_args(path, fps, size, preset, crf)
    with atomic_output(path) as tmp:
        n, (h, w, _) = _encode(tmp, path, frames, fps, size, preset, crf)
        if expected_frames is not None and n != expected_frames:
            raise VideoError(f"{path}: got {n} frames, expected {expected_frames}; nothing was written")
        if verify:
            _check_info(path, _probe(tmp, path), n, w, h)
    return path


def _check_encode_args(path: Path, fps: float, size: tuple[int, int] | None, preset: str,
                       crf: int) -> None:
    if not fps > 0:
        raise VideoError(f"{path}: fps must be > 0, got {fps}")
    if preset not in X264_PRESETS:
        raise VideoError(f"{path}: unknown x264 preset {preset!r}; use one of {', '.join(X264_PRESETS)}")
    if not 0 <= crf <= 51:
        raise VideoError(f"{path}: crf must be in 0..51, got {crf}")
    if size is not None:
        _check_even(path, *size)


def _check_even(path: Path, width: int, height: int) -> None:
    if width < 2 or height < 2 or width % 2 or height % 2:
        raise VideoError(f"{path}: size {width}x{height} has an odd side; H.264 yuv420p needs even "
                         f"width and height (e.g. {width + width % 2}x{height + height % 2})")


def _encode(tmp: Path, path: Path, frames: Iterable[np.ndarray], fps: float,
            size: tuple[int, int] | None, preset: str, crf: int) -> tuple[int, tuple[int, int, int]]:
    """Stream frames into ffmpeg at `tmp`; return (frame count, frame shape (H, W, 3))."""
    shape = None if size is None else (size[1], size[0], 3)
    writer, n = None, 0
    try:
        for frame in frames:
            frame = _check_frame(path, frame, shape, n)
            if writer is None:
                shape = frame.shape
                _check_even(path, shape[1], shape[0])
                writer = _open_writer(tmp, fps, preset, crf)
            try:
                writer.append_data(frame)
            except OSError as err:
                raise VideoError(f"{path}: ffmpeg stopped after {n} frames ({_first_line(err)}); "
                                 "see its message above") from err
            n += 1
    finally:
        if writer is not None:
            writer.close()
    if writer is None:
        raise VideoError(f"{path}: no frames to write; the renderer produced nothing")
    return n, shape


def _x264_args(preset: str, crf: int) -> list[str]:
    # One x264 thread: the bytes of a clip then do not depend on the core count of the node that
    # encoded it, and with one render worker per core nothing is oversubscribed (README, measured).
    return ["-preset", preset, "-crf", str(crf), "-movflags", "+faststart", "-threads", "1"]


def _open_writer(tmp: Path, fps: float, preset: str, crf: int):
    return imageio.get_writer(
        tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
        quality=None, macro_block_size=MACRO_BLOCK, ffmpeg_log_level="error",
        output_params=_x264_args(preset, crf))


def _check_frame(path: Path, frame: np.ndarray, shape: tuple | None, index: int) -> np.ndarray:
    a = np.asarray(frame)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise VideoError(f"{path}: frame {index} is {a.dtype} {a.shape}; frames must be (H, W, 3) uint8")
    if shape is not None and a.shape != tuple(shape):
        raise VideoError(f"{path}: frame {index} is {a.shape[1]}x{a.shape[0]}, the clip is "
                         f"{shape[1]}x{shape[0]}; every frame must have the same size")
    return a


# ------------------------------------------------------------------------------------- filter graph

@dataclass(frozen=True)
class FilterReport:
    """What one `write_filtered` run of ffmpeg did, read from its own report, for the caller to check
    against what it expected. Per video input, in order: its size (width, height) and the frames
    decoded from it (None where the report does not say); the frames encoded; ffmpeg's error line if
    it failed, else ""."""

    sizes: tuple
    decoded: tuple
    encoded: int
    error: str = ""


def write_filtered(path: Path | str, videos: Sequence[Path | str], graph: str, fps: float, *,
                   still: np.ndarray | None = None, check: Callable[[FilterReport], None] | None = None,
                   preset: str = "veryfast", crf: int = 20) -> FilterReport:
    """Encode the output `[out]` of an ffmpeg filter graph over `videos` (inputs 0..k-1) and `still`
    ((H, W, 3) uint8, one frame, input k) as H.264 MP4 at `path`, atomically, in one ffmpeg process.

    check(report) runs before the file takes its final name; raising there leaves nothing behind.
    The file is kept only if ffmpeg succeeded and its report is complete (VideoError otherwise).
    """
    path = Path(path)
    _check_encode_args(path, fps, None, preset, crf)
    for video in videos:
        if not Path(video).is_file():
            raise VideoError(f"{video}: no such video file; render it first")
    with atomic_output(path) as tmp:
        done = subprocess.run(_filter_command(tmp, videos, graph, fps, still, preset, crf),
                              input=b"" if still is None else np.ascontiguousarray(still).tobytes(),
                              capture_output=True)
        report = _filter_report(done.stderr.decode(errors="replace"), len(videos), done.returncode)
        if check is not None:
            check(report)
        if report.error:
            raise VideoError(f"{path}: ffmpeg failed ({report.error}); nothing was written")
        if report.encoded < 1 or None in report.decoded or None in report.sizes:
            raise VideoError(f"{path}: ffmpeg's report says {report.encoded} frames were written and does "
                             f"not list every input; use imageio-ffmpeg's bundled ffmpeg (unset IMAGEIO_FFMPEG_EXE)")
    return report


def _filter_command(tmp: Path, videos: Sequence, graph: str, fps: float, still: np.ndarray | None,
                    preset: str, crf: int) -> list[str]:
    rate = repr(float(fps))
    inputs = [arg for video in videos for arg in ("-i", str(video))]
    if still is not None:
        h, w = still.shape[:2]
        inputs += ["-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-framerate", rate, "-i", "pipe:0"]
    # -v verbose: the per-input "frames decoded" and per-output "frames encoded" lines are the report.
    return [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostats", "-v", "verbose", "-y", *inputs,
            "-filter_complex", graph, "-map", "[out]", "-an", "-r", rate, "-c:v", "libx264",
            "-pix_fmt", "yuv420p", *_x264_args(preset, crf), "-f", "mp4", str(tmp)]


_INPUT_SIZE = re.compile(r"^\s*Stream #(\d+):\d+\S*: Video: .*?, (\d+)x(\d+)\b", re.M)
_DECODED = re.compile(r"Input stream #(\d+):\d+ \(video\): \d+ packets read \(\d+ bytes\); (\d+) frames decoded")
_ENCODED = re.compile(r"Output stream #0:\d+ \(video\): (\d+) frames encoded")


def _filter_report(log: str, n_videos: int, returncode: int) -> FilterReport:
    head = log.split("Stream mapping:", 1)[0]          # the inputs' stream lines come before the mapping
    sizes = {int(k): (int(w), int(h)) for k, w, h in _INPUT_SIZE.findall(head)}
    decoded = {int(k): int(n) for k, n in _DECODED.findall(log)}
    encoded = _ENCODED.findall(log)
    errors = [ln.strip() for ln in log.splitlines() if re.search(r"error|invalid|failed|cannot|no such", ln, re.I)
              and "0 decode errors" not in ln]
    return FilterReport(sizes=tuple(sizes.get(k) for k in range(n_videos)),
                        decoded=tuple(decoded.get(k) for k in range(n_videos)),
                        encoded=int(encoded[-1]) if encoded else 0,
                        error=(errors[-1][:160] if errors else f"exit status {returncode}") if returncode else "")


# ----------------------------------------------------------------------------------------------- read

def iter_frames(path: Path | str) -> Iterator[np.ndarray]:
    """Decode `path` frame by frame: each (H, W, 3) uint8 RGB (a read-only view; copy to modify)."""
    with _open_clip(path) as (_, frames):
        yield from frames


def read_frames(path: Path | str) -> np.ndarray:
    """Decode the whole clip: (N, H, W, 3) uint8."""
    with _open_clip(path) as (meta, frames):
        out = list(frames)
        w, h = meta["size"]
    return np.stack(out) if out else np.empty((0, h, w, 3), np.uint8)


def probe(path: Path | str) -> VideoInfo:
    """Decode the whole clip and count its frames (container metadata is not trusted)."""
    return _probe(Path(path), Path(path))


def verify_clip(path: Path | str, n_frames: int, width: int, height: int) -> VideoInfo:
    """Raise VideoError unless `path` exists, decodes fully and has exactly this count and size."""
    path = Path(path)
    info = _probe(path, path)
    _check_info(path, info, n_frames, width, height)
    return info


def sample_frames(path: Path | str, k: int) -> tuple[np.ndarray, np.ndarray]:
    """k evenly spaced frames, first and last included: (indices (k,) int, frames (k, H, W, 3) uint8).

    Fewer than k if the clip is shorter. Two decoding passes; only the picked frames are kept.
    """
    if k < 1:
        raise VideoError(f"{path}: cannot sample {k} frames; ask for at least 1")
    info = probe(path)
    idx = np.unique(np.linspace(0, info.n_frames - 1, min(k, info.n_frames)).round().astype(int))
    wanted = set(idx.tolist())
    picked = [f.copy() for i, f in enumerate(iter_frames(path)) if i in wanted]
    if len(picked) != len(idx):
        raise VideoError(f"{path}: changed while being read; render it again")
    return idx, np.stack(picked)


def _probe(path: Path, name: Path) -> VideoInfo:
    with _open_clip(path, name) as (meta, frames):
        n = sum(1 for _ in frames)
    w, h = meta["size"]
    return VideoInfo(n_frames=n, width=int(w), height=int(h), fps=float(meta.get("fps") or 0.0))


def _check_info(path: Path, info: VideoInfo, n_frames: int, width: int, height: int) -> None:
    if (info.n_frames, info.width, info.height) != (n_frames, width, height):
        raise VideoError(f"{path}: decodes to {info.n_frames} frames of {info.width}x{info.height}, "
                         f"expected {n_frames} of {width}x{height}; delete it and render it again")


@contextlib.contextmanager
def _open_clip(path: Path | str, name: Path | str | None = None):
    """Yield (ffmpeg meta dict, iterator of (H, W, 3) uint8 frames); `name` is used in errors."""
    path, name = Path(path), Path(name or path)
    if not path.is_file():
        raise VideoError(f"{name}: no such video file; render it first")
    gen = imageio_ffmpeg.read_frames(str(path), pix_fmt="rgb24")
    try:
        try:
            meta = next(gen)
        except (OSError, RuntimeError, StopIteration) as err:
            raise _decode_error(name, err) from err
        yield meta, _frames(name, gen, *meta["size"])
    finally:
        gen.close()


def _frames(name: Path, gen: Iterator[bytes], width: int, height: int) -> Iterator[np.ndarray]:
    try:
        for buf in gen:
            yield np.frombuffer(buf, np.uint8).reshape(height, width, 3)
    except (OSError, RuntimeError) as err:
        raise _decode_error(name, err) from err


def _decode_error(name: Path, err: BaseException) -> VideoError:
    text = str(err)
    reason = ("no moov atom: the encoder was interrupted" if "moov atom" in text
              else _first_line(err) or type(err).__name__)
    return VideoError(f"{name}: cannot be decoded ({reason}); delete it and render it again")


def _first_line(err: BaseException) -> str:
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return lines[0][:160] if lines else ""
