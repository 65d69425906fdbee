"""Render jobs: one clip per (scene, genome, render settings), a pure function of the three.

A `ClipJob` is a small frozen value (paths, the scene digest, the genome as canonical JSON, the render
settings, the expected frame count); `run_job` turns it into a verified MP4. Running a job twice,
anywhere, gives the same file, and a clip that is already there and verifies is not rendered again.
Importing it loads neither GL nor dask: GL is loaded only in a process that actually renders.
"""

from __future__ import annotations

import json
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from gazeiga.anim.gaze import animate
from gazeiga.anim.genome import Genome
from gazeiga.anim.placed import PlacedScene, place
from gazeiga.errors import FarmError, GenomeError, VideoError
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.scene_toml import load_scene
from gazeiga.fsio import claim
from gazeiga.ga.space import GenomeSpace
from gazeiga.render import video
from gazeiga.render.settings import RenderSettings

MAX_ERROR_CHARS = 300              # of a worker's error message, per failed job


@dataclass(frozen=True)
class ClipJob:
    """Everything a worker needs to render one clip; small and picklable.

    scene_path : the scene TOML (absolute when made by `create`: workers may run elsewhere).
    scene_digest : sha256 of the scene file when the run was created; the worker checks it.
    genome_json : the genome as canonical JSON text (sorted keys, no spaces).
    settings : the render settings.
    out_path : where the clip goes (absolute when made by `create`).
    n_frames : frames the finished clip must decode to.
    """

    scene_path: str
    scene_digest: str
    genome_json: str
    settings: RenderSettings
    out_path: str
    n_frames: int

    @classmethod
    def create(cls, scene: PlacedScene, genome: Genome, settings: RenderSettings, out_path: str | Path) -> "ClipJob":
        """The job that renders `genome` in `scene` with `settings` to `out_path`."""
        return cls(scene_path=os.path.abspath(scene.source), scene_digest=scene.digest,
                   genome_json=genome.canonical_json(), settings=settings, out_path=os.path.abspath(out_path),
                   n_frames=scene.n_frames(settings.fps))

    @property
    def name(self) -> str:
        """The clip's file name."""
        return Path(self.out_path).name


@dataclass(frozen=True)
class JobOutcome:
    """One finished clip. rendered=False: it was already there and verified (or another process rendered
    it meanwhile), nothing was rendered for this job.
    attempts: submissions by this client (the Dask scheduler's own retries are not counted);
    seconds: wall time of the successful run on its worker; worker: "host:pid"."""

    job: ClipJob
    path: str
    rendered: bool
    attempts: int = 0
    seconds: float = 0.0
    worker: str = ""


def verify_job(job: ClipJob) -> video.VideoInfo:
    """Raise VideoError unless job.out_path decodes to job.n_frames frames of the job's size."""
    return video.verify_clip(job.out_path, job.n_frames, job.settings.width, job.settings.height)


def is_finished(job: ClipJob) -> bool:
    """True if the clip exists and verifies (a partial or corrupt file under the final name does not)."""
    try:
        verify_job(job)
    except VideoError:
        return False
    return True


def run_job(job: ClipJob) -> bool:
    """Render `job` to job.out_path (atomically) and verify it; idempotent. True if it rendered, False if
    the clip was there already. Another process rendering the same clip holds its claim
    (`gazeiga.fsio.claim`): this one waits and finds it done, so a clip is rendered once even by two
    `render`s at a time; a claimant that dies lets go of its claim.

    Raises FarmError if the scene file changed since the job was made, GenomeError for a genome the
    scene does not accept, RenderError/VideoError if rendering or the written file fails.
    """
    if is_finished(job):
        return False
    with claim(job.out_path):
        if is_finished(job):
            return False
        _render(job)
    return True


def _render(job: ClipJob) -> None:
    scene = load_scene(job.scene_path)
    if scene.digest != job.scene_digest:
        raise FarmError(f"{job.scene_path}: scene file changed since the run was created (sha256 "
                        f"{scene.digest[:12]}, the run has {job.scene_digest[:12]}); put the original "
                        "back or start a new run")
    scene = place(scene)
    try:
        data = json.loads(job.genome_json)
    except json.JSONDecodeError as e:
        raise GenomeError(f"{job.name}: the job's genome is not JSON ({e.msg}); make jobs with "
                          "ClipJob.create") from None
    genome = genome_from_dict(data, GenomeSpace.from_scene(scene), where=f"genome of {job.name}")
    from gazeiga.render import clip  # meshes (trimesh) and GL only in processes that render

    result = animate(scene, genome, job.settings.fps)
    # write_clip decodes the temp file and checks frame count and size before renaming it into place,
    # so a second decode here would only repeat that check (the client still verifies on its side).
    clip.render_clip(scene, result.motion, job.settings, Path(job.out_path), gaze=result)


class JobFailed(Exception):
    """A job's error as raised on its worker, flattened to one line that names the worker."""


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def execute(job: ClipJob) -> tuple[str, float, str, bool]:
    """Worker side of every executor: (path, seconds, worker id, rendered here); errors become one-line
    JobFailed."""
    start = time.perf_counter()
    try:
        rendered = run_job(job)
    except Exception as e:  # noqa: BLE001 - any error is reported as this job's failure
        raise JobFailed(f"{one_line(e)} [on {worker_id()}]") from None
    return job.out_path, time.perf_counter() - start, worker_id(), rendered


def one_line(e: BaseException) -> str:
    """An error as one line of at most MAX_ERROR_CHARS, with its type unless it is a JobFailed."""
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    text = lines[0] if lines else ""
    if not isinstance(e, JobFailed):
        text = f"{type(e).__name__}: {text}" if text else type(e).__name__
    return text if len(text) <= MAX_ERROR_CHARS else text[:MAX_ERROR_CHARS - 3] + "..."
