"""Benchmark the render farm and the pairs on generation 0 of scenes/crossing.toml (8 random valid genomes).

Wall time of `farm.render_jobs` at the default 480x360, 30 fps, with inset:
  - local process pool, 1 worker and 2 workers      (goal: 2 workers >= 1.7x faster on 2 cores)
  - Dask LocalCluster, 2 single-threaded workers   (goal: within 10% of the 2-worker pool)
each with the llvmpipe threads the product chooses (farm.pool.llvmpipe_threads); `--lp-sweep` first
renders with every worker count 1..cores and LP_NUM_THREADS 0..cores, the measurement behind that rule.
Each repeat renders into a fresh temp dir with a fresh pool / cluster (cluster start-up not timed),
so every run pays process start-up, imports and GL context creation, like one `gazeiga render`.
Then composing the pairs of round 2 (2 pairs) and the final (1 pair) from the cached clips, and the
whole `gazeiga advance` command that does it after the closing vote, each side by side with the
reference path (benchmarks/compose_reference.py: the old composition, frames through Python, one
pair at a time; goal: `advance` in at most a third of the reference's time). It ends with one table.

    .venv/bin/python benchmarks/bench_farm.py [--repeats 3] [--lp-sweep] [--pairs-only]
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
sys.path.insert(0, str(ROOT / "benchmarks"))

import compose_reference  # noqa: E402

from gazeiga import farm  # noqa: E402
from gazeiga.anim.placed import place  # noqa: E402
from gazeiga.farm import pool as farm_pool  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402
from gazeiga.ga.space import GenomeSpace  # noqa: E402
from gazeiga.render import compose  # noqa: E402
from gazeiga.render.settings import RenderSettings  # noqa: E402
from gazeiga.render.video import VideoInfo  # noqa: E402
from gazeiga.review.layout import clip_name  # noqa: E402

POPULATION = 8
SEED = 2024


def generation0_jobs(folder: Path) -> list:
    """8 random valid genomes, split equally among the scene's targets, as jobs into `folder`."""
    scene = place(load_scene(ROOT / "scenes" / "crossing.toml"))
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
        outcomes = farm.render_jobs(jobs, farm.Farm(**executor))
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
                         dashboard_address=None, silence_logs=logging.ERROR) as cluster:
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


def compose_round(pairs: list, out: Path, tag: str, compose_pair, threads: int) -> float:
    """Wall seconds to compose `pairs` ((clip a, clip b) each) `threads` at a time, as a run does it
    (it knows its clips: compose_pair(..., clips=)."""
    clips = VideoInfo(180, RenderSettings().width, RenderSettings().height, 30.0)
    start = time.perf_counter()
    with cf.ThreadPoolExecutor(max_workers=threads) as pool:
        list(pool.map(lambda m: compose_pair(*pairs[m], out / f"{tag}-m{m}.mp4", match_id=f"g000-{tag}-m{m}", fps=30,
                                             clips=clips), range(len(pairs))))
    return time.perf_counter() - start


# (name, compose_pair, pairs at a time): today's path (pairs one after the other, frames through Python)
# beside the product's (ffmpeg's filter graph, up to one pair a core).
COMPOSERS = [("reference: Python, 1 at a time", compose_reference.compose_pair_python, 1),
             ("ffmpeg filter graph, 1 at a time", compose.compose_pair, 1),
             ("ffmpeg filter graph, 2 at a time", compose.compose_pair, 2)]


def time_pairs(clips: list[Path], out: Path, repeats: int) -> dict:
    """{composer name: (round 2's 2 pairs, the final's pair) median wall seconds}, interleaved."""
    times: dict = {}
    for r in range(repeats):
        for name, fn, threads in COMPOSERS:
            tag = f"{COMPOSERS.index((name, fn, threads))}-{r}"
            round2 = compose_round([(clips[0], clips[1]), (clips[2], clips[3])], out, f"r2-{tag}", fn, threads)
            final = compose_round([(clips[4], clips[5])], out, f"r3-{tag}", fn, threads)
            times.setdefault(name, []).append((round2, final))
    return {name: (statistics.median(t[0] for t in ts), statistics.median(t[1] for t in ts)) for name, ts in times.items()}


def time_advance(repeats: int) -> dict:
    """Wall time of the real command a closing vote is followed by, `gazeiga advance RUN`, from a run
    whose round 1 has every vote to the moment round 2's pairs exist (process start-up included):
    {"reference": [...], "now": [...]}, the reference (compose_reference.py: pairs one at a time
    through Python) and the product interleaved."""
    import shutil
    import subprocess

    from gazeiga.review.create import RunOptions, create_run
    from gazeiga.review.rendering import render_round
    from gazeiga.review.run import Run

    commands = {"reference": [sys.executable, str(ROOT / "benchmarks" / "compose_reference.py")],
                "now": [sys.executable, "-m", "gazeiga"]}
    with tempfile.TemporaryDirectory(prefix="bench-advance-") as tmp:
        base = Path(tmp) / "run"
        render_round(create_run(base, ROOT / "scenes" / "crossing.toml", RunOptions(seed=SEED)), farm.Farm(workers=2))
        for m in Run(base).state.open_round.matches:
            Run(base).desk.record_vote("bench", m, "A-1")
        times: dict = {}
        for k in range(repeats):
            for name, command in commands.items():
                run_dir = Path(tmp) / f"{name}-{k}"
                shutil.copytree(base, run_dir)
                t0 = time.perf_counter()
                subprocess.run([*command, "advance", str(run_dir), "--silent"], check=True, capture_output=True)
                times.setdefault(name, []).append(time.perf_counter() - t0)
                assert len(list((run_dir / "pairs").glob("g000-r2-*.mp4"))) == 2
        return times


def row(name: str, times: list, overheads: list, ref: float | None) -> str:
    med = statistics.median(times)
    ratio = f"{ref / med:5.2f}x" if ref else "  1.00x"
    spread = f"{min(times):6.1f} .. {max(times):5.1f}" if len(times) > 1 else " " * 15
    return f"{name:<34} {med:7.1f} s  {spread}  {statistics.median(overheads):5.1f} s  {ratio}"


def lp_sweep(repeats: int) -> dict:
    """{(workers, LP_NUM_THREADS): median wall s} for 1..cores workers and 0..cores llvmpipe threads
    each, interleaved; LP_NUM_THREADS=0 rasterizes in the worker's own thread."""
    cores = farm_pool.cpu_count()
    plan = [(w, lp) for w in range(1, cores + 1) for lp in range(0, cores + 1)]
    times: dict = {}
    for r in range(repeats):
        for workers, lp in plan:
            wall, _, secs = run_pool(workers, str(lp))
            times.setdefault((workers, lp), []).append(wall)
            print(f"  sweep {r + 1}: {workers} worker(s), LP_NUM_THREADS={lp}: {wall:6.1f} s (per clip median "
                  f"{statistics.median(secs):.2f} s), load {os.getloadavg()[0]:.1f}", file=sys.stderr, flush=True)
    return {key: statistics.median(ts) for key, ts in times.items()}


def render_executors(repeats: int) -> dict:
    """{name: [(wall, overhead, per-clip seconds)...]} of the product's executors, interleaved; the pool
    and Dask workers get the llvmpipe threads the product chooses (farm.pool.llvmpipe_threads)."""
    results: dict[str, list] = {}
    plan = [("pool, 1 worker", lambda: run_pool(1)), ("pool, 2 workers", lambda: run_pool(2)),
            ("dask LocalCluster, 2 x 1 thread", lambda: run_dask()[0]),
            ("  same, MALLOC_TRIM_THRESHOLD_ unset", lambda: run_dask(trim=False)[0])]
    for r in range(repeats):
        for name, fn in plan:
            wall, over, secs = fn()
            results.setdefault(name, []).append((wall, over, secs))
            print(f"  repeat {r + 1}: {name:<34} {wall:6.1f} s (per clip on its worker: first "
                  f"{secs[0]:.2f} s, median {statistics.median(secs):.2f} s)", file=sys.stderr, flush=True)
    return results


def print_executors(results: dict, repeats: int) -> tuple[float, float, float]:
    """The executors' table; returns (1 worker, 2 workers, dask) median wall seconds."""
    _, warm = run_dask(trim=False, warm_too=True)
    spawn = statistics.median(spawn_cost_s() for _ in range(repeats))
    one = statistics.median(w for w, _, _ in results["pool, 1 worker"])
    two = statistics.median(w for w, _, _ in results["pool, 2 workers"])
    print(f"\n{'executor':<34} {'median':>9}  {'min .. max':>15}  {'overhead':>7}  speed-up vs 1 worker")
    for name, runs in results.items():
        print(row(name, [w for w, _, _ in runs], [o for _, o, _ in runs], one))
    print(row("  same, warm workers (2nd call)", [warm[0]], [warm[1]], one))
    fixed = statistics.median(w for w, _, _ in results["  same, MALLOC_TRIM_THRESHOLD_ unset"])
    print(f"dask / pool (2 workers): {fixed / two:.2f} without MALLOC_TRIM_THRESHOLD_, {warm[0] / two:.2f} warm")
    print("overhead = wall - busiest worker's time inside jobs (spawn, imports, dispatch, client-side verify);"
          f" starting a spawn pool of 2 alone: {spawn:.2f} s")
    return one, two, statistics.median(w for w, _, _ in results["dask LocalCluster, 2 x 1 thread"])


def print_pairs(repeats: int) -> tuple[dict, dict]:
    with tempfile.TemporaryDirectory(prefix="bench-pairs-") as tmp:
        jobs = generation0_jobs(Path(tmp) / "clips")
        farm.render_jobs(jobs, farm.Farm(workers=2))
        pairs = time_pairs([Path(j.out_path) for j in jobs], Path(tmp), repeats)
    print(f"\n{'compose pairs (cached clips)':<34} {'round 2 (2 pairs)':>18} {'final (1 pair)':>15}")
    for name, (round2, final) in pairs.items():
        print(f"{name:<34} {round2:16.2f} s {final:13.2f} s")
    advance = {name: statistics.median(ts) for name, ts in time_advance(repeats).items()}
    for name, t in advance.items():
        print(f"{f'`gazeiga advance`, {name}':<34} {t:16.2f} s   (the whole command: close, open, compose)")
    return pairs, advance


def verdict(ok: bool) -> str:
    return "yes" if ok else "NO"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--lp-sweep", action="store_true",
                    help="also every worker count 1..cores with LP_NUM_THREADS 0..cores (slow)")
    ap.add_argument("--pairs-only", action="store_true", help="only the pairs and `advance` (no clip rendering)")
    args = ap.parse_args()
    print(f"gazeiga farm benchmark: {POPULATION} clips of crossing.toml at {RenderSettings().key()}, "
          f"{farm_pool.cpu_count()} cores, median of {args.repeats}; load average before: "
          f"{os.getloadavg()[0]:.2f} (anything else running skews the ratios)", flush=True)
    if args.lp_sweep:
        sweep = lp_sweep(args.repeats)
        print(f"\n{'workers':<8} " + " ".join(f"{f'LP={lp}':>8}" for lp in range(farm_pool.cpu_count() + 1))
              + "   (8 clips, median wall s; the product's choice: *)")
        for workers in range(1, farm_pool.cpu_count() + 1):
            chosen = farm_pool.llvmpipe_threads(farm_pool.cpu_count(), workers)
            print(f"{workers:<8} " + " ".join(f"{sweep[workers, lp]:7.1f}{'*' if lp == chosen else ' '}"
                                              for lp in range(farm_pool.cpu_count() + 1)))
    render = None if args.pairs_only else print_executors(render_executors(args.repeats), args.repeats)
    pairs, advance = print_pairs(args.repeats)

    ref, now = pairs[COMPOSERS[0][0]], pairs[COMPOSERS[2][0]]
    print(f"\nload average after: {os.getloadavg()[0]:.2f}\n\n| step | reference | now | ratio | goal |\n| --- | --- | --- | --- | --- |")
    ratio = advance["now"] / advance["reference"]
    print(f"| `gazeiga advance` after the closing vote of round 1, until round 2's pairs exist | "
          f"{advance['reference']:.2f} s | {advance['now']:.2f} s | {ratio:.2f} | <= 0.33: {verdict(ratio <= 1 / 3)} |")
    print(f"| compose round 2's 2 pairs from cached clips (reference 1 at a time, now 2) | {ref[0]:.2f} s | "
          f"{now[0]:.2f} s | {now[0] / ref[0]:.2f} | |")
    print(f"| compose the final's pair | {ref[1]:.2f} s | {now[1]:.2f} s | {now[1] / ref[1]:.2f} | |")
    if render is not None:
        one, two, dask = render
        print(f"| generation 1's 8 clips, pool of 1 / 2 workers | {one:.1f} s | {two:.1f} s | {one / two:.2f}x | "
              f">= 1.70x: {verdict(one / two >= 1.7)} |")
        print(f"| Dask LocalCluster 2 x 1 thread vs the 2-worker pool | {two:.1f} s | {dask:.1f} s | "
              f"{dask / two:.2f}x the pool's time | <= 1.10x: {verdict(dask / two <= 1.1)} |")


if __name__ == "__main__":
    main()
