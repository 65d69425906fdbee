"""The bookkeeping of one `render_jobs` call, shared by every executor: outcomes, failures, attempts,
progress, and the client-side check that a clip a worker reported done really is there."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from gazeiga.errors import VideoError
from gazeiga.farm.jobs import ClipJob, JobOutcome, one_line, verify_job

VERIFY_GRACE_S = 5.0               # a shared file system may show a worker's new file a little late


class Ledger:
    """Outcomes, failures and attempt counts of one render_jobs call, and the progress callback."""

    def __init__(self, total: int, retries: int, progress: Callable[[int, int], None] | None):
        self.total, self.retries, self.progress = total, retries, progress
        self.outcomes: dict[str, JobOutcome] = {}
        self.failures: dict[str, tuple] = {}   # out path -> the message's parts (`errors.GazeigaError`)
        self.attempts: dict[str, int] = {}

    def report(self) -> None:
        if self.progress is not None:
            self.progress(len(self.outcomes) + len(self.failures), self.total)

    def submitted(self, job: ClipJob) -> None:
        self.attempts[job.out_path] = self.attempts.get(job.out_path, 0) + 1

    def succeeded(self, job: ClipJob, result: tuple[str, float, str, bool]) -> str | None:
        """Verify the clip here; record it and return None, or return why it does not count."""
        _, seconds, worker, rendered = result
        error = verify_here(job, worker)
        if error is None:
            self.outcomes[job.out_path] = JobOutcome(job, job.out_path, rendered, self.attempts.get(job.out_path, 1),
                                                     seconds, worker)
            self.report()
        return error

    def failed(self, job: ClipJob, error: str | tuple) -> None:
        """`error`: a line, or a message's parts (text and the options it names)."""
        self.failures[job.out_path] = error if isinstance(error, tuple) else (error,)
        self.report()

    def failure_message(self) -> tuple:
        """The parts of one message listing every failed job."""
        lines = [("\n  ", f"{out}: ", *error) for out, error in self.failures.items()]
        return (f"{len(lines)} of {self.total} render jobs failed (each tried up to {self.retries + 1} times):",
                *(part for line in lines for part in line))


def verify_here(job: ClipJob, worker: str) -> str | None:
    """None if the worker's clip verifies on this machine (allowing a shared file system a moment)."""
    deadline = time.monotonic() + VERIFY_GRACE_S
    while True:
        try:
            verify_job(job)
            return None
        except VideoError as e:
            if Path(job.out_path).exists() or time.monotonic() > deadline:
                return (f"{worker} reported it done, but here: {one_line(e)} (is the run directory "
                        "shared at the same path?)")
        time.sleep(0.2)
