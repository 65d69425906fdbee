"""How well do the engines use the votes: the paper's IGA, the assisted engine and random search, 70 votes each.

Two simulated raters of different taste. Run: `make bench-iga` (2 minutes on a quiet 2-core machine), or `.venv/bin/python benchmarks/bench_iga.py
--quick` while developing (a quarter of the cases). Not a test: it prints tables and writes a plot.

Cases: `--ideals` hidden ideals (random valid genomes whose head or eyes visibly move,
`rater.random_ideal`, targets in turn) x `--seeds` run seeds, for each number of gaze shifts
(`--shifts`, default 1 and 2: a two-shift ideal is a sequence whose head or eyes visibly move in each
shift, its target orders in turn) and each rater model (`curves`: the RMS
of the gaze curves; `terms`: onset/offset timing, how far the gaze turns, head vs eye share, chest;
both add the same wrong-target penalty; `gazeiga.ga.rater`) and each error rate (0, 0.2). Every
case plays three methods with the same rater (same ideal, same noise model):

- paper: `gazeiga.ga.simulate` with the paper engine for 10 generations (10 x 7 = 70 votes);
- paper, mean reading: the same engine with the target draw's g_j the MEAN fitness per target, as it
  was before this benchmark was rewritten (the before/after of that change);
- assisted: the same with `--engine assisted`;
- random search: 71 fresh random genomes (targets split equally, like generation 0) played king of
  the hill: the first holds, each of the other 70 challenges the holder once (sides drawn at random).

Measured per method (losses in degrees: the rater's true loss, which a person would not know):
- search: the loss of the best clip the method SHOWED (an oracle's pick, oracle vs oracle);
- pick: the loss of the answer it returns. Random search is given the SAME pick rule as the engine
  it is compared with: king of the hill (the final holder) for the paper engine, whose answer is its
  last champion; the assisted engine's model (fit on random search's 70 votes, best mean among its
  71 clips) for the assisted engine;
- against random search: how often the engine's answer has the lower loss, the paired loss gap
  (random search minus engine: positive favours the engine; median, mean +- s.e.), and the
  probability that one fresh vote of the same rater prefers the engine's answer;
- the answer's loss after 14, 21, 35, 49 and 70 votes (generations 2, 3, 5, 7, 10; random search
  after as many challenges), as a table and a plot (`--plot`, a PNG; the path is printed);
- for sequences, how often the answer has the ideal's targets in the ideal's order.
Standard errors are clustered by ideal (the seeds of one ideal are not independent), CR1.

Timing: the assisted engine's model fit plus breeding per generation, in the benchmark's own runs
(one BLAS thread per worker process; the goal is < 1 s). `--assisted KEY=VALUE ...` tries other
`AssistedConfig` settings; the variants tried for issue 13 are in `bench_iga_variants.md`. `--panel K`
gives every match K votes (raters of one taste, each with noise of its own), merged as a run of
quorum K merges them; every method then spends 70 x K votes (the checkpoints count matches).

Noise, as `error_rate` = P(prefer the worse clip when the losses differ by 5 deg): 0.2 is called
realistic: reliable on gross differences (wrong target, >= 10 deg: <= 6 % errors), close to a coin
flip on 1-2 deg (36-43 % errors), as a person is on nearly identical clips. 0 is the reference.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: one BLAS thread per worker process

import argparse  # noqa: E402
import contextlib  # noqa: E402
import dataclasses  # noqa: E402
import multiprocessing  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gazeiga.anim.genome import MAX_SHIFTS  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402
from gazeiga.ga import assisted, evolution, sequences  # noqa: E402
from gazeiga.ga import operators as iga  # noqa: E402
from gazeiga.ga.config import IGAConfig  # noqa: E402
from gazeiga.ga.rater import RATER_MODELS, SimulatedRater, error_probability, random_ideal  # noqa: E402
from gazeiga.ga.simulate import simulate  # noqa: E402
from gazeiga.ga.space import GenomeSpace  # noqa: E402
from gazeiga.ga.votes import Vote, aggregate  # noqa: E402

SCENE = ROOT / "scenes" / "crossing.toml"
BENCH_SEED = 20240501
VOTES = 70
CHECKPOINTS = (14, 21, 35, 49, 70)      # votes: after generations 2, 3, 5, 7, 10
NOISE_LEVELS = (0.0, 0.2)
REALISTIC = 0.2
METHODS = ("paper", "paper_mean", "assisted", "random")

_scene = None
_spaces: dict = {}
_acfg = assisted.AssistedConfig()
_panel = 1


def _init(acfg, panel) -> None:
    global _scene, _spaces, _acfg, _panel
    _scene = load_scene(SCENE)
    _spaces = {k: GenomeSpace.from_scene(_scene, shifts=k) for k in range(1, MAX_SHIFTS + 1)}
    _acfg, _panel = acfg, panel


def _stream(*key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([BENCH_SEED, *key]))


def king_of_the_hill(space, rater, matches: int, rng: np.random.Generator, panel: int = 1):
    """`matches + 1` random genomes and `matches` challenges of the holder, each decided by `panel`
    votes merged as a run merges its raters' (`votes.aggregate`): (targets, U, genomes, winners, losers,
    clearly (rows and flags of every vote), holders after each match). Targets split equally, like
    generation 0 (target sequences for several shifts)."""
    n = matches + 1
    targets = sequences.initial_sequences(space.n_targets, space.n_shifts, n, rng, space.repeat_targets)
    U = space.random_unit(n, rng)
    genomes = [space.decode(t, u) for t, u in zip(targets, U)]
    rater.losses(genomes)
    holder, winners, losers, clearly, holders = 0, [], [], [], []
    for challenger in range(1, n):
        left, right = (holder, challenger) if rng.random() < 0.5 else (challenger, holder)
        codes = [rater.compare(genomes[left], genomes[right], rng) for _ in range(panel)]
        for code in codes:
            win, lose = (left, right) if code.startswith("A") else (right, left)
            winners.append(win), losers.append(lose), clearly.append(code.endswith("-1"))
        ballot = [Vote("koth", 0, 1, challenger, left, right, f"rater-{k}", c) for k, c in enumerate(codes)]
        holder = aggregate(ballot, rng).winner  # draws only on a tie, which one vote never is
        holders.append(holder)
    return targets, U, genomes, winners, losers, clearly, holders


def mean_reading(targets, fitness, n_targets):
    """The target draw as it was before: g_j the MEAN fitness of the individuals with target j."""
    t, f = np.asarray(targets, dtype=np.int64), np.asarray(fitness, float)
    counts = np.bincount(t, minlength=n_targets)
    g = np.divide(np.bincount(t, weights=f, minlength=n_targets), counts, out=np.zeros(n_targets), where=counts > 0)
    return g / g.sum()


@contextlib.contextmanager
def target_draw(probabilities):
    """Run the paper engine with another target-draw reading (this process only)."""
    saved = iga.target_probabilities
    iga.target_probabilities = probabilities
    try:
        yield
    finally:
        iga.target_probabilities = saved


def ideal_targets(space, ideal_index: int):
    """The targets of ideal `ideal_index`: the scene's targets in turn; for K shifts, its valid target
    sequences in turn (the crossing's 6 orders of two of its 3 targets)."""
    if space.n_shifts == 1:
        return ideal_index % space.n_targets
    combos = sequences.combinations(space.n_targets, space.n_shifts, space.repeat_targets)
    return tuple(combos[ideal_index % len(combos)])


def run_case(task: tuple) -> dict:
    model_name, error_rate, ideal_index, seed_index, shifts = task
    scene, space, cfg = _scene, _spaces[shifts], IGAConfig()
    ideal = random_ideal(scene, ideal_targets(space, ideal_index), _stream(ideal_index, *([shifts] * (shifts > 1)))).genome
    run_seed = 1000 * ideal_index + seed_index
    out = {"ideal": ideal_index, "scale": None}
    gens = [c // (cfg.population - 1) for c in CHECKPOINTS]
    for name in ("paper", "assisted"):
        rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
        engine = (_timed(evolution.AssistedEngine(scene, space, _acfg)) if name == "assisted"
                  else evolution.PaperEngine(space))
        sim = simulate(scene, rater, cfg, run_seed, engine=engine, raters=_panel)
        assert sim.comparisons == VOTES, sim.comparisons
        out[name] = _record(sim, gens, ideal)
        if name == "assisted":
            out["seconds"] = engine.seconds
        out["scale"] = rater.scale_deg
    with target_draw(mean_reading):
        rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
        sim = simulate(scene, rater, cfg, run_seed, engine=evolution.PaperEngine(space), raters=_panel)
        out["paper_mean"] = _record(sim, gens, ideal)
    rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
    targets, U, genomes, winners, losers, clearly, holders = king_of_the_hill(
        space, rater, VOTES, _stream(ideal_index, seed_index, 1), _panel)
    losses = rater.losses(genomes)
    features = assisted.Features(scene, space, _acfg.feature_fps)(targets, U)
    koth, model_pick, search = [], [], []
    for c in CHECKPOINTS:
        v = c * _panel  # every vote of the first c matches
        model = assisted.fit_model(features[: c + 1], targets[: c + 1], winners[:v], losers[:v], clearly[:v], _acfg,
                                   space.n_targets)
        koth.append(float(losses[holders[c - 1]]))
        model_pick.append(float(losses[assisted.pick(model)]))
        search.append(float(losses[: c + 1].min()))
    out["random"] = {"pick": koth, "model_pick": model_pick, "search": search,
                     "in_order": genomes[holders[-1]].targets == ideal.targets,
                     "model_in_order": genomes[assisted.pick(model)].targets == ideal.targets}
    return out


def _record(sim, gens, ideal) -> dict:
    """The answer's and the best shown clip's loss at each checkpoint, the share of bred individuals
    (generations 2-10) that look at the ideal's target (its targets in order, for a sequence), and
    whether the final answer does."""
    return {"pick": [sim.records[g - 1].answer_loss_deg for g in gens],
            "search": [float(sim.best_true_loss_deg[g - 1]) for g in gens],
            "right_target": float(np.mean([[x.targets == ideal.targets for x in r.genomes] for r in sim.records[1:]])),
            "in_order": sim.genome(sim.records[-1].answer.id).targets == ideal.targets}


class _timed:
    """Wraps an engine: seconds spent in model fitting + breeding per generation."""

    def __init__(self, engine):
        self.engine, self.seconds, self.space = engine, [], engine.space

    def next_generation(self, *args):
        t, cpu = time.perf_counter(), time.process_time()
        self.engine._models.pop(tuple(args[3]), None)  # time the fit too, not only breeding from a cached model
        members = self.engine.next_generation(*args)
        self.seconds.append((time.perf_counter() - t, time.process_time() - cpu))
        return members

    def answer(self, *args):
        return self.engine.answer(*args)


def _unit() -> str:
    """What the checkpoints count: votes, or matches when every match takes a panel's votes."""
    return "votes" if _panel == 1 else f"matches ({_panel} votes each)"


def clustered_se(x, clusters) -> float:
    """Standard error of the mean of `x` over cases clustered by ideal (cluster-robust, CR1)."""
    x, clusters = np.asarray(x, dtype=float), np.asarray(clusters)
    groups = np.unique(clusters)
    if len(groups) < 2:
        return float("nan")
    sums = np.array([np.sum(x[clusters == c] - x.mean()) for c in groups])
    return float(np.sqrt(np.sum(sums ** 2) * len(groups) / (len(groups) - 1)) / x.size)


def fresh_vote(loss_engine, loss_other, scale) -> np.ndarray:
    """P(one fresh vote prefers the engine's answer) per case (a tie is a coin flip)."""
    gap = np.asarray(loss_other) - np.asarray(loss_engine)
    p_err = np.array([error_probability(g, s) for g, s in zip(gap, scale)])
    return np.where(gap > 0, 1 - p_err, np.where(gap < 0, p_err, 0.5))


def compare(rows, engine_key, other_key) -> dict:
    """Paired comparison of the final answers (70 votes): engine vs other."""
    a = np.array([_get(r, engine_key)[-1] for r in rows])
    b = np.array([_get(r, other_key)[-1] for r in rows])
    ideals = [r["ideal"] for r in rows]
    gap = b - a
    pref = fresh_vote(a, b, [r["scale"] for r in rows])
    return {"beats": np.mean(a < b), "beats_se": clustered_se(a < b, ideals), "ties": np.mean(a == b),
            "median_gap": np.median(gap), "mean_gap": gap.mean(), "gap_se": clustered_se(gap, ideals),
            "fresh": pref.mean(), "fresh_se": clustered_se(pref, ideals)}


def _get(row, key):
    method, field = key
    return row[method][field]


def report(rows, model_name, error_rate, shifts: int = 1) -> dict:
    """Print one (rater model, error rate, shifts) block; return the figures the goals need."""
    tag = "  (realistic)" if error_rate == REALISTIC else ""
    sequence = "" if shifts == 1 else f", {shifts} gaze shifts"
    print(f"\nrater {model_name}, error_rate {error_rate:g}{tag}{sequence}: {len(rows)} cases")
    print(f"  {'method':<44}{'search: median best shown':>27}{'pick: q1':>10}{'median':>8}{'q3':>7}")
    lines = (("paper engine (answer: last champion)", ("paper", "search"), ("paper", "pick")),
             ("paper engine, mean reading (before)", ("paper_mean", "search"), ("paper_mean", "pick")),
             ("assisted engine (answer: model's best)", ("assisted", "search"), ("assisted", "pick")),
             ("random search, king of the hill", ("random", "search"), ("random", "pick")),
             ("random search, assisted model's pick", ("random", "search"), ("random", "model_pick")))
    for label, search, pick in lines:
        s = np.median([_get(r, search)[-1] for r in rows])
        q1, med, q3 = np.percentile([_get(r, pick)[-1] for r in rows], [25, 50, 75])
        print(f"  {label:<44}{s:>27.2f}{q1:>10.2f}{med:>8.2f}{q3:>7.2f}")
    share = "; ".join(f"{m} {100 * np.mean([r[m]['right_target'] for r in rows]):.0f}%"
                      for m in ("paper", "paper_mean", "assisted"))
    print(f"  bred individuals (generations 2-10) looking at the ideal's target{'s in order' * (shifts > 1)}: {share}")
    if shifts > 1:
        order = "; ".join(f"{label} {100 * np.mean([_get(r, key) for r in rows]):.0f}%" for label, key in (
            ("paper", ("paper", "in_order")), ("assisted", ("assisted", "in_order")),
            ("random, king of the hill", ("random", "in_order")), ("random, model's pick", ("random", "model_in_order"))))
        print(f"  answers with the ideal's targets in order: {order}")
    out = {}
    pairs = (("search: paper vs random (oracle vs oracle)", ("paper", "search"), ("random", "search"), "search_paper"),
             ("search: assisted vs random (oracle vs oracle)", ("assisted", "search"), ("random", "search"), "search_assisted"),
             ("pick: paper vs random, both king of the hill", ("paper", "pick"), ("random", "pick"), "paper"),
             ("pick: paper, mean reading (before) vs random", ("paper_mean", "pick"), ("random", "pick"), "paper_mean"),
             ("pick: paper, sum vs mean reading", ("paper", "pick"), ("paper_mean", "pick"), "sum_vs_mean"),
             ("pick: assisted vs random, both the model's pick", ("assisted", "pick"), ("random", "model_pick"), "assisted"),
             ("pick: assisted vs paper", ("assisted", "pick"), ("paper", "pick"), "assisted_vs_paper"))
    print(f"  {'paired, 70 ' + _unit():<50}{'beats':>12}{'ties':>6}{'gap: median':>13}{'mean +- s.e.':>15}{'fresh vote':>14}")
    for label, a, b, key in pairs:
        c = compare(rows, a, b)
        out[key] = c
        print(f"  {label:<50}{100 * c['beats']:>6.0f}% +-{100 * c['beats_se']:<3.0f}{100 * c['ties']:>5.0f}%"
              f"{c['median_gap']:>+13.2f}{c['mean_gap']:>+9.2f} +-{c['gap_se']:<4.2f}"
              f"{100 * c['fresh']:>8.0f}% +-{100 * c['fresh_se']:.0f}")
    print(f"  answer's median loss after {', '.join(map(str, CHECKPOINTS))} {_unit()}:")
    curves = {}
    for label, key in (("paper", ("paper", "pick")), ("paper, mean reading", ("paper_mean", "pick")),
                       ("assisted", ("assisted", "pick")),
                       ("random, king of the hill", ("random", "pick")),
                       ("random, model's pick", ("random", "model_pick"))):
        med = np.median([_get(r, key) for r in rows], axis=0)
        curves[label] = med
        print(f"    {label:<28}" + "".join(f"{v:>8.2f}" for v in med))
    out["curves"] = curves
    return out


def plot(results: dict, path: Path) -> Path:
    """Median loss of the answer against votes spent: one panel per (rater model, shifts, error rate)."""
    from matplotlib.figure import Figure

    raters = list(dict.fromkeys((m, k) for m, _, k in results))
    noises = list(dict.fromkeys(e for _, e, _ in results))
    fig = Figure(figsize=(3.6 * len(noises), 2.9 * len(raters)), dpi=72)
    axes = fig.subplots(len(raters), len(noises), squeeze=False)
    for (m, e, k), r in results.items():
        ax = axes[raters.index((m, k))][noises.index(e)]
        for label, med in r["curves"].items():
            ax.plot(CHECKPOINTS, med, "-o", ms=3, label=label)
        ax.set(title=f"rater {m}, error rate {e:g}{f', {k} shifts' if k > 1 else ''}", xticks=CHECKPOINTS)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(_unit())
    for row in axes:
        row[0].set_ylabel("median loss of answer (deg)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def goals(results: dict) -> None:
    print("\ngoals (error rate 0.2 unless noted, each rater model):")
    for (model_name, e, shifts), r in results.items():
        a = r["assisted"]
        if shifts > 1:  # gaze sequences: a noiseless goal; at 0.2 the figures are reported, not judged
            if e == 0:
                print(f"  rater {model_name:<7} {'MET    ' if a['beats'] >= 0.8 else 'NOT MET'} noiseless, {shifts} shifts: "
                      f"assisted beats random search (same pick) >= 80%: {100 * a['beats']:.0f}%")
            continue
        if e == REALISTIC:
            paper70 = r["curves"]["paper"][-1]
            assisted35 = r["curves"]["assisted"][CHECKPOINTS.index(35)]
            checks = [(f"assisted beats random search (same pick) >= 65%: {100 * a['beats']:.0f}%", a["beats"] >= 0.65),
                      (f"paired mean gap >= 1 deg: {a['mean_gap']:+.2f}", a["mean_gap"] >= 1.0),
                      (f"fresh-vote preference >= 60%: {100 * a['fresh']:.0f}%", a["fresh"] >= 0.6),
                      (f"assisted at 35 {_unit()} {assisted35:.2f} <= paper at 70: {paper70:.2f}", assisted35 <= paper70)]
        else:
            checks = [(f"noiseless: assisted beats random search >= 85%: {100 * a['beats']:.0f}%", a["beats"] >= 0.85)]
        for text, ok in checks:
            print(f"  rater {model_name:<7} {'MET    ' if ok else 'NOT MET'} {text}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--ideals", type=int, default=60, help="hidden ideals (default 60, targets in turn)")
    p.add_argument("--seeds", type=int, default=2, help="run seeds per ideal (default 2)")
    p.add_argument("--quick", action="store_true", help="15 ideals x 2 seeds, for development")
    p.add_argument("--noise", type=float, nargs="+", default=list(NOISE_LEVELS), help="error rates")
    p.add_argument("--raters", nargs="+", default=list(RATER_MODELS), choices=RATER_MODELS)
    p.add_argument("--panel", type=int, default=1,
                   help="votes a match (raters of one taste, each with noise of its own; default 1)")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument("--plot", type=Path, default=ROOT / "renders" / "bench-iga.png", help="PNG of loss vs votes")
    p.add_argument("--assisted", nargs="*", default=[], metavar="KEY=VALUE",
                   help="assisted engine settings to try (AssistedConfig fields), e.g. candidates=48")
    p.add_argument("--shifts", type=int, nargs="+", default=[1, 2], choices=range(1, MAX_SHIFTS + 1),
                   help="gaze shifts a clip (ideals are sequences of as many; default 1 2)")
    args = p.parse_args(argv)
    ideals = 15 if args.quick else args.ideals
    acfg = _parse_assisted(args.assisted)
    votes = f"{VOTES} votes" if args.panel == 1 else f"{VOTES} matches x {args.panel} votes"
    print(f"bench-iga: {ideals} ideals x {args.seeds} seeds = {ideals * args.seeds} cases per rater and error "
          f"rate, {votes} per method, scene {SCENE.name}\nassisted engine: {acfg}")
    if args.shifts != [1]:
        print(f"gaze shifts a clip: {' and '.join(map(str, args.shifts))} (each its own cases)")
    t0 = time.perf_counter()
    blocks = [(m, e, k) for k in args.shifts for m in args.raters for e in args.noise]
    tasks = [(m, e, i, s, k) for m, e, k in blocks for i in range(ideals) for s in range(args.seeds)]
    if args.panel < 1:
        raise SystemExit("--panel: at least 1 vote a match")
    _init(acfg, args.panel)  # this process's labels; the workers get the same from the pool's initializer
    with multiprocessing.Pool(args.workers, initializer=_init, initargs=(acfg, args.panel)) as pool:
        rows = pool.map(run_case, tasks, chunksize=4)
    n = ideals * args.seeds
    results = {}
    for b, (m, e, k) in enumerate(blocks):
        results[(m, e, k)] = report(rows[b * n:(b + 1) * n], m, e, k)
    for shifts in args.shifts:
        seconds = np.concatenate([r["seconds"] for r, t in zip(rows, tasks) if t[4] == shifts])
        for k, clock in enumerate(("wall clock", "CPU time of the process")):
            print(f"{'' if k else chr(10)}assisted engine{f', {shifts} shifts' if shifts > 1 else ''}, model fit + "
                  f"breeding per generation ({clock}): median "
                  f"{1000 * np.median(seconds[:, k]):.0f} ms, 95th percentile {1000 * np.percentile(seconds[:, k], 95):.0f} ms, "
                  f"max {1000 * seconds[:, k].max():.0f} ms (goal < 1 s)")
    goals(results)
    print(f"\nplot: {plot(results, args.plot)}; {time.perf_counter() - t0:.0f} s")
    return 0


def _parse_assisted(items) -> assisted.AssistedConfig:
    cfg = assisted.AssistedConfig()
    changes = {}
    for item in items:
        key, _, value = item.partition("=")
        if key not in {f.name for f in dataclasses.fields(cfg)}:
            raise SystemExit(f"--assisted: unknown setting {key!r}")
        default = getattr(cfg, key)
        changes[key] = (tuple(float(v) for v in value.split(",")) if isinstance(default, tuple)
                        else float(value) if default is None else type(default)(value))
    return dataclasses.replace(cfg, **changes) if changes else cfg


if __name__ == "__main__":
    sys.exit(main())
