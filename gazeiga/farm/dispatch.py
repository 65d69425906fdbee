"""`render_jobs`: render every missing clip of a list of jobs on a `Farm` (the local process pool or a
Dask cluster), and check each result here before it counts."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

from gazeiga.errors import FarmError, FileError
from gazeiga.farm.cluster import run_dask
from gazeiga.farm.jobs import ClipJob, JobOutcome, is_finished
from gazeiga.farm.ledger import Ledger
from gazeiga.farm.pool import cpu_count, run_pool
from gazeiga.fsio import DISK_FULL, disk_full
from gazeiga.values import is_whole

DASK_ENV = "GAZEIGA_DASK"          # scheduler address used when neither workers nor dask is given


@dataclass(frozen=True)
class Farm:
    """Where clips render and who hears of it, handed down whole from a front end to `render_jobs`.
    workers: local process pool size (default: the CPU count). dask: a scheduler address
    "tcp://host:8786" or a distributed.Client; default env GAZEIGA_DASK unless workers is given.
    progress(done, total): called as clips settle, first with the count already there."""

    workers: int | None = None
    dask: object = None
    progress: Callable[[int, int], None] | None = None

    def __post_init__(self) -> None:
        if self.workers is not None and not is_whole(self.workers, minimum=1):
            raise FarmError(f"workers must be a whole number >= 1, got {self.workers!r}")

    def reporting(self, progress: Callable[[int, int], None] | None) -> "Farm":
        """The same farm reporting to `progress` instead."""
        return dataclasses.replace(self, progress=progress)


def render_jobs(jobs: Iterable[ClipJob], farm: Farm = Farm(), *, retries: int = 2) -> list[JobOutcome]:
    """Render every clip that is missing on `farm`; return one JobOutcome per input job, in input order.

    Jobs with the same out_path are one job (their outcomes are the same object); clips that already
    verify are skipped. A job is tried at most 1 + retries times; then FarmError lists each failed job
    with its worker's error on one line (the clips that did finish stay finished).
    """
    jobs = list(jobs)
    if not is_whole(retries, minimum=0):
        raise FarmError(f"retries must be a whole number >= 0, got {retries!r}")
    unique = unique_jobs(jobs)
    ledger = Ledger(len(unique), retries, farm.progress)
    for job, done in zip(unique, finished_flags(unique)):
        if done:
            ledger.outcomes[job.out_path] = JobOutcome(job, job.out_path, rendered=False)
    ledger.report()
    todo = [j for j in unique if j.out_path not in ledger.outcomes]
    dask = farm.dask if farm.dask is not None or farm.workers is not None else os.environ.get(DASK_ENV) or None
    if todo and dask is not None:
        run_dask(todo, dask, ledger)
    elif todo:
        run_pool(todo, min(farm.workers or cpu_count(), len(todo)), ledger)
    if ledger.failures:
        full = next((f for f in sorted({Path(j.out_path).parent for j in todo}) if disk_full(f)), None)
        if full is not None:  # one line that says what to do, not the same error once per job
            raise FileError(f"{full}: {DISK_FULL}")
        raise FarmError(*ledger.failure_message())
    return [ledger.outcomes[j.out_path] for j in jobs]


def unique_jobs(jobs: Iterable[ClipJob]) -> list[ClipJob]:
    seen: dict[str, ClipJob] = {}
    for job in jobs:
        other = seen.setdefault(job.out_path, job)
        if other != job:
            raise FarmError(f"{job.out_path}: two different jobs write this clip; make jobs with "
                            "ClipJob.create so the name is the content hash")
    return list(seen.values())


def finished_flags(jobs: Sequence[ClipJob]) -> list[bool]:
    """is_finished for each job; decoding runs in ffmpeg subprocesses, so threads overlap it."""
    if len(jobs) <= 1:
        return [is_finished(j) for j in jobs]
    with cf.ThreadPoolExecutor(max_workers=min(len(jobs), max(2, cpu_count()))) as pool:
        return list(pool.map(is_finished, jobs))
