"""The local render farm: a process pool ("spawn": a GL context does not survive fork), one GL context
per worker, `LP_NUM_THREADS` and `PYOPENGL_PLATFORM` set in each worker before OpenGL is imported.

Workers die with the process that started them (Linux `PR_SET_PDEATHSIG`, set by the pool's
initializer): a `render` killed with -9 leaves no worker rendering queued clips, and with the workers
gone multiprocessing's resource_tracker sees its pipe close and exits too.

A worker that dies (SIGKILL, OOM, a driver crash) breaks the whole pool: the pool is recreated and the
jobs that were in flight are run again one at a time, so a crash is charged to the job that caused it,
not to the ones that happened to run beside it.
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import multiprocessing
import os
import signal
from collections import deque
from concurrent.futures.process import BrokenProcessPool
from typing import Sequence

from gazeiga.errors import FarmError
from gazeiga.farm.jobs import ClipJob, execute, one_line
from gazeiga.farm.ledger import Ledger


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
    threads = os.environ.get("LP_NUM_THREADS") or str(llvmpipe_threads(cpu_count(), workers))
    return {"PYOPENGL_PLATFORM": backends[0], "LP_NUM_THREADS": threads}


def llvmpipe_threads(cores: int, renders: int) -> int:
    """LP_NUM_THREADS for each of `renders` processes rendering at once on a machine with `cores` cores:
    llvmpipe's rasterizer threads (Mesa's software renderer; a GPU driver ignores it). Its default, one
    thread a core in every process, oversubscribes the cores as soon as two processes render."""
    return max(1, cores // renders)


PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """Have the kernel SIGKILL this process when its parent dies; exit now if it already has (it died
    before we got here). A no-op where prctl does not exist (not Linux)."""
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return
    prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:
        os._exit(1)


def _init_worker(env: dict, parent_pid: int) -> None:
    """Pool initializer: runs in each new worker before any job (and so before OpenGL is imported)."""
    die_with_parent(parent_pid)
    os.environ.update(env)


def _new_pool(workers: int, env: dict) -> cf.ProcessPoolExecutor:
    # PR_SET_PDEATHSIG fires when the *thread* that started a worker ends. The pool starts workers in
    # submit(), from the thread running run_pool, which returns only once the pool is shut down.
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_init_worker, initargs=(env, os.getpid()))


def run_pool(todo: list[ClipJob], workers: int, ledger: Ledger) -> None:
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
                    _retry_or_fail(job, one_line(error), queue, ledger)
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


def _submit(pool: cf.ProcessPoolExecutor, job: ClipJob, ledger: Ledger) -> cf.Future:
    ledger.submitted(job)
    return pool.submit(execute, job)


def _retry_or_fail(job: ClipJob, error: str, queue: deque, ledger: Ledger) -> None:
    if ledger.attempts[job.out_path] <= ledger.retries:
        queue.append(job)
    else:
        ledger.failed(job, error)
