"""Render jobs on a Dask cluster: one task per clip, keyed by the clip's name, so identical jobs from
several clients share one task on the scheduler. The scheduler retries failures and reschedules the
task of a worker that died. Workers are started by the operator on machines that see the run
directory at the same path (README: "Rendering and the render farm")."""

from __future__ import annotations

import os
import sys
import time
from collections import Counter
from pathlib import Path

from gazeiga.errors import FarmError, Option
from gazeiga.farm.jobs import ClipJob, execute, one_line
from gazeiga.farm.ledger import Ledger
from gazeiga.farm.pool import cpu_count, llvmpipe_threads

DASK_CONNECT_TIMEOUT_S = 30
DASK_WORKER_WAIT_S = 120           # how long to wait for a worker (a first one, or after all left)
POLL_S = 0.1                       # how often to look for finished tasks and workers
RESULT_WAIT_S = 30                 # how long to wait for a finished task's result to arrive


def dask_key(job: ClipJob) -> str:
    """The task key of a job: the same clip gets the same key, so the scheduler runs it once."""
    return f"gazeiga-clip-{Path(job.out_path).stem}"


def run_dask(todo: list[ClipJob], address, ledger: Ledger) -> None:
    """One task per job on a Dask scheduler; the scheduler retries and reschedules (see module doc)."""
    try:
        import distributed
    except ImportError:
        raise FarmError(Option("dask"), " needs dask.distributed: pip install 'gazeiga[farm]'") from None
    own = not isinstance(address, distributed.Client)
    client = _connect(distributed, address) if own else address
    try:
        try:
            client.wait_for_workers(1, timeout=DASK_WORKER_WAIT_S)
        except (TimeoutError, OSError):
            raise FarmError(f"no Dask workers joined {client.scheduler.address} within {DASK_WORKER_WAIT_S} s; "
                            f"start some: dask worker {client.scheduler.address} --nthreads 1") from None
        split_llvmpipe_threads(client)
        futures = {}
        for job in todo:
            ledger.submitted(job)
            futures[client.submit(execute, job, key=dask_key(job), pure=False, retries=ledger.retries)] = job
        settled = distributed.as_completed(futures, loop=client.loop)
        for future in _as_they_settle(settled, client):
            job = futures[future]
            if future.status == "lost" and ledger.attempts[job.out_path] <= ledger.retries:
                # Its worker died holding the result: the scheduler computes the task again (run_job then
                # finds the clip already there, verified, and returns at once).
                ledger.submitted(job)
                settled.add(future)
            elif future.status == "finished":
                result = _fetched(future)
                if result is _GONE:
                    # Its worker left with the result before it reached us: the scheduler computes it again,
                    # or, with no worker left, `_as_they_settle` says so (fetching would wait forever).
                    ledger.submitted(job)
                    settled.add(future)
                    continue
                why = ledger.succeeded(job, result)
                if why is not None:
                    ledger.failed(job, why)
            else:
                ledger.failed(job, _dask_error(future))
    finally:
        if own:
            client.close()


_GONE = object()


def _fetched(future):
    """A finished task's result, or _GONE when it does not arrive within RESULT_WAIT_S."""
    try:
        return future.result(timeout=RESULT_WAIT_S)
    except TimeoutError:
        return _GONE


def split_llvmpipe_threads(client) -> dict:
    """Give every worker process of the cluster that has no LP_NUM_THREADS of its own (and has not loaded
    GL yet) the llvmpipe threads `llvmpipe_threads` chooses from its host's cores and the clips the
    workers on that host render at once (their threads). Returns {worker address: LP_NUM_THREADS}."""
    workers = client.scheduler_info()["workers"]
    renders = Counter()
    for info in workers.values():
        renders[info["host"]] += info["nthreads"]
    return client.run(_set_llvmpipe_threads, {address: renders[info["host"]] for address, info in workers.items()})


def _set_llvmpipe_threads(renders: dict, dask_worker=None) -> str:
    """Worker side of split_llvmpipe_threads (an operator's own LP_NUM_THREADS wins)."""
    if "LP_NUM_THREADS" not in os.environ and "OpenGL" not in sys.modules:
        os.environ["LP_NUM_THREADS"] = str(llvmpipe_threads(cpu_count(), renders.get(dask_worker.address, 1)))
    return os.environ.get("LP_NUM_THREADS", "")


def _as_they_settle(settled, client):
    """The futures of `settled` as they finish; FarmError once the scheduler has had no worker for
    DASK_WORKER_WAIT_S (every worker left mid-render: the tasks would wait for one forever)."""
    alone_since = None
    while not settled.is_empty():
        batch = settled.next_batch(block=False)
        if batch:
            alone_since = None
            yield from batch
            continue
        if client.scheduler_info().get("workers"):
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since > DASK_WORKER_WAIT_S:
            raise FarmError(f"every Dask worker left {client.scheduler.address} and none joined for "
                            f"{DASK_WORKER_WAIT_S} s; start some (dask worker {client.scheduler.address} "
                            "--nthreads 1) and run the command again: finished clips are kept")
        time.sleep(POLL_S)


def _connect(distributed, address: str):
    try:
        return distributed.Client(address, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as e:
        raise FarmError(f"cannot reach the Dask scheduler at {address} ({one_line(e)}); start it with "
                        "`dask scheduler` or check the address") from None


def _dask_error(future) -> str | tuple:
    """One line for a task that did not finish: the worker's error, or why the scheduler gave up."""
    if future.status == "cancelled":
        return ("the Dask scheduler dropped the task (cancelled: it was stopped, or lost this client); the clips "
                "finished so far are kept: render again once it is back, or with ", Option("workers"))
    if future.status != "error":
        return f"the Dask scheduler dropped the task ({future.status})"
    error = future.exception()
    if type(error).__name__ == "KilledWorker":
        tries = getattr(error, "allowed_failures", 0) + 1
        last = getattr(getattr(error, "last_worker", None), "address", "?")
        return f"every Dask worker that ran it died ({tries} tries, the last on {last}); see the worker logs"
    return one_line(error)
