"""Does the IGA find a hidden ideal better than random search, for the same 70 comparisons?

Run: `make bench-iga` (or `.venv/bin/python benchmarks/bench_iga.py [--ideals 60 --seeds 2 ...]`).
Not a test: it prints a table and takes about a minute on 2 cores.

Cases: `--ideals` hidden ideals (random valid genomes whose head or eyes visibly move,
`rater.random_ideal`; targets in turn, so every target is the ideal equally often) x `--seeds` run
seeds. Each case plays, with the same `SimulatedRater` (same ideal, same noise):

- IGA: `gazeiga.simulate.simulate` for 10 generations (10 x 7 = 70 comparisons); its result is the
  final champion (what the person would export). "IGA oracle" is the best TRUE loss it ever showed.
- random search: king of the hill over 71 fresh random genomes (targets split equally, genes from
  `GenomeSpace.random_unit`, like generation 0): the first holds, each of the other 70 challenges the
  holder once (sides drawn at random), the winner holds; the final holder is the result. Same number of
  comparisons and the same noisy rater; it sees 71 clips, the IGA 62 (8 + 9 x 6 bred, elites reused).
- generation 0: the champion of the IGA's own first tournament (best of the initial 8 after 7 votes).

Reported: the curve distance (degrees RMS, `rater.curve_distance`) of each method's result to the
ideal, quartiles over cases, how often its target is right, and how often the IGA's result has a
lower loss (distance + wrong-target penalty) than random search's.

Noise levels, as `error_rate` = P(prefer the worse clip when the losses differ by the 5 deg reference
gap, about the median distance of two random same-target genomes): 0.2 is called realistic: the rater
is reliable on gross differences (wrong target, >= 10 deg: <= 6 % errors) and close to a coin flip on
differences of 1-2 deg (36-43 % errors), as a person is on nearly identical clips. 0.35 is noisier.
0 (noiseless) is shown as a reference.
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gazeiga import iga  # noqa: E402
from gazeiga.genome import GenomeSpace  # noqa: E402
from gazeiga.iga import IGAConfig  # noqa: E402
from gazeiga.rater import SimulatedRater, random_ideal  # noqa: E402
from gazeiga.scene import load_scene  # noqa: E402
from gazeiga.simulate import simulate  # noqa: E402

SCENE = ROOT / "scenes" / "crossing.toml"
BENCH_SEED = 20240501
COMPARISONS = 70
NOISE_LEVELS = (0.0, 0.2, 0.35)
REALISTIC = 0.2
GOAL = 0.8

_scene = None


def _init() -> None:
    global _scene
    _scene = load_scene(SCENE)


def _stream(*key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([BENCH_SEED, *key]))


def king_of_the_hill(scene, rater, comparisons: int, rng: np.random.Generator):
    """The final holder of `comparisons` challenges over `comparisons + 1` random genomes."""
    space = GenomeSpace.from_scene(scene)
    n = comparisons + 1
    targets = iga.initial_targets(space.n_targets, n, rng)
    U = space.random_unit(n, rng)
    genomes = [space.decode(int(t), u) for t, u in zip(targets, U)]
    holder = genomes[0]
    for challenger in genomes[1:]:
        left, right = (holder, challenger) if rng.random() < 0.5 else (challenger, holder)
        vote = rater.compare(left, right, rng)
        holder = left if vote.startswith("A") else right
    return holder


def breed_inherit(targets, U, fitness, cfg, rng, repair, *, n_targets):
    """Experimental engine variant (`--target-draw inherit`, NOT the paper): `iga.breed`, then every
    child whose target mutation did not fire takes the target of its first parent p1 instead of the
    paper's draw from mean fitness per target, which ignores the parents."""
    off = iga.breed(targets, U, fitness, cfg, rng, repair, n_targets=n_targets)
    keep = (off.source >= 0) | off.target_mutated
    inherited = np.asarray(targets, dtype=np.int64)[np.maximum(off.parents[:, 0], 0)]
    return dataclasses.replace(off, targets=np.where(keep, off.targets, inherited))


BREEDS = {"paper": iga.breed, "inherit": breed_inherit}


def _outcome(rater, genome) -> tuple:
    loss = rater.loss(genome)
    right = genome.target == rater.ideal.target
    return loss, loss - (0.0 if right else rater.wrong_target_penalty_deg), right


def run_case(task: tuple) -> dict:
    ideal_index, seed_index, error_rate, cfg, target_draw = task
    scene = _scene
    draw = random_ideal(scene, ideal_index % len(scene.targets), _stream(ideal_index))
    rater = SimulatedRater(scene, draw.genome, error_rate=error_rate)
    run_seed = 1000 * ideal_index + seed_index
    sim = simulate(scene, rater, cfg, run_seed, breed=BREEDS[target_draw])
    assert sim.comparisons == COMPARISONS, sim.comparisons
    rs = king_of_the_hill(scene, rater, COMPARISONS, _stream(ideal_index, seed_index, 1))
    gen0 = sim.records[0].genomes[sim.records[0].champion]
    oracle = sim.best_true[2]
    last = sim.records[-1]
    right_share = [np.mean([x.target == draw.genome.target for x in r.genomes]) for r in sim.records]
    final_gaps = [abs(last.loss_deg[m.winner] - last.loss_deg[m.loser]) for m in last.results]
    return {"iga": _outcome(rater, sim.champion), "random": _outcome(rater, rs), "gen0": _outcome(rater, gen0),
            "oracle": _outcome(rater, oracle), "rejected": draw.rejected if seed_index == 0 else 0,
            "animations": rater.animations, "right_share": right_share[1:],
            "final_gap": float(np.median(final_gaps)),
            "final_error": float(np.mean([rater.error_probability(x) for x in final_gaps]))}


def _table(rows: list[dict], error_rate: float) -> float:
    names = (("iga", "IGA, 10 gens (final champion)"), ("random", "random search, king of the hill"),
             ("gen0", "generation 0 only (champion)"), ("oracle", "IGA oracle (best true ever shown)"))
    print(f"\nerror_rate = {error_rate:g}"
          f"{'  (realistic)' if error_rate == REALISTIC else ''}   cases = {len(rows)}")
    print(f"  {'method':<36}{'distance deg: q1':>17}{'median':>8}{'q3':>7}{'right target':>14}{'median loss':>13}")
    for key, label in names:
        loss = np.array([r[key][0] for r in rows])
        dist = np.array([r[key][1] for r in rows])
        right = np.mean([r[key][2] for r in rows])
        q1, med, q3 = np.percentile(dist, [25, 50, 75])
        print(f"  {label:<36}{q1:>17.2f}{med:>8.2f}{q3:>7.2f}{100 * right:>13.0f}%{np.median(loss):>13.2f}")
    iga_loss = np.array([r["iga"][0] for r in rows])
    rs_loss = np.array([r["random"][0] for r in rows])
    g0_loss = np.array([r["gen0"][0] for r in rows])
    oracle_loss = np.array([r["oracle"][0] for r in rows])
    beats = float(np.mean(iga_loss < rs_loss))
    ties = np.mean(iga_loss == rs_loss)
    print(f"  IGA beats random search in {100 * beats:.0f}% of cases (ties {100 * ties:.0f}%), "
          f"its own generation 0 in {100 * np.mean(iga_loss < g0_loss):.0f}%; "
          f"IGA oracle beats random search in {100 * np.mean(oracle_loss < rs_loss):.0f}%")
    share = np.mean([np.mean(r["right_share"]) for r in rows])
    gap = np.median([r["final_gap"] for r in rows])
    err = np.mean([r["final_error"] for r in rows])
    print(f"  bred generations 1-9: {100 * share:.0f}% of individuals have the ideal's target; last generation's "
          f"matches: median loss gap {gap:.2f} deg, mean P(rater errs) {100 * err:.0f}%")
    return beats


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--ideals", type=int, default=60, help="hidden ideals (default 60, targets in turn)")
    p.add_argument("--seeds", type=int, default=2, help="run seeds per ideal (default 2)")
    p.add_argument("--noise", type=float, nargs="+", default=list(NOISE_LEVELS), help="error rates")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument("--target-draw", choices=sorted(BREEDS), default="paper",
                   help="child target: the paper's draw (default) or inherited from parent p1 (experiment)")
    for field in dataclasses.fields(IGAConfig):  # --elites 1, --selection-pressure 2.0, ...
        if field.name not in ("population", "generations"):
            p.add_argument(f"--{field.name.replace('_', '-')}", type=type(field.default), default=None)
    args = p.parse_args(argv)
    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(IGAConfig)
                 if getattr(args, f.name, None) is not None}
    cfg = dataclasses.replace(IGAConfig(), **overrides).validate()
    print(f"bench-iga: {args.ideals} ideals x {args.seeds} seeds, {COMPARISONS} comparisons per method, "
          f"scene {SCENE.name}, rater fps 10")
    print(f"IGAConfig: {cfg}; target draw: {args.target_draw}")
    t0 = time.perf_counter()
    tasks = [(i, s, e, cfg, args.target_draw)
             for e in args.noise for i in range(args.ideals) for s in range(args.seeds)]
    with multiprocessing.Pool(args.workers, initializer=_init) as pool:
        rows = pool.map(run_case, tasks, chunksize=8)
    n = args.ideals * args.seeds
    realistic_beats = None
    for k, e in enumerate(args.noise):
        beats = _table(rows[k * n:(k + 1) * n], e)
        if e == REALISTIC:
            realistic_beats = beats
    rejected = sum(r["rejected"] for r in rows[:n])
    print(f"\nideal draws rejected as invisible (< 5 deg head/eye peak): {rejected} of {rejected + args.ideals}; "
          f"clips animated {sum(r['animations'] for r in rows)}; {time.perf_counter() - t0:.0f} s")
    if realistic_beats is not None:
        verdict = "MET" if realistic_beats >= GOAL else "NOT MET"
        print(f"goal (IGA beats random search in >= {100 * GOAL:.0f}% at error_rate {REALISTIC:g}): {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
