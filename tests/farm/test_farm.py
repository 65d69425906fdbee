"""farm: jobs, idempotent run_job, local process pool, Dask, crashed workers, shell command lines.

GL tests render real clips at 64x48, 5 fps (30 frames) in real worker processes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import numpy as np
import pytest

from gazeiga import farm
from gazeiga.errors import FarmError
from gazeiga.farm import ClipJob, pool
from gazeiga.farm import cluster as cluster_module
from gazeiga.farm.commands import write_job_genome
from gazeiga.farm.jobs import is_finished, verify_job
from gazeiga.fsio import PARTIAL_MARK, partial_writer
from gazeiga.render.settings import RenderSettings
from gazeiga.review.layout import clip_name

TINY = RenderSettings(width=64, height=48, fps=5)


def make_jobs(scene, space, folder, n=3, settings=TINY):
    """n distinct jobs for random valid genomes (fixed seed), one per target in turn."""
    units = space.random_unit(n, np.random.default_rng(7))
    genomes = [space.decode(i % space.n_targets, u) for i, u in enumerate(units)]
    return [ClipJob.create(scene, g, settings, Path(folder) / clip_name(scene, g, settings)) for g in genomes]


def clip_bytes(jobs):
    return {Path(j.out_path).name: Path(j.out_path).read_bytes() for j in jobs}


class KillWhileWriting(threading.Thread):
    """Kills (SIGKILL) the worker process that is writing `job`'s clip, `times` times: it watches the
    clip's folder for the writer's temp file, whose name carries the writer's pid. A real kill from
    outside, mid-render, the way an OOM killer or an operator would."""

    def __init__(self, job, times: int = 1, after_finishing: bool = False):
        super().__init__(daemon=True)
        self.folder, self.stem, self.times = Path(job.out_path).parent, Path(job.out_path).stem, times
        self.final, self.after_finishing = Path(job.out_path), after_finishing  # or: once the clip is done
        self.killed, self.stop = [], threading.Event()

    def run(self) -> None:
        writers = {}
        while not self.stop.is_set() and len(self.killed) < self.times:
            writers.update(dict.fromkeys(partial_writer(t.name)[1] for t in self.folder.glob(f".{self.stem}{PARTIAL_MARK}*")))
            due = [p for p in writers if p not in self.killed and (not self.after_finishing or self.final.exists())]
            for pid in due[: self.times - len(self.killed)]:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
                    self.killed.append(pid)
            time.sleep(0.002)

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.join()


@pytest.fixture(scope="module")
def serial(scene, space, tmp_path_factory):
    """The reference: three jobs rendered in this process, one after the other."""
    jobs = make_jobs(scene, space, tmp_path_factory.mktemp("serial"))
    for job in jobs:
        farm.run_job(job)
    return clip_bytes(jobs)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as c:
        yield c


# ------------------------------------------------------------------------------------ no GL needed

def test_clip_name_is_the_content_hash(scene, space, tmp_path):
    job = make_jobs(scene, space, tmp_path, n=1)[0]
    genome = space.decode(0, space.random_unit(1, np.random.default_rng(7))[0])
    assert job.name == f"{genome.content_hash(scene.digest, TINY.key())}.mp4"
    assert Path(job.out_path).parent == tmp_path
    assert job.n_frames == 30 and job.scene_digest == scene.digest and Path(job.scene_path).is_absolute()


def test_job_is_small_and_picklable(scene, space, tmp_path):
    job = make_jobs(scene, space, tmp_path, n=1)[0]
    data = pickle.dumps(job)
    assert pickle.loads(data) == job and len(data) < 2000


def test_job_command_quotes_and_rejects_what_the_cli_cannot_say(scene, space, tmp_path):
    folder = tmp_path / "my clips"
    job = dataclasses.replace(make_jobs(scene, space, folder, n=1)[0],
                              settings=RenderSettings(width=96, height=64, fps=12, inset=False, gl="egl"))
    line = farm.job_command(job)
    assert line.startswith("gazeiga render-clip --scene ")
    assert farm.job_command(job, exe=("/opt/venv/bin/gazeiga",)).startswith("/opt/venv/bin/gazeiga render-clip ")
    assert f"'{folder}/{Path(job.out_path).stem}.genome.json'" in line and f"-o '{job.out_path}'" in line
    assert line.endswith("--size 96x64 --fps 12 --no-inset --gl egl")
    with pytest.raises(FarmError, match="cannot be given on the command line"):
        farm.job_command(dataclasses.replace(job, settings=RenderSettings(fps=29.97)))


def test_write_job_genome_round_trips(scene, space, tmp_path):
    from gazeiga.formats.genome_json import load_genome

    job = make_jobs(scene, space, tmp_path, n=1)[0]
    path = write_job_genome(job)
    assert path == tmp_path / f"{Path(job.out_path).stem}.genome.json"
    assert load_genome(path, space).canonical_json() == job.genome_json


def test_conflicting_jobs_and_mixed_backends_are_errors(scene, space, tmp_path):
    a, b = make_jobs(scene, space, tmp_path, n=2)
    with pytest.raises(FarmError, match="two different jobs write this clip"):
        farm.render_jobs([a, dataclasses.replace(b, out_path=a.out_path)])
    with pytest.raises(FarmError, match="several GL backends"):
        pool.worker_env([a, dataclasses.replace(b, settings=RenderSettings(gl="egl"))], 2)


def test_worker_env_splits_llvmpipe_threads(scene, space, tmp_path, monkeypatch):
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    monkeypatch.setattr(pool, "cpu_count", lambda: 8)
    jobs = make_jobs(scene, space, tmp_path, n=1)
    assert pool.worker_env(jobs, 3) == {"PYOPENGL_PLATFORM": "osmesa", "LP_NUM_THREADS": "2"}
    assert pool.worker_env(jobs, 16)["LP_NUM_THREADS"] == "1"
    monkeypatch.setenv("LP_NUM_THREADS", "5")
    assert pool.worker_env(jobs, 3)["LP_NUM_THREADS"] == "5"


def test_run_job_rejects_a_changed_scene(scene, space, tmp_path):
    job = dataclasses.replace(make_jobs(scene, space, tmp_path, n=1)[0], scene_digest="0" * 64)
    with pytest.raises(FarmError, match="scene file changed since the run was created"):
        farm.run_job(job)
    assert not Path(job.out_path).exists()


# ----------------------------------------------------------------------------------------- rendering

@pytest.mark.gl
def test_run_job_is_idempotent_and_rerenders_a_corrupt_file(scene, space, tmp_path):
    job = make_jobs(scene, space, tmp_path, n=1)[0]
    assert farm.run_job(job) is True
    out = Path(job.out_path)
    assert verify_job(job).n_frames == 30
    first, mtime = out.read_bytes(), out.stat().st_mtime_ns
    assert farm.run_job(job) is False and out.stat().st_mtime_ns == mtime
    out.write_bytes(first[: len(first) // 2])  # what a copy cut short leaves under the final name
    assert not is_finished(job)
    assert farm.run_job(job) is True
    assert out.read_bytes() == first and sorted(p.name for p in out.parent.iterdir()) == [out.name]


@pytest.mark.gl
def test_local_pool_dedupes_and_matches_serial_bytes(scene, space, tmp_path, serial):
    jobs = make_jobs(scene, space, tmp_path)
    seen = []
    outcomes = farm.render_jobs([*jobs, jobs[1]], farm.Farm(workers=2, progress=lambda d, t: seen.append((d, t))))
    assert len(outcomes) == 4 and outcomes[3] is outcomes[1]
    assert all(o.rendered and o.attempts == 1 and o.path == o.job.out_path for o in outcomes)
    assert len({o.worker for o in outcomes}) == 2  # both workers rendered
    assert seen[0] == (0, 3) and seen[-1] == (3, 3)
    assert clip_bytes(jobs) == serial


@pytest.mark.gl
def test_dask_cluster_matches_serial_bytes(scene, space, tmp_path, serial, cluster):
    jobs = make_jobs(scene, space, tmp_path)
    outcomes = farm.render_jobs([*jobs, jobs[0]], farm.Farm(dask=cluster.scheduler_address))
    assert len(outcomes) == 4 and all(o.rendered for o in outcomes)
    assert clip_bytes(jobs) == serial


def test_dask_workers_split_the_cores_between_their_llvmpipe_threads(scene, space, tmp_path, cluster, monkeypatch):
    import distributed

    farm.render_jobs(make_jobs(scene, space, tmp_path, n=1), farm.Farm(dask=cluster.scheduler_address))
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        seen = client.run(lambda: os.environ.get("LP_NUM_THREADS"))
    assert list(seen.values()) == [str(pool.llvmpipe_threads(pool.cpu_count(), 2))] * 2   # 2 x 1 thread here
    monkeypatch.setenv("LP_NUM_THREADS", "3")                                  # an operator's own choice wins
    assert cluster_module._set_llvmpipe_threads({"w": 2}, types.SimpleNamespace(address="w")) == "3"


@pytest.mark.gl
def test_pool_recovers_from_a_killed_worker(scene, space, tmp_path, serial):
    jobs = make_jobs(scene, space, tmp_path)
    with KillWhileWriting(jobs[0]) as killer:
        outcomes = farm.render_jobs(jobs, farm.Farm(workers=2))
    assert len(killer.killed) == 1 and outcomes[0].attempts == 2
    assert clip_bytes(jobs) == serial


@pytest.mark.gl
def test_pool_charges_a_crash_to_the_job_that_caused_it(scene, space, tmp_path, serial):
    jobs = make_jobs(scene, space, tmp_path)
    with KillWhileWriting(jobs[1], times=100) as killer, pytest.raises(FarmError) as err:
        farm.render_jobs(jobs, farm.Farm(workers=2), retries=1)
    lines = str(err.value).splitlines()
    died = "its worker process died (killed, out of memory or crashed)"
    assert len(killer.killed) == 2 and len(lines) == 2 and lines[1] == f"  {jobs[1].out_path}: {died}"
    assert is_finished(jobs[0]) and is_finished(jobs[2]) and not Path(jobs[1].out_path).exists()


@pytest.mark.gl
def test_dask_reschedules_a_killed_worker(scene, space, tmp_path, serial, cluster):
    jobs = make_jobs(scene, space, tmp_path)
    with KillWhileWriting(jobs[2]) as killer:
        farm.render_jobs(jobs, farm.Farm(dask=cluster.scheduler_address))
    assert len(killer.killed) == 1
    assert clip_bytes(jobs) == serial


@pytest.mark.gl
def test_dask_recomputes_a_clip_whose_worker_died_holding_the_result(scene, space, tmp_path, serial, cluster):
    """The worker is killed just after its clip is finished: the scheduler loses the task's result and
    computes it again (run_job finds the clip there and returns at once); nothing fails."""
    jobs = make_jobs(scene, space, tmp_path)
    with KillWhileWriting(jobs[1], after_finishing=True) as killer:
        outcomes = farm.render_jobs(jobs, farm.Farm(dask=cluster.scheduler_address))
    assert len(killer.killed) == 1 and all(o.path == o.job.out_path for o in outcomes)
    assert clip_bytes(jobs) == serial


@pytest.mark.gl
@pytest.mark.parametrize("executor", ["pool", "dask"])
def test_a_job_that_always_fails_ends_in_farm_error(scene, space, tmp_path, executor, request):
    good, bad = make_jobs(scene, space, tmp_path, n=2)
    bad = dataclasses.replace(bad, scene_digest="0" * 64)
    if executor == "pool":
        where = {"workers": 2}
    else:
        where = {"dask": request.getfixturevalue("cluster").scheduler_address}
    with pytest.raises(FarmError) as err:
        farm.render_jobs([good, bad], farm.Farm(**where), retries=1)
    lines = str(err.value).splitlines()
    assert lines[0] == "1 of 2 render jobs failed (each tried up to 2 times):"
    assert len(lines) == 2 and lines[1].startswith(f"  {bad.out_path}: FarmError: ")
    assert "scene file changed since the run was created" in lines[1] and "[on " in lines[1]
    assert is_finished(good) and not Path(bad.out_path).exists()


@pytest.mark.gl
def test_pending_commands_run_by_a_shell_loop(scene, space, tmp_path, serial):
    jobs = make_jobs(scene, space, tmp_path)[:2]
    farm.run_job(jobs[0])
    lines = farm.pending_commands([*jobs, jobs[1]])
    assert len(lines) == 1 and jobs[1].out_path in lines[0]
    loop = 'while IFS= read -r line; do eval "$line" || exit 1; done'
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    subprocess.run(["bash", "-c", loop], input="\n".join(lines) + "\n", text=True, env=env, check=True,
                   capture_output=True)
    outcomes = farm.render_jobs(jobs, farm.Farm(workers=2))
    assert [o.rendered for o in outcomes] == [False, False]
    assert farm.pending_commands(jobs) == []
    assert clip_bytes(jobs) == {k: v for k, v in serial.items() if k in clip_bytes(jobs)}


@pytest.mark.gl
def test_a_dask_render_whose_workers_all_left_says_so_instead_of_waiting_forever(scene, space, tmp_path,
                                                                              monkeypatch):
    """The only worker is retired once the first clip is done: the other tasks would wait for a worker
    forever. After DASK_WORKER_WAIT_S without one the render stops with what to do; the finished clip stays."""
    distributed = pytest.importorskip("distributed")
    from gazeiga.farm import cluster as dask_farm

    monkeypatch.setattr(dask_farm, "DASK_WORKER_WAIT_S", 2)
    jobs = make_jobs(scene, space, tmp_path, n=6, settings=RenderSettings(width=160, height=120, fps=10))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as lone:
        def retire_after_the_first_clip():
            deadline = time.monotonic() + 120
            while not any(Path(j.out_path).exists() for j in jobs) and time.monotonic() < deadline:
                time.sleep(0.05)
            lone.scale(0)   # as an operator stopping the only `dask worker`

        retirer = threading.Thread(target=retire_after_the_first_clip)
        retirer.start()
        started = time.monotonic()
        with pytest.raises(FarmError, match="every Dask worker left .* and none joined for 2 s; start some"):
            farm.render_jobs(jobs, farm.Farm(dask=lone.scheduler_address))
        retirer.join()
    assert time.monotonic() - started < 90
    assert 1 <= sum(is_finished(j) for j in jobs) < 6


def test_a_farm_is_one_value_handed_down_and_refuses_a_bad_worker_count():
    """`Farm` carries workers, dask and progress together (cli -> workflow -> rendering -> farm)."""
    seen = []
    local = farm.Farm(workers=2)
    reporting = local.reporting(lambda d, t: seen.append((d, t)))
    assert (reporting.workers, reporting.dask, local.progress) == (2, None, None)
    farm.render_jobs([], reporting)
    assert seen == [(0, 0)]
    for bad in (0, 1.5, True):
        with pytest.raises(FarmError, match="workers must be a whole number >= 1"):
            farm.Farm(workers=bad)


def test_a_result_whose_worker_left_before_it_was_fetched_is_given_up_not_waited_for(monkeypatch):
    """A task finished, then its only worker left holding the result: fetching it would wait forever
    (the render hung under load). `_fetched` gives it up after RESULT_WAIT_S, so the loop hands the task
    back to the scheduler and, with no worker left, says so."""
    distributed = pytest.importorskip("distributed")
    from gazeiga.farm import cluster as dask_farm

    monkeypatch.setattr(dask_farm, "RESULT_WAIT_S", 1)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as lone, distributed.Client(lone) as client:
        future = client.submit(sum, [1, 2], key="gazeiga-test-sum")
        distributed.wait(future)
        assert dask_farm._fetched(future) == 3                 # there: fetched at once
        lone.scale(0)
        deadline = time.monotonic() + 60
        while client.scheduler_info()["workers"] and time.monotonic() < deadline:
            time.sleep(0.05)
        started = time.monotonic()
        assert dask_farm._fetched(future) is dask_farm._GONE
        assert time.monotonic() - started < 10
