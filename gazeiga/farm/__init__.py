"""Render farm: clip jobs, and the executors that run them (local process pool, Dask, shell lines)."""

from gazeiga.farm.commands import job_command, pending_commands
from gazeiga.farm.dispatch import Farm, render_jobs
from gazeiga.farm.jobs import ClipJob, JobOutcome, run_job

__all__ = ["ClipJob", "Farm", "JobOutcome", "job_command", "pending_commands", "render_jobs", "run_job"]
