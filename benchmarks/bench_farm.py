"""Benchmark the render farm on generation 0 of scenes/crossing.toml (8 random valid genomes).

Wall time of `farm.render_jobs` at the default 480x360, 30 fps, with inset:
  - local process pool, 1 worker and 2 workers      (goal: 2 workers >= 1.7x faster on 2 cores)
  - Dask LocalCluster, 2 single-threaded workers   (goal: within 10% of the 2-worker pool)
Each repeat renders into a fresh temp dir with a fresh pool / cluster (cluster start-up not timed),
so every run pays process start-up, imports and GL context creation, like one `gazeiga render`.
Then composing the pairs of round 2 (2 pairs) and the final (1 pair) from the cached clips with
`video.compose_pair` (goal: each round's pairs ready within 3 s of the vote that closes the round
before it), and the whole `gazeiga advance` command that does it after the closing vote.

    .venv/bin/python benchmarks/bench_farm.py [--repeats 3] [--lp-sweep]
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import logging
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gazeiga import farm  # noqa: E402
from gazeiga.farm import pool as farm_pool  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402
from gazeiga.ga.space import GenomeSpace  # noqa: E402
from gazeiga.render import compose  # noqa: E402
from gazeiga.render.settings import RenderSettings  # noqa: E402
from gazeiga.review.layout import clip_name  # noqa: E402

POPULATION = 8
SEED = 2024


def generation0_jobs(folder: Path) -> list:
    """8 random valid genomes, split equally among the scene's targets, as jobs into `folder`."""
    scene = load_scene(ROOT / "scenes" / "crossing.toml")
    space = GenomeSpace.from_scene(scene)
    units = space.random_unit(POPULATION, np.random.default_rng(SEED))
    genomes = [space.decode(i % space.n_targets, u) for i, u in enumerate(units)]
    return [farm.ClipJob.create(scene, g, RenderSettings(), folder / clip_name(scene, g, RenderSettings()))
            for g in genomes]


def overhead_s(wall: float, outcomes: list) -> float:
    """Wall time not spent inside jobs on the busiest worker: spawn, imports, dispatch, verification."""
    busy: dict[str, float] = {}
    for o in {id(o): o for o in outcomes}.values():
        busy[o.worker] = busy.get(o.worker, 0.0) + o.seconds
    return wall - max(busy.values())


def timed_render(**executor) -> tuple[float, float, list]:
    with tempfile.TemporaryDirectory(prefix="bench-farm-") as tmp:
        jobs = generation0_jobs(Path(tmp))
        start = time.perf_counter()
        outcomes = farm.render_jobs(jobs, **executor)
        wall = time.perf_counter() - start
        assert all(o.rendered for o in outcomes)
        return wall, overhead_s(wall, outcomes), [o.seconds for o in outcomes]


def run_pool(workers: int, lp: str | None = None) -> tuple[float, float, list]:
    old = os.environ.pop("LP_NUM_THREADS", None)
    if lp is not None:
        os.environ["LP_NUM_THREADS"] = lp
    try:
        return timed_render(workers=workers)
    finally:
        os.environ.pop("LP_NUM_THREADS", None)
        if old is not None:
            os.environ["LP_NUM_THREADS"] = old


# Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in every worker it spawns; that turns off glibc's
# dynamic mmap threshold, so each frame-sized buffer is mmapped and faulted in afresh (measured: ~17x
# the page faults, ~0.2 s more system time per clip). `trim=False` removes it, as farm.py's doc says.
NO_TRIM = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


def run_dask(trim: bool = True, warm_too: bool = False) -> tuple:
    import dask
    from distributed import LocalCluster

    with dask.config.set({} if trim else NO_TRIM), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                         dashboard_address=None, env={"LP_NUM_THREADS": "1"},
                         silence_logs=logging.ERROR) as cluster:
        cold = timed_render(dask=cluster.scheduler_address)
        warm = timed_render(dask=cluster.scheduler_address) if warm_too else None
    return cold, warm


def spawn_cost_s(workers: int = 2) -> float:
    """Seconds to start a spawn pool of `workers` and get a trivial answer from each (no GL yet)."""
    start = time.perf_counter()
    pool = farm_pool._new_pool(workers, {"LP_NUM_THREADS": "1", "PYOPENGL_PLATFORM": "osmesa"})
    try:
        cf.wait([pool.submit(time.sleep, 0.2) for _ in range(workers)])
    finally:
        pool.shutdown()
    return time.perf_counter() - start - 0.2


def time_pairs(clips: list[Path], out: Path, threads: int) -> tuple[float, float]:
    """(round 2: 2 pairs, final: 1 pair) wall seconds, composing a round's pairs `threads` at a time."""
    def round_time(pairs, tag):
        start = time.perf_counter()
        with cf.ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(lambda ab: compose.compose_pair(ab[1][0], ab[1][1], out / f"{tag}-t{threads}-m{ab[0]}.mp4",
                                                        match_id=f"g000-{tag}-m{ab[0]}", fps=30),
                          enumerate(pairs)))
        return time.perf_counter() - start

    round2 = round_time([(clips[0], clips[1]), (clips[2], clips[3])], "r2")
    final = round_time([(clips[4], clips[5])], "r3")
    return round2, final


def time_advance(repeats: int) -> list:
    """Wall time of the real command a closing vote is followed by, `gazeiga advance RUN`, from a run
    whose round 1 has every vote to the moment round 2's pairs exist (process start-up included)."""
    import shutil
    import subprocess

    from gazeiga.review.create import RunOptions, create_run
    from gazeiga.review.rendering import render_round
    from gazeiga.review.run import Run

    with tempfile.TemporaryDirectory(prefix="bench-advance-") as tmp:
        base = Path(tmp) / "run"
        render_round(create_run(base, ROOT / "scenes" / "crossing.toml", RunOptions(seed=SEED)), workers=2)
        for m in Run(base).state.open_round.matches:
            Run(base).record_vote("bench", m, "A-1")
        times = []
        for k in range(repeats):
            run_dir = Path(tmp) / f"copy-{k}"
            shutil.copytree(base, run_dir)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "gazeiga", "advance", str(run_dir), "--silent"], check=True,
                           capture_output=True)
            times.append(time.perf_counter() - t0)
            assert len(list((run_dir / "pairs").glob("g000-r2-*.mp4"))) == 2
        return times


def row(name: str, times: list, overheads: list, ref: float | None) -> str:
    med = statistics.median(times)
    ratio = f"{ref / med:5.2f}x" if ref else "  1.00x"
    spread = f"{min(times):6.1f} .. {max(times):5.1f}" if len(times) > 1 else " " * 15
    return f"{name:<34} {med:7.1f} s  {spread}  {statistics.median(overheads):5.1f} s  {ratio}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--lp-sweep", action="store_true",
                    help="also 1 worker with LP_NUM_THREADS=1 and 2 workers with LP_NUM_THREADS=2")
    args = ap.parse_args()
    print(f"gazeiga farm benchmark: {POPULATION} clips of crossing.toml at {RenderSettings().key()}, "
          f"{farm_pool.cpu_count()} cores, median of {args.repeats}; load average before: "
          f"{os.getloadavg()[0]:.2f} (anything else running skews the ratios)", flush=True)

    results: dict[str, list] = {}
    plan = [("pool, 1 worker", lambda: run_pool(1)), ("pool, 2 workers", lambda: run_pool(2)),
            ("dask LocalCluster, 2 x 1 thread", lambda: run_dask()[0]),
            ("  same, MALLOC_TRIM_THRESHOLD_ unset", lambda: run_dask(trim=False)[0])]
    if args.lp_sweep:
        plan += [("pool, 1 worker, LP_NUM_THREADS=1", lambda: run_pool(1, "1")),
                 ("pool, 2 workers, LP_NUM_THREADS=2", lambda: run_pool(2, "2"))]
    for r in range(args.repeats):
        for name, fn in plan:
            wall, over, secs = fn()
            results.setdefault(name, []).append((wall, over, secs))
            print(f"  repeat {r + 1}: {name:<34} {wall:6.1f} s (per clip on its worker: first "
                  f"{secs[0]:.2f} s, median {statistics.median(secs):.2f} s)", file=sys.stderr, flush=True)
    _, warm = run_dask(trim=False, warm_too=True)
    spawn = statistics.median(spawn_cost_s() for _ in range(args.repeats))

    one = statistics.median(w for w, _, _ in results["pool, 1 worker"])
    two = statistics.median(w for w, _, _ in results["pool, 2 workers"])
    print(f"\n{'executor':<34} {'median':>9}  {'min .. max':>15}  {'overhead':>7}  speed-up vs 1 worker")
    for name, runs in results.items():
        print(row(name, [w for w, _, _ in runs], [o for _, o, _ in runs], one))
    print(row("  same, warm workers (2nd call)", [warm[0]], [warm[1]], one))
    dask_med = statistics.median(w for w, _, _ in results["dask LocalCluster, 2 x 1 thread"])
    fixed_med = statistics.median(w for w, _, _ in results["  same, MALLOC_TRIM_THRESHOLD_ unset"])
    print(f"\n2 workers vs 1: {one / two:.2f}x (goal >= 1.70x)   dask / pool (2 workers): "
          f"{dask_med / two:.2f} as configured by dask, {fixed_med / two:.2f} without MALLOC_TRIM_THRESHOLD_,"
          f" {warm[0] / two:.2f} warm (goal <= 1.10)")
    print("overhead = wall - busiest worker's time inside jobs (spawn, imports, dispatch, client-side verify);"
          f" starting a spawn pool of 2 alone: {spawn:.2f} s")

    with tempfile.TemporaryDirectory(prefix="bench-pairs-") as tmp:
        jobs = generation0_jobs(Path(tmp) / "clips")
        farm.render_jobs(jobs, workers=2)
        clips = [Path(j.out_path) for j in jobs]
        print(f"\n{'compose pairs (cached clips)':<34} {'round 2 (2 pairs)':>18} {'final (1 pair)':>15}")
        for threads in (1, 2):
            times = [time_pairs(clips, Path(tmp), threads) for _ in range(args.repeats)]
            r2 = statistics.median(t[0] for t in times)
            fin = statistics.median(t[1] for t in times)
            print(f"{f'{threads} at a time':<34} {r2:16.2f} s {fin:13.2f} s   goal <= 3 s: "
                  f"{'yes' if max(r2, fin) <= 3 else 'NO'}")
    advance = statistics.median(time_advance(args.repeats))
    print(f"{'`gazeiga advance` to round 2 pairs':<34} {advance:16.2f} s {'':>15}   goal <= 3 s: "
          f"{'yes' if advance <= 3 else 'NO'}  (the whole command: close, open, compose)")


if __name__ == "__main__":
    main()
