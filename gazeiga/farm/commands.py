"""Render jobs as shell command lines (`gazeiga render-clip ...`), for any farm manager: OpenCue,
Deadline, a SLURM array, a shell loop. Each line renders exactly the clip `run_job` would."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Iterable

from gazeiga.errors import FarmError, RenderError
from gazeiga.farm.dispatch import finished_flags, unique_jobs
from gazeiga.farm.jobs import ClipJob
from gazeiga.fsio import atomic_write_text

CLI_NAME = ("gazeiga",)            # the program in `job_command` lines unless `exe` is given


def genome_path(job: ClipJob, folder: str | Path | None = None) -> Path:
    """Where `write_job_genome` puts the job's genome: `<folder>/<hash>.genome.json` (default: the
    clip's folder)."""
    out = Path(job.out_path)
    return (out.parent if folder is None else Path(folder)) / f"{out.stem}.genome.json"


def write_job_genome(job: ClipJob, folder: str | Path | None = None) -> Path:
    """Write the job's genome as a genome JSON file, atomically; return its path."""
    path = genome_path(job, folder)
    atomic_write_text(path, json.dumps(json.loads(job.genome_json), indent=1) + "\n")
    return path


def job_command(job: ClipJob, folder: str | Path | None = None, exe: tuple = CLI_NAME) -> str:
    """The shell-quoted `gazeiga render-clip ...` line that renders the same clip as `run_job(job)`.
    The genome file it names must exist: see `write_job_genome` and `pending_commands`."""
    try:
        flags = job.settings.cli_args()
    except RenderError as e:
        raise FarmError(f"{job.name}: {e}; render it with render_jobs instead") from None
    return shlex.join([*exe, "render-clip", "--scene", job.scene_path, "--genome", str(genome_path(job, folder)),
                       "-o", job.out_path, *flags])


def pending_commands(jobs: Iterable[ClipJob], folder: str | Path | None = None, exe: tuple = CLI_NAME) -> list[str]:
    """One `job_command` line per distinct job whose clip is missing or does not verify, after writing
    each one's genome file. Finished clips get no line, so the list can be re-run until it is empty."""
    unique = unique_jobs(jobs)
    lines = []
    for job, done in zip(unique, finished_flags(unique)):
        if not done:
            write_job_genome(job, folder)
            lines.append(job_command(job, folder, exe))
    return lines
