"""Render jobs: one clip per (scene, genome, render settings), on a local process pool or a Dask cluster.

A `ClipJob` is a small frozen value (paths, the scene digest, the genome as canonical JSON, the render
settings, the expected frame count); `run_job` turns it into a verified MP4 and is a pure function of
(scene, genome, settings), so running a job twice, anywhere, gives the same file, and a clip that is
already there and verifies is not rendered again.

Executors (`render_jobs`):
- default: a `concurrent.futures.ProcessPoolExecutor` with the "spawn" context (a GL context does not
  survive fork). Each worker process keeps one GL context (gazeiga.render caches it) and gets
  `LP_NUM_THREADS` = cores // workers (llvmpipe's raster threads; an explicit environment value wins)
  and `PYOPENGL_PLATFORM` from its pool initializer, before anything imports OpenGL.
  A worker that dies (SIGKILL, OOM, a driver crash) breaks the whole pool: the pool is recreated and
  the jobs that were in flight are run again one at a time, so a crash is charged to the job that
  caused it, not to the ones that happened to run beside it.
- `dask="tcp://host:8786"` (or env GAZEIGA_DASK): a `distributed.Client`; one task per clip, keyed by the
  clip's name so identical jobs from several clients share one task on the scheduler. The scheduler
  retries failures (`retries`) and reschedules the task of a worker that died. Workers are started by
  the operator on machines that see the run directory at the same path, one task each:
      LP_NUM_THREADS=<cores per worker> dask worker tcp://host:8786 --nthreads 1 --nworkers <N>
  with a dask config file (e.g. ~/.config/dask/gazeiga.yaml) holding
  `distributed: {nanny: {pre-spawn-environ: {MALLOC_TRIM_THRESHOLD_: null}}}`: the nanny's default
  MALLOC_TRIM_THRESHOLD_=65536 turns off glibc's dynamic mmap threshold, so every frame buffer is
  mapped and faulted in afresh (measured: 17x the page faults, ~10% slower clips).

Whatever ran it, a clip is decoded and checked (frame count, size) on this side before it counts as
done. `pending_commands` prints the same jobs as `gazeiga render-clip` command lines for other farm
managers (OpenCue, Deadline, a SLURM array, a shell loop).

This module imports neither pyrender nor dask at import time.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
import shlex
import socket
import time
from collections import deque
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Sequence

from gazeiga import video
from gazeiga.errors import FarmError, GenomeError, VideoError
from gazeiga.fsio import atomic_write_text
from gazeiga.gaze import animate
from gazeiga.genome import Genome, GenomeSpace, genome_from_dict
from gazeiga.scene import Scene, load_scene

if TYPE_CHECKING:
    from gazeiga.render import RenderSettings

DASK_ENV = "GAZEIGA_DASK"          # scheduler address used when neither workers nor dask is given
CLI_NAME = "gazeiga"               # program name in `job_command` lines
DASK_CONNECT_TIMEOUT_S = 30
DASK_WORKER_WAIT_S = 120           # how long to wait for a first worker before giving up
VERIFY_GRACE_S = 5.0               # a shared file system may show a worker's new file a little late
MAX_ERROR_CHARS = 300              # of a worker's error message, per failed job


# ---------------------------------------------------------------------------------------------- jobs

@dataclass(frozen=True)
class ClipJob:
    """Everything a worker needs to render one clip; small and picklable.

    scene_path : the scene TOML (absolute when made by `create`: workers may run elsewhere).
    scene_digest : sha256 of the scene file when the run was created; the worker checks it.
    genome_json : the genome as canonical JSON text (sorted keys, no spaces).
    settings : gazeiga.render.RenderSettings.
    out_path : where the clip goes, `<clips>/<clip_name(...)>`.
    n_frames : frames the finished clip must decode to.
    """

    scene_path: str
    scene_digest: str
    genome_json: str
    settings: RenderSettings
    out_path: str
    n_frames: int

    @classmethod
    def create(cls, scene: Scene, genome: Genome, settings: RenderSettings,
               clips_dir: str | Path) -> "ClipJob":
        """The job that renders `genome` in `scene` to `clips_dir/clip_name(scene, genome, settings)`."""
        return cls(scene_path=os.path.abspath(scene.source), scene_digest=scene.digest,
                   genome_json=genome.canonical_json(), settings=settings,
                   out_path=str(Path(clips_dir) / clip_name(scene, genome, settings)),
                   n_frames=scene.n_frames(settings.fps))

    @property
    def name(self) -> str:
        """The clip's file name, `<content-hash>.mp4`."""
        return Path(self.out_path).name

    def run(self) -> str:
        """What an executor calls: `run_job(self)` (a hook tests override to crash a worker)."""
        return run_job(self)


@dataclass(frozen=True)
class JobOutcome:
    """One finished clip. rendered=False: it was already there and verified, nothing ran.
    attempts: submissions by this client (the Dask scheduler's own retries are not counted);
    seconds: wall time of the successful run on its worker; worker: "host:pid"."""

    job: ClipJob
    path: str
    rendered: bool
    attempts: int = 0
    seconds: float = 0.0
    worker: str = ""


def clip_name(scene: Scene, genome: Genome, settings: RenderSettings) -> str:
    """`<content-hash>.mp4`: one file per distinct genome, scene file and render setting."""
    return f"{genome.content_hash(scene.digest, settings.key())}.mp4"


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


def run_job(job: ClipJob) -> str:
    """Render `job` to job.out_path (atomically), verify it, and return the path; idempotent.

    Raises FarmError if the scene file changed since the job was made, GenomeError for a genome the
    scene does not accept, RenderError/VideoError if rendering or the written file fails.
    """
    if is_finished(job):
        return job.out_path
    scene = load_scene(job.scene_path)
    if scene.digest != job.scene_digest:
        raise FarmError(f"{job.scene_path}: scene file changed since the run was created (sha256 "
                        f"{scene.digest[:12]}, the run has {job.scene_digest[:12]}); put the original "
                        "back or start a new run")
    try:
        data = json.loads(job.genome_json)
    except json.JSONDecodeError as e:
        raise GenomeError(f"{job.name}: the job's genome is not JSON ({e.msg}); make jobs with "
                          "ClipJob.create") from None
    genome = genome_from_dict(data, GenomeSpace.from_scene(scene), where=f"genome of {job.name}")
    from gazeiga import render  # GL only in processes that render

    motion = animate(scene, genome, job.settings.fps).motion
    # write_clip decodes the temp file and checks frame count and size before renaming it into place,
    # so a second decode here would only repeat that check (the client still verifies on its side).
    render.render_clip(scene, motion, job.settings, Path(job.out_path))
    return job.out_path


class JobFailed(Exception):
    """A job's error as raised on its worker, flattened to one line that names the worker."""


def _worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _execute(job: ClipJob) -> tuple[str, float, str]:
    """Worker side of every executor: (path, seconds, worker id); errors become one-line JobFailed."""
    start = time.perf_counter()
    try:
        path = job.run()
    except Exception as e:  # noqa: BLE001 - any error is reported as this job's failure
        raise JobFailed(f"{_one_line(e)} [on {_worker_id()}]") from None
    return path, time.perf_counter() - start, _worker_id()


def _one_line(e: BaseException) -> str:
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    text = lines[0] if lines else ""
    if not isinstance(e, JobFailed):
        text = f"{type(e).__name__}: {text}" if text else type(e).__name__
    return text if len(text) <= MAX_ERROR_CHARS else text[:MAX_ERROR_CHARS - 3] + "..."


# ------------------------------------------------------------------------------------ shell commands

def genome_path(job: ClipJob, folder: str | Path | None = None) -> Path:
    """Where `write_job_genome` puts the job's genome: `<folder>/<hash>.genome.json` (default: the
    clip's folder)."""
    out = Path(job.out_path)
    return (out.parent if folder is None else Path(folder)) / f"{out.stem}.genome.json"


def write_job_genome(job: ClipJob, folder: str | Path | None = None) -> Path:
    """Write the job's genome as a genome JSON file (DESIGN section 4), atomically; return its path."""
    path = genome_path(job, folder)
    atomic_write_text(path, json.dumps(json.loads(job.genome_json), indent=1) + "\n")
    return path


def job_command(job: ClipJob, folder: str | Path | None = None) -> str:
    """The shell-quoted `gazeiga render-clip ...` line that renders the same clip as `run_job(job)`.
    The genome file it names must exist: see `write_job_genome` and `pending_commands`."""
    s = job.settings
    expressible = type(s)(width=s.width, height=s.height, fps=int(s.fps), inset=s.inset, gl=s.gl)
    if expressible != s or expressible.key() != s.key():
        raise FarmError(f"{job.name}: render settings {s.key()} cannot be given to render-clip "
                        "(--fps takes whole numbers); render it with render_jobs instead")
    args = [CLI_NAME, "render-clip", "--scene", job.scene_path, "--genome", str(genome_path(job, folder)),
            "-o", job.out_path, "--size", f"{s.width}x{s.height}", "--fps", str(int(s.fps))]
    if not s.inset:
        args.append("--no-inset")
    return shlex.join([*args, "--gl", s.gl])


def pending_commands(jobs: Iterable[ClipJob], folder: str | Path | None = None) -> list[str]:
    """One `job_command` line per distinct job whose clip is missing or does not verify, after writing
    each one's genome file. Finished clips get no line, so the list can be re-run until it is empty."""
    unique = _unique(jobs)
    lines = []
    for job, done in zip(unique, _finished_flags(unique)):
        if not done:
            write_job_genome(job, folder)
            lines.append(job_command(job, folder))
    return lines


# --------------------------------------------------------------------------------------- render_jobs

def render_jobs(jobs: Iterable[ClipJob], *, workers: int | None = None, dask=None, retries: int = 2,
                progress: Callable[[int, int], None] | None = None) -> list[JobOutcome]:
    """Render every clip that is missing; return one JobOutcome per input job, in input order.

    Jobs with the same out_path are one job (their outcomes are the same object); clips that already
    verify are skipped. workers: local process pool size (default: the CPU count). dask: a scheduler
    address "tcp://host:8786" or a distributed.Client; default env GAZEIGA_DASK unless workers is given.
    A job is tried at most 1 + retries times; then FarmError lists each failed job with its worker's
    error on one line (the clips that did finish stay finished). progress(done, total) is called as
    clips settle, first with the count already there.
    """
    jobs = list(jobs)
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise FarmError(f"retries must be a whole number >= 0, got {retries!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise FarmError(f"workers must be a whole number >= 1, got {workers!r}")
    unique = _unique(jobs)
    ledger = _Ledger(len(unique), retries, progress)
    for job, done in zip(unique, _finished_flags(unique)):
        if done:
            ledger.outcomes[job.out_path] = JobOutcome(job, job.out_path, rendered=False)
    ledger.report()
    todo = [j for j in unique if j.out_path not in ledger.outcomes]
    if dask is None and workers is None:
        dask = os.environ.get(DASK_ENV) or None
    if todo and dask is not None:
        _run_dask(todo, dask, ledger)
    elif todo:
        _run_pool(todo, min(workers or cpu_count(), len(todo)), ledger)
    if ledger.failures:
        raise FarmError(ledger.failure_message())
    return [ledger.outcomes[j.out_path] for j in jobs]


def cpu_count() -> int:
    """Cores this process may use (the affinity mask, so a container's limit counts)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def worker_env(jobs: Sequence[ClipJob], workers: int) -> dict:
    """Environment for local pool workers: the jobs' GL backend, and llvmpipe threads per worker."""
    backends = sorted({j.settings.gl for j in jobs})
    if len(backends) > 1:
        raise FarmError(f"jobs use several GL backends ({', '.join(backends)}); a process can only use "
                        "one: render each backend's jobs in a separate call")
    threads = os.environ.get("LP_NUM_THREADS") or str(max(1, cpu_count() // workers))
    return {"PYOPENGL_PLATFORM": backends[0], "LP_NUM_THREADS": threads}


def _unique(jobs: Iterable[ClipJob]) -> list[ClipJob]:
    seen: dict[str, ClipJob] = {}
    for job in jobs:
        other = seen.setdefault(job.out_path, job)
        if other != job:
            raise FarmError(f"{job.out_path}: two different jobs write this clip; make jobs with "
                            "ClipJob.create so the name is the content hash")
    return list(seen.values())


def _finished_flags(jobs: Sequence[ClipJob]) -> list[bool]:
    """is_finished for each job; decoding runs in ffmpeg subprocesses, so threads overlap it."""
    if len(jobs) <= 1:
        return [is_finished(j) for j in jobs]
    with cf.ThreadPoolExecutor(max_workers=min(len(jobs), max(2, cpu_count()))) as pool:
        return list(pool.map(is_finished, jobs))


class _Ledger:
    """Outcomes, failures and attempt counts of one render_jobs call, and the progress callback."""

    def __init__(self, total: int, retries: int, progress: Callable[[int, int], None] | None):
        self.total, self.retries, self.progress = total, retries, progress
        self.outcomes: dict[str, JobOutcome] = {}
        self.failures: dict[str, str] = {}
        self.attempts: dict[str, int] = {}

    def report(self) -> None:
        if self.progress is not None:
            self.progress(len(self.outcomes) + len(self.failures), self.total)

    def submitted(self, job: ClipJob) -> None:
        self.attempts[job.out_path] = self.attempts.get(job.out_path, 0) + 1

    def succeeded(self, job: ClipJob, result: tuple[str, float, str]) -> str | None:
        """Verify the clip here; record it and return None, or return why it does not count."""
        _, seconds, worker = result
        error = _verify_here(job, worker)
        if error is None:
            self.outcomes[job.out_path] = JobOutcome(job, job.out_path, True, self.attempts.get(job.out_path, 1),
                                                     seconds, worker)
            self.report()
        return error

    def failed(self, job: ClipJob, error: str) -> None:
        self.failures[job.out_path] = error
        self.report()

    def failure_message(self) -> str:
        lines = [f"{out}: {error}" for out, error in self.failures.items()]
        return (f"{len(lines)} of {self.total} render jobs failed (each tried up to {self.retries + 1} "
                "times):\n  " + "\n  ".join(lines))


def _verify_here(job: ClipJob, worker: str) -> str | None:
    """None if the worker's clip verifies on this machine (allowing a shared file system a moment)."""
    deadline = time.monotonic() + VERIFY_GRACE_S
    while True:
        try:
            verify_job(job)
            return None
        except VideoError as e:
            if Path(job.out_path).exists() or time.monotonic() > deadline:
                return (f"{worker} reported it done, but here: {_one_line(e)} (is the run directory "
                        "shared at the same path?)")
        time.sleep(0.2)


# ------------------------------------------------------------------------------- local process pool

def _init_worker(env: dict) -> None:
    """Pool initializer: runs in each new worker before any job (and so before OpenGL is imported)."""
    os.environ.update(env)


def _new_pool(workers: int, env: dict) -> cf.ProcessPoolExecutor:
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_init_worker, initargs=(env,))


def _run_pool(todo: list[ClipJob], workers: int, ledger: _Ledger) -> None:
    """Run jobs on a process pool, at most workers + 1 in flight (one queued, so no worker waits).

    A dead worker breaks the pool: it is recreated; if only one job was in flight it caused the crash
    and is charged an attempt, otherwise the jobs in flight become suspects, run alone afterwards.
    """
    queue, suspects = deque(todo), deque()
    running: dict[cf.Future, ClipJob] = {}
    env, pool = worker_env(todo, workers), None
    try:
        while queue or suspects or running:
            pool = pool or _new_pool(workers, env)
            if suspects and not running:
                job = suspects.popleft()
                running[_submit(pool, job, ledger)] = job
            while not suspects and queue and len(running) <= workers:
                job = queue.popleft()
                running[_submit(pool, job, ledger)] = job
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            if any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                cf.wait(running)  # a broken pool fails every future it still holds
                done = set(running)
            lost = []
            for future in done:
                job = running.pop(future)
                error = future.exception()
                if isinstance(error, BrokenProcessPool):
                    lost.append(job)
                elif error is not None:
                    _retry_or_fail(job, _one_line(error), queue, ledger)
                else:
                    why = ledger.succeeded(job, future.result())
                    if why is not None:
                        _retry_or_fail(job, why, queue, ledger)
            if lost:
                pool.shutdown(wait=False, cancel_futures=True)
                pool = None
                if len(lost) == 1:
                    _retry_or_fail(lost[0], "its worker process died (killed, out of memory or crashed)",
                                   queue, ledger)
                else:
                    suspects.extend(lost)
    finally:
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)


def _submit(pool: cf.ProcessPoolExecutor, job: ClipJob, ledger: _Ledger) -> cf.Future:
    ledger.submitted(job)
    return pool.submit(_execute, job)


def _retry_or_fail(job: ClipJob, error: str, queue: deque, ledger: _Ledger) -> None:
    if ledger.attempts[job.out_path] <= ledger.retries:
        queue.append(job)
    else:
        ledger.failed(job, error)


# ------------------------------------------------------------------------------------------ dask

def dask_key(job: ClipJob) -> str:
    """The task key of a job: the same clip gets the same key, so the scheduler runs it once."""
    return f"gazeiga-clip-{Path(job.out_path).stem}"


def _run_dask(todo: list[ClipJob], address, ledger: _Ledger) -> None:
    """One task per job on a Dask scheduler; the scheduler retries and reschedules (see module doc)."""
    try:
        import distributed
    except ImportError:
        raise FarmError("--dask needs dask.distributed: pip install 'gazeiga[farm]'") from None
    own = not isinstance(address, distributed.Client)
    client = _connect(distributed, address) if own else address
    try:
        try:
            client.wait_for_workers(1, timeout=DASK_WORKER_WAIT_S)
        except (TimeoutError, OSError):
            raise FarmError(f"no Dask workers joined {client.scheduler.address} within {DASK_WORKER_WAIT_S} s; "
                            f"start some: dask worker {client.scheduler.address} --nthreads 1") from None
        futures = {}
        for job in todo:
            ledger.submitted(job)
            futures[client.submit(_execute, job, key=dask_key(job), pure=False, retries=ledger.retries)] = job
        for future in distributed.as_completed(futures, loop=client.loop):
            job = futures[future]
            if future.status == "finished":
                why = ledger.succeeded(job, future.result())
                if why is not None:
                    ledger.failed(job, why)
            else:
                ledger.failed(job, _dask_error(future))
    finally:
        if own:
            client.close()


def _connect(distributed, address: str):
    try:
        return distributed.Client(address, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as e:
        raise FarmError(f"cannot reach the Dask scheduler at {address} ({_one_line(e)}); start it with "
                        "`dask scheduler` or check the address") from None


def _dask_error(future) -> str:
    """One line for a task that did not finish: the worker's error, or why the scheduler gave up."""
    if future.status != "error":
        return f"the Dask scheduler dropped the task ({future.status})"
    error = future.exception()
    if type(error).__name__ == "KilledWorker":
        tries = getattr(error, "allowed_failures", 0) + 1
        last = getattr(getattr(error, "last_worker", None), "address", "?")
        return f"every Dask worker that ran it died ({tries} tries, the last on {last}); see the worker logs"
    return _one_line(error)
