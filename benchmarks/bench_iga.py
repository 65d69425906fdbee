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
- "IGA variant, p1 target + top-half UNDX" (NOT the paper, an experiment row): the same run with
  `breed_p1_tophalf`: UNDX's p1, p2 drawn uniformly from the top half by fitness (p3 from the others)
  and each child takes p1's target. Without noise it finds clearly better clips than the paper's
  engine on the same cases; under realistic noise the final pick, not the search, limits both.

Ideals (`--ideal`): `uniform` (default) draws them from the same distribution random search and
generation 0 sample (`rater.random_ideal`), which favours random search; `plausible` draws
hand-plausible gazes instead (eyes and head follow the target, small dead zones, little chest,
t_start..t_end spanning >= 1 s with 0.15-0.6 s ramps; `plausible_ideal`).

Beat-rates carry a standard error clustered by ideal (the seeds of one ideal are not independent).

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

from gazeiga.anim.gaze import animate  # noqa: E402
from gazeiga.anim.motion import character_motion  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402
from gazeiga.ga import operators as iga  # noqa: E402
from gazeiga.ga.config import IGAConfig  # noqa: E402
from gazeiga.ga.rater import IdealDraw, SimulatedRater, random_ideal  # noqa: E402
from gazeiga.ga.simulate import simulate  # noqa: E402
from gazeiga.ga.space import GenomeSpace  # noqa: E402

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


def breed_p1_tophalf(targets, U, fitness, cfg, rng, repair, *, n_targets):
    """Experimental engine variant (NOT the paper): elites as in `iga.breed`; each child's UNDX parents
    p1, p2 are drawn uniformly (distinct) from the top half of the population by fitness and p3
    uniformly from the other rows; the child takes p1's target (unless target mutation fires); gene and
    target mutation and repair as in `iga.breed`."""
    t = np.asarray(targets, dtype=np.int64)
    U = np.asarray(U, dtype=float)
    f = np.asarray(fitness, dtype=float)
    n, k = f.size, cfg.population - cfg.elites
    elites = iga.elite_indices(f, cfg.elites)
    top = np.argsort(-f, kind="stable")[: n // 2]
    parents = np.empty((k, 3), dtype=np.int64)
    for c in range(k):
        p12 = rng.choice(top, 2, replace=False)
        parents[c] = [p12[0], p12[1], rng.choice(np.setdiff1d(np.arange(n), p12))]
    rng.random(k)  # keeps this variant's stream as it was when measured (an unused target draw)
    children = iga.undx(U[parents[:, 0]], U[parents[:, 1]], U[parents[:, 2]], rng,
                        cfg.undx_alpha, cfg.undx_beta)
    gene_mut = iga.mutation_mask(children.shape, cfg.mutation_rate, rng)
    children = np.where(gene_mut, rng.random(children.shape), children)
    target_mut = iga.mutation_mask((k,), cfg.mutation_rate, rng)
    child_targets = np.where(target_mut, rng.integers(0, n_targets, size=k), t[parents[:, 0]])
    e = elites.size
    return iga.Offspring(
        targets=np.concatenate([t[elites], child_targets]).astype(np.int64),
        U=np.concatenate([U[elites], np.asarray(repair(children.copy()), dtype=float)]),
        source=np.concatenate([elites, np.full(k, -1, dtype=np.int64)]),
        parents=np.concatenate([np.full((e, 3), -1, dtype=np.int64), parents]),
        target_mutated=np.concatenate([np.zeros(e, dtype=bool), target_mut]),
        gene_mutated=np.concatenate([np.zeros((e, U.shape[1]), dtype=bool), gene_mut]))


BREEDS = {"paper": iga.breed, "inherit": breed_inherit}


def plausible_ideal(scene, target: int, rng: np.random.Generator, *, fps: float = 10,
                    min_peak_deg: float = 5.0, max_tries: int = 1000) -> IdealDraw:
    """A hand-plausible hidden ideal looking at `target`: eye gain 0.7-1, head 0.3-0.8, chest 0-0.3;
    dead zones eye 0-3, head 0-10, chest 5-20 deg; limits eye 25-45, head 30-75, chest 5-25 deg;
    t_start..t_end spans >= 1 s with 0.15-0.6 s ramps; offset uniform in the target's box; head or
    eyes turn >= `min_peak_deg` (as `rater.random_ideal`)."""
    space = GenomeSpace.from_scene(scene)
    base = character_motion(scene, fps)
    D = scene.duration_s
    for tries in range(max_tries):
        span = rng.uniform(1.0, D)
        t0 = rng.uniform(0.0, D - span)
        t3 = t0 + span
        r_in, r_out = rng.uniform(0.15, 0.6, 2)
        t1, t2 = t0 + r_in, t3 - r_out
        if t2 < t1:
            continue
        blend = np.array([rng.uniform(0.7, 1.0), rng.uniform(0.3, 0.8), rng.uniform(0.0, 0.3)])
        thr = np.array([rng.uniform(0, 3), rng.uniform(0, 10), rng.uniform(5, 20)])
        mx = np.array([rng.uniform(25, 45), rng.uniform(30, 75), rng.uniform(5, 25)])
        thr = np.minimum(thr, mx - 1.0)
        u = np.concatenate([rng.random(3), np.array([t0, t1, t2, t3]) / D, blend,
                            thr / space.caps_deg, mx / space.caps_deg])
        genome = space.decode(target, space.repair_unit(u))
        space.validate(genome)
        if np.abs(animate(scene, genome, fps, base=base).angles_deg[:, 1:]).max() >= min_peak_deg:
            return IdealDraw(genome, tries)
    raise ValueError(f"no plausible ideal for target {target} in {max_tries} draws")


def draw_ideal(scene, kind: str, ideal_index: int) -> IdealDraw:
    target = ideal_index % len(scene.targets)
    if kind == "uniform":
        return random_ideal(scene, target, _stream(ideal_index))
    return plausible_ideal(scene, target, _stream(ideal_index, 77))


def _outcome(rater, genome) -> tuple:
    loss = rater.loss(genome)
    right = genome.target == rater.ideal.target
    return loss, loss - (0.0 if right else rater.wrong_target_penalty_deg), right


def run_case(task: tuple) -> dict:
    ideal_index, seed_index, error_rate, cfg, target_draw, ideal_kind = task
    scene = _scene
    draw = draw_ideal(scene, ideal_kind, ideal_index)
    rater = SimulatedRater(scene, draw.genome, error_rate=error_rate)
    run_seed = 1000 * ideal_index + seed_index
    sim = simulate(scene, rater, cfg, run_seed, breed=BREEDS[target_draw])
    assert sim.comparisons == COMPARISONS, sim.comparisons
    variant = simulate(scene, rater, cfg, run_seed, breed=breed_p1_tophalf)
    rs = king_of_the_hill(scene, rater, COMPARISONS, _stream(ideal_index, seed_index, 1))
    gen0 = sim.records[0].genomes[sim.records[0].champion]
    oracle = sim.best_true[2]
    last = sim.records[-1]
    right_share = [np.mean([x.target == draw.genome.target for x in r.genomes]) for r in sim.records]
    row = {int(i): k for k, i in enumerate(last.ids)}  # results name ids, loss_deg is by row
    final_gaps = [abs(last.loss_deg[row[m.winner]] - last.loss_deg[row[m.loser]]) for m in last.results]
    return {"iga": _outcome(rater, sim.champion), "random": _outcome(rater, rs), "gen0": _outcome(rater, gen0),
            "oracle": _outcome(rater, oracle), "variant": _outcome(rater, variant.champion),
            "ideal": ideal_index, "rejected": draw.rejected if seed_index == 0 else 0,
            "animations": rater.animations, "right_share": right_share[1:],
            "final_gap": float(np.median(final_gaps)),
            "final_error": float(np.mean([rater.error_probability(x) for x in final_gaps]))}


def _clustered_se(x, clusters) -> float:
    """Standard error of the mean of `x` over cases clustered by ideal (cluster-robust, CR1)."""
    x, clusters = np.asarray(x, dtype=float), np.asarray(clusters)
    groups = np.unique(clusters)
    if len(groups) < 2:
        return float("nan")
    sums = np.array([np.sum(x[clusters == c] - x.mean()) for c in groups])
    return float(np.sqrt(np.sum(sums ** 2) * len(groups) / (len(groups) - 1)) / x.size)


def _table(rows: list[dict], error_rate: float) -> float:
    names = (("iga", "IGA, 10 gens (final champion)"), ("random", "random search, king of the hill"),
             ("gen0", "generation 0 only (champion)"), ("oracle", "IGA oracle (best true ever shown)"),
             ("variant", "IGA variant, p1 target + top-half UNDX"))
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
    ideals = [r["ideal"] for r in rows]
    print(f"  IGA beats random search in {100 * beats:.0f}% of cases (s.e. "
          f"{100 * _clustered_se(iga_loss < rs_loss, ideals):.0f}, ties {100 * ties:.0f}%), "
          f"its own generation 0 in {100 * np.mean(iga_loss < g0_loss):.0f}%; "
          f"IGA oracle beats random search in {100 * np.mean(oracle_loss < rs_loss):.0f}%")
    var_loss = np.array([r["variant"][0] for r in rows])
    print(f"  IGA variant (p1 target + top-half UNDX) beats random search in "
          f"{100 * np.mean(var_loss < rs_loss):.0f}% (s.e. {100 * _clustered_se(var_loss < rs_loss, ideals):.0f}); "
          f"paired difference to the IGA {100 * np.mean((var_loss < rs_loss) - 1.0 * (iga_loss < rs_loss)):+.0f} points "
          f"(s.e. {100 * _clustered_se((var_loss < rs_loss) - 1.0 * (iga_loss < rs_loss), ideals):.0f})")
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
    p.add_argument("--workers", "--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="worker processes (default: min(2, cores))")
    p.add_argument("--ideal", choices=("uniform", "plausible"), default="uniform",
                   help="hidden ideals: uniform valid genomes (default, random search's own distribution) "
                        "or hand-plausible gazes")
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
    print(f"IGAConfig: {cfg}; target draw: {args.target_draw}; ideals: {args.ideal}")
    t0 = time.perf_counter()
    tasks = [(i, s, e, cfg, args.target_draw, args.ideal)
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
