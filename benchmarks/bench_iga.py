"""How well do the engines use the votes: the paper's IGA, the assisted engine and random search, 70 votes
each, against the information limit (an engine that knows the simulated rater, `true_model.py`).

Two simulated raters of different taste. Run: `make bench-iga` (the first 20 held-out ideals; it writes its output
into the marked section of benchmarks/README.md), or `.venv/bin/python benchmarks/bench_iga.py --quick`
while developing (15 ideals). Not a test: it prints tables and writes a plot.

Cases (`--cases`): `tuning` is ideals 0-59 with run seed 0, where every variant of
`bench_iga_variants.md` is chosen; `held-out` (the default) is ideals 60-179 with run seeds 1-2, where
the figures are reported. `--ideals` / `--seeds` take the first so many of the set. An ideal is a random
valid genome whose head or eyes visibly move (`rater.random_ideal`, targets in turn), for each rater model (`curves`: the RMS
of the gaze curves; `terms`: onset/offset timing, how far the gaze turns, head vs eye share, chest;
both add the same wrong-target penalty; `gazeiga.ga.rater`) and each error rate (0, 0.2). Every
case plays these methods with the same rater (same ideal, same noise model):

- paper: `gazeiga.ga.simulate` with the paper engine for 10 generations (10 x 7 = 70 votes);
- paper, mean reading: the same engine with the target draw's g_j the MEAN fitness per target, as it
  was before this benchmark was rewritten (the before/after of that change);
- assisted: the same with `--engine assisted`;
- random search: 71 fresh random genomes (targets split equally, like generation 0) played king of
  the hill: the first holds, each of the other 70 challenges the holder once (sides drawn at random);
- the limit: `true_model.TrueModelEngine`, which knows the rater's loss model, noise and "clearly"
  threshold and the prior over ideals (importance sampling over `--prior-draws` draws of that prior
  with the exact 4-level likelihood): 2 clips of lowest posterior expected loss and 6 Thompson samples
  a generation, in the same knockout; its answer is the shown clip of lowest posterior expected loss.
  The same true-model pick is also applied to the assisted engine's and random search's own votes,
  and so is the assisted model's best `mean - 0.5 sd` (`WARY_PICK_SD`), an alternative pick.

Measured per method (losses in degrees: the rater's true loss, which a person would not know):
- search: the loss of the best clip the method SHOWED (an oracle's pick, oracle vs oracle);
- pick: the loss of the answer it returns. Random search is given the SAME pick rule as the engine
  it is compared with: king of the hill (the final holder) for the paper engine, whose answer is its
  last champion; the assisted engine's model (fit on random search's 70 votes, best mean among its
  71 clips) for the assisted engine;
- against random search: how often the engine's answer has the lower loss, the paired loss gap
  (random search minus engine: positive favours the engine; median, mean +- s.e.), and the
  probability that one fresh vote of the same rater prefers the engine's answer;
- share of the limit's gain over random search (means): search `(random - engine) / (random - limit)`
  of the best clip shown; answer: the same of the returned answer, random search with the assisted
  model's pick; and the pick's own gap: its answer minus the true-model pick on the SAME votes;
- the answer's loss after 14, 21, 35, 49 and 70 votes (generations 2, 3, 5, 7, 10; random search
  after as many challenges), as a table and a plot (`--plot`, a PNG; the path is printed).
Standard errors are clustered by ideal (the seeds of one ideal are not independent), CR1.

Timing: the assisted engine's model fit plus breeding per generation, in the benchmark's own runs
(one BLAS thread per worker process; the goal is < 1 s). `--assisted KEY=VALUE ...` tries other
`AssistedConfig` settings (with `--variant-only`, the assisted engine alone: its pick, search and
pick gap, quickly); the variants tried are in `bench_iga_variants.md`, with the case set of each figure. `--panel K`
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
import dataclasses  # noqa: E402
import multiprocessing  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gazeiga.anim.genome import MAX_SHIFTS  # noqa: E402
from gazeiga.anim.placed import place  # noqa: E402
from gazeiga.formats.scene_toml import load_scene  # noqa: E402
from gazeiga.ga import assisted, evolution, sequences  # noqa: E402
from gazeiga.ga import operators as iga  # noqa: E402
from gazeiga.ga.config import IGAConfig  # noqa: E402
from gazeiga.ga.rater import RATER_MODELS, SimulatedRater, error_probability, random_ideal  # noqa: E402
from gazeiga.ga.simulate import simulate  # noqa: E402
from gazeiga.ga.space import GenomeSpace  # noqa: E402
from gazeiga.ga.votes import Vote, aggregate, vote_result  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
import quorum_policies  # noqa: E402
import true_model  # noqa: E402

SCENE = ROOT / "scenes" / "crossing.toml"
BENCH_SEED = 20240501
VOTES = 70
CHECKPOINTS = (14, 21, 35, 49, 70)      # votes: after generations 2, 3, 5, 7, 10
NOISE_LEVELS = (0.0, 0.2)
REALISTIC = 0.2
METHODS = ("paper", "paper_mean", "assisted", "random", "limit")
# Tuning and held-out cases: (first ideal, how many at most, run seed indices). Every variant in
# bench_iga_variants.md was chosen on the tuning cases; `make bench-iga` reports held-out ones.
CASE_SETS = {"tuning": (0, 60, (0,)), "held-out": (60, 120, (1, 2))}
PRIOR_DRAWS = 20000   # the true-model engine's prior draws (the audit used 30,000)
WARY_PICK_SD = 0.5    # the alternative pick reported beside the assisted answer: best mean - 0.5 sd

_scene = _space = _prior = _measure = None
_acfg = assisted.AssistedConfig()
_panel = 1
_rules = None   # --quorums: ({label: Quorum}, engines)


def _init(acfg, panel, prior=None, measure=None, rules=None) -> None:
    global _scene, _space, _acfg, _panel, _prior, _measure, _rules
    _scene = place(load_scene(SCENE))
    _space = GenomeSpace.from_scene(_scene)
    _acfg, _panel = acfg, panel
    _prior, _measure, _rules = prior, measure, rules


def run_quorums(task: tuple) -> dict:
    """One case of `--quorums` (`quorum_policies`): the engines with every quorum policy."""
    rules, engines = _rules
    return quorum_policies.run_quorum_case(task, _scene, _space, _stream, _acfg, rules, engines)


def main_quorums(args, tasks, n, t0) -> None:
    """`--quorums`: the quorum policies' tables and issue 29's goals."""
    rules = (quorum_policies.parse_rules(args.quorum_rules), args.quorum_engines)
    with multiprocessing.Pool(args.workers, initializer=_init, initargs=(_acfg, 1, None, None, rules)) as pool:
        rows = pool.map(run_quorums, tasks, chunksize=1)
    results = {}
    for k, (m, e) in enumerate((m, e) for m in args.raters for e in args.noise):
        results[(m, e)] = quorum_policies.report_quorums(rows[k * n:(k + 1) * n], m, e, clustered_se)
    quorum_policies.quorum_goals(results)
    print(f"\n{time.perf_counter() - t0:.0f} s, load average at the end {os.getloadavg()[0]:.1f}")


def _stream(*key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([BENCH_SEED, *key]))


def king_of_the_hill(space, rater, matches: int, rng: np.random.Generator, panel: int = 1):
    """`matches + 1` random genomes and `matches` challenges of the holder, each decided by `panel`
    votes merged as a run merges its raters' (`votes.aggregate`): (targets, U, genomes, winners, losers,
    clearly (rows and flags of every vote), holders after each match). Targets split equally, like
    generation 0 (target sequences, for several gaze shifts)."""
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


def mean_reading(pool: iga.Pool, parents, rng):
    """The target rule as it was before (an `operators.Mating` target rule): Pr^j from g_j the MEAN fitness of
    the individuals with target j (one gaze shift: `pool.targets (n, 1)`; returns `(k, 1)`)."""
    n_targets = pool.n_targets
    t, f = np.asarray(pool.targets, dtype=np.int64)[:, 0], np.asarray(pool.fitness, float)
    counts = np.bincount(t, minlength=n_targets)
    g = np.divide(np.bincount(t, weights=f, minlength=n_targets), counts, out=np.zeros(n_targets), where=counts > 0)
    return iga.draw_targets(g / g.sum(), len(parents), rng)[:, None]


def run_variant(task: tuple) -> dict:
    """The assisted engine alone on one case (`--variant-only`): its answer's and best shown clip's
    loss after 70 votes, and the true-model pick's on the same votes."""
    model_name, error_rate, ideal_index, seed_index = task
    scene, space = _scene, _space
    ideal = random_ideal(scene, ideal_index % space.n_targets, _stream(ideal_index)).genome
    rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
    engine = _timed(evolution.AssistedEngine(scene, space, _acfg))
    sim = simulate(scene, rater, IGAConfig(), 1000 * ideal_index + seed_index, engine=engine, raters=_panel)
    return {"ideal": ideal_index, "pick": sim.records[-1].answer_loss_deg, "search": float(sim.best_true_loss_deg[-1]),
            "true_pick": _true_pick_loss(rater, sim.records)[0], "seconds": engine.seconds}


def report_variant(rows, model_name, error_rate) -> None:
    pick, search, true = (np.array([r[k] for r in rows]) for k in ("pick", "search", "true_pick"))
    ideals = [r["ideal"] for r in rows]
    print(f"rater {model_name}, error_rate {error_rate:g}: {len(rows)} cases, assisted engine after 70 {_unit()}: "
          f"pick mean {pick.mean():.2f} / median {np.median(pick):.2f}; search mean {search.mean():.2f} / median "
          f"{np.median(search):.2f}; pick - true-model pick on the same votes {np.mean(pick - true):+.2f} +- "
          f"{clustered_se(pick - true, ideals):.2f}")


def _play_engines(out: dict, scene, space, ideal, model_name: str, error_rate: float, run_seed: int, gens: list):
    """The paper and assisted engines on one case, into `out`; returns the assisted engine, its run and rater."""
    cfg = IGAConfig()
    for name in ("paper", "assisted"):
        rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
        engine = (_timed(evolution.AssistedEngine(scene, space, _acfg)) if name == "assisted"
                  else evolution.PaperEngine(space))
        sim = simulate(scene, rater, cfg, run_seed, engine=engine, raters=_panel)
        assert sim.comparisons == VOTES, sim.comparisons
        out[name] = _record(sim, gens, ideal)
        out["scale"] = rater.scale_deg
    out["seconds"] = engine.seconds
    return engine, sim, rater


def _random_search(scene, space, rater, stream) -> tuple:
    """Random search's king of the hill over VOTES matches: (its record {"pick", "model_pick", "search"} at
    the CHECKPOINTS, the genomes shown, the votes (winners, losers, clearly), the holders, the last model)."""
    targets, U, genomes, winners, losers, clearly, holders = king_of_the_hill(space, rater, VOTES, stream, _panel)
    losses = rater.losses(genomes)
    features = assisted.Features.for_config(scene, space, _acfg)(targets, U)
    koth, model_pick, search = [], [], []
    for c in CHECKPOINTS:
        v = c * _panel  # every vote of the first c matches
        model = assisted.fit_model(features[: c + 1], targets[: c + 1], winners[:v], losers[:v], clearly[:v], _acfg,
                                   space.n_targets)
        koth.append(float(losses[holders[c - 1]]))
        model_pick.append(float(losses[assisted.pick(model, _acfg.pick_sd)]))
        search.append(float(losses[: c + 1].min()))
    record = {"pick": koth, "model_pick": model_pick, "search": search}
    return record, genomes, (winners, losers, clearly), holders, model


def run_case(task: tuple) -> dict:
    model_name, error_rate, ideal_index, seed_index = task
    scene, space, cfg = _scene, _space, IGAConfig()
    ideal = random_ideal(scene, ideal_index % space.n_targets, _stream(ideal_index)).genome
    run_seed = 1000 * ideal_index + seed_index
    out = {"ideal": ideal_index, "scale": None}
    gens = [c // (cfg.population - 1) for c in CHECKPOINTS]
    engine, sim, rater = _play_engines(out, scene, space, ideal, model_name, error_rate, run_seed, gens)
    out["assisted"]["true_pick"] = _true_pick_loss(rater, sim.records)
    out["assisted"]["wary_pick"] = [_wary_pick_loss(engine.engine, sim, rater)]
    rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
    t = time.perf_counter()
    limit = true_model.TrueModelEngine(true_model.TrueModel(rater, _prior, _measure), space)
    out["limit"] = _record(simulate(scene, rater, cfg, run_seed, engine=limit, raters=_panel), gens, ideal)
    out["limit_seconds"] = time.perf_counter() - t
    rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
    sim = simulate(scene, rater, cfg, run_seed, engine=evolution.PaperEngine(space, mean_reading), raters=_panel)
    out["paper_mean"] = _record(sim, gens, ideal)
    rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
    out["random"], genomes, votes, _, _ = _random_search(scene, space, rater, _stream(ideal_index, seed_index, 1))
    true_pick = true_model.true_pick(true_model.TrueModel(rater, _prior, _measure), genomes, *votes)
    out["random"]["true_pick"] = [float(rater.losses(genomes)[true_pick])]
    return out


def _wary_pick_loss(engine, sim, rater) -> float:
    """True loss of the assisted engine's final model's pick with `pick_sd = WARY_PICK_SD` (the same
    clips and votes as its answer: only the pick differs)."""
    ids, _, _, model = engine._models[max(engine._models, key=len)]  # the model of the whole run
    return float(rater.loss(sim.genome(ids[assisted.pick(model, WARY_PICK_SD)])))


def _true_pick_loss(rater, records) -> list:
    """[true loss of the true-model pick] among the clips a simulated run showed, given its votes (every
    rater's vote of a match, when a match had a panel's)."""
    genomes, at = [], {}
    for rec in records:
        for i, g in zip(rec.ids.tolist(), rec.genomes):
            if i not in at:
                at[i] = len(genomes)
                genomes.append(g)
    winners, losers, clearly = [], [], []
    for rec in records:
        for k, result in enumerate(rec.results):
            for code in rec.votes[k * _panel:(k + 1) * _panel]:
                v = vote_result(result.match, code)
                winners.append(at[v.winner]), losers.append(at[v.loser]), clearly.append(v.clearly)
    row = true_model.true_pick(true_model.TrueModel(rater, _prior, _measure), genomes, winners, losers, clearly)
    return [float(rater.loss(genomes[row]))]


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


def report(rows, model_name, error_rate) -> dict:
    """Print one (rater model, error rate) block; return the figures the goals need."""
    tag = "  (realistic)" if error_rate == REALISTIC else ""
    print(f"\nrater {model_name}, error_rate {error_rate:g}{tag}: {len(rows)} cases")
    print(f"  {'method':<44}{'search: median best shown':>27}{'pick: q1':>10}{'median':>8}{'q3':>7}")
    lines = (("paper engine (answer: last champion)", ("paper", "search"), ("paper", "pick")),
             ("paper engine, mean reading (before)", ("paper_mean", "search"), ("paper_mean", "pick")),
             ("assisted engine (answer: model's best)", ("assisted", "search"), ("assisted", "pick")),
             ("random search, king of the hill", ("random", "search"), ("random", "pick")),
             ("random search, assisted model's pick", ("random", "search"), ("random", "model_pick")),
             ("true-model engine (the limit; its own pick)", ("limit", "search"), ("limit", "pick")),
             ("assisted's clips and votes, true-model pick", ("assisted", "search"), ("assisted", "true_pick")),
             (f"assisted's clips and votes, mean - {WARY_PICK_SD:g} sd pick", ("assisted", "search"), ("assisted", "wary_pick")),
             ("random search's votes, true-model pick", ("random", "search"), ("random", "true_pick")))
    for label, search, pick in lines:
        s = np.median([_get(r, search)[-1] for r in rows])
        q1, med, q3 = np.percentile([_get(r, pick)[-1] for r in rows], [25, 50, 75])
        print(f"  {label:<44}{s:>27.2f}{q1:>10.2f}{med:>8.2f}{q3:>7.2f}")
    share = "; ".join(f"{m} {100 * np.mean([r[m]['right_target'] for r in rows]):.0f}%"
                      for m in ("paper", "paper_mean", "assisted"))
    print(f"  bred individuals (generations 2-10) looking at the ideal's target: {share}")
    out = {}
    pairs = (("search: paper vs random (oracle vs oracle)", ("paper", "search"), ("random", "search"), "search_paper"),
             ("search: assisted vs random (oracle vs oracle)", ("assisted", "search"), ("random", "search"), "search_assisted"),
             ("pick: paper vs random, both king of the hill", ("paper", "pick"), ("random", "pick"), "paper"),
             ("pick: paper, mean reading (before) vs random", ("paper_mean", "pick"), ("random", "pick"), "paper_mean"),
             ("pick: paper, sum vs mean reading", ("paper", "pick"), ("paper_mean", "pick"), "sum_vs_mean"),
             ("pick: assisted vs random, both the model's pick", ("assisted", "pick"), ("random", "model_pick"), "assisted"),
             ("pick: assisted vs paper", ("assisted", "pick"), ("paper", "pick"), "assisted_vs_paper"),
             ("limit (own pick) vs random (model's pick)", ("limit", "pick"), ("random", "model_pick"), "limit"),
             ("search: limit vs random (oracle vs oracle)", ("limit", "search"), ("random", "search"), "search_limit"),
             ("same votes: true-model pick vs assisted pick", ("assisted", "true_pick"), ("assisted", "pick"), "pick_assisted"),
             (f"same votes: mean - {WARY_PICK_SD:g} sd pick vs assisted pick", ("assisted", "wary_pick"), ("assisted", "pick"), "pick_wary"),
             ("same votes: true-model vs model pick (random)", ("random", "true_pick"), ("random", "model_pick"), "pick_random"))
    print(f"  {'paired, 70 ' + _unit():<50}{'beats':>12}{'ties':>6}{'gap: median':>13}{'mean +- s.e.':>15}{'fresh vote':>14}")
    for label, a, b, key in pairs:
        c = compare(rows, a, b)
        out[key] = c
        print(f"  {label:<50}{100 * c['beats']:>6.0f}% +-{100 * c['beats_se']:<3.0f}{100 * c['ties']:>5.0f}%"
              f"{c['median_gap']:>+13.2f}{c['mean_gap']:>+9.2f} +-{c['gap_se']:<4.2f}"
              f"{100 * c['fresh']:>8.0f}% +-{100 * c['fresh_se']:.0f}")
    out["shares"] = limit_shares(rows)
    print(f"  {'share of the limit`s gain over random search (means)':<50}{'search':>10}{'answer':>10}"
          f"{'pick: own - true-model pick, same votes':>42}")
    for label, share in out["shares"].items():
        pick = "" if share["pick_gap"] is None else f"{share['pick_gap']:+.2f} +- {share['pick_gap_se']:.2f}"
        print(f"  {label:<50}{100 * share['search']:>9.0f}%{100 * share['answer']:>9.0f}%{pick:>42}")
    print(f"  answer's median loss after {', '.join(map(str, CHECKPOINTS))} {_unit()}:")
    curves = {}
    for label, key in (("paper", ("paper", "pick")), ("paper, mean reading", ("paper_mean", "pick")),
                       ("assisted", ("assisted", "pick")),
                       ("random, king of the hill", ("random", "pick")),
                       ("random, model's pick", ("random", "model_pick")),
                       ("true-model engine", ("limit", "pick"))):
        med = np.median([_get(r, key) for r in rows], axis=0)
        curves[label] = med
        print(f"    {label:<28}" + "".join(f"{v:>8.2f}" for v in med))
    out["curves"] = curves
    return out


def limit_shares(rows) -> dict:
    """Each engine's share of the true-model engine's gain over random search (mean final losses):
    search (best clip shown, both oracles) and answer (its own pick against random search with the
    assisted model's pick); and, where known, its pick minus the true-model pick on the same votes."""
    def mean(key):
        return float(np.mean([_get(r, key)[-1] for r in rows]))

    ideals = [r["ideal"] for r in rows]
    ref_search, ref_pick = mean(("random", "search")), mean(("random", "model_pick"))
    lim_search, lim_pick = mean(("limit", "search")), mean(("limit", "pick"))
    out = {}
    for label, method in (("paper engine", "paper"), ("assisted engine", "assisted"), ("true-model engine", "limit"),
                          ("random search, assisted model's pick", "random")):
        pick = "model_pick" if method == "random" else "pick"
        gap = None
        if "true_pick" in rows[0][method]:
            gaps = [_get(r, (method, pick))[-1] - _get(r, (method, "true_pick"))[-1] for r in rows]
            gap, gap_se = float(np.mean(gaps)), clustered_se(gaps, ideals)
        out[label] = {"search": true_model.shares(lim_search, mean((method, "search")), ref_search),
                      "answer": true_model.shares(lim_pick, mean((method, pick)), ref_pick),
                      "pick_gap": gap, "pick_gap_se": gap_se if gap is not None else None}
    return out


def plot(results: dict, path: Path) -> Path:
    """Median loss of the answer against votes spent: one panel per (rater model, error rate)."""
    from matplotlib.figure import Figure

    raters = list(dict.fromkeys(m for m, _ in results))
    noises = list(dict.fromkeys(e for _, e in results))
    fig = Figure(figsize=(3.6 * len(noises), 2.9 * len(raters)), dpi=72)
    axes = fig.subplots(len(raters), len(noises), squeeze=False)
    for (m, e), r in results.items():
        ax = axes[raters.index(m)][noises.index(e)]
        for label, med in r["curves"].items():
            ax.plot(CHECKPOINTS, med, "-o", ms=3, label=label)
        ax.set(title=f"rater {m}, error rate {e:g}", xticks=CHECKPOINTS)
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
    print("\ngoals (issue 21; error rate 0.2 unless noted, each rater model):")
    for (model_name, e), r in results.items():
        a = r["assisted"]
        if e == REALISTIC:
            share, pick_gap = r["shares"]["assisted engine"], r["shares"]["assisted engine"]["pick_gap"]
            checks = [(f"pick: assisted within 0.3 deg of the true-model pick, same votes (mean): {pick_gap:+.2f}",
                       pick_gap <= 0.3),
                      (f"search: >= 75% of the limit's search gain over random search: {100 * share['search']:.0f}%",
                       share["search"] >= 0.75),
                      (f"assisted beats random search (model's pick) >= 65%: {100 * a['beats']:.0f}%", a["beats"] >= 0.65),
                      (f"paired mean gap >= 1 deg: {a['mean_gap']:+.2f}", a["mean_gap"] >= 1.0)]
        else:
            checks = [(f"noiseless: assisted beats random search >= 85%: {100 * a['beats']:.0f}%", a["beats"] >= 0.85)]
        for text, ok in checks:
            print(f"  rater {model_name:<7} {'MET    ' if ok else 'NOT MET'} {text}")


# ------------------------------------------------------------------ gaze sequences (--shifts K >= 2)

def ideal_targets(space, ideal_index: int) -> tuple:
    """The targets of ideal `ideal_index` of K shifts: the scene's valid target sequences in turn (the
    crossing's 6 orders of two of its 3 targets)."""
    combos = sequences.combinations(space.n_targets, space.n_shifts, space.repeat_targets)
    return tuple(int(j) for j in combos[ideal_index % len(combos)])


def run_sequence_case(task: tuple) -> dict:
    """One case of K-shift ideals (a sequence whose head or eyes visibly move in every shift): the paper
    and assisted engines and random search with both picks, as `run_case` plays them for one shift (the
    true-model limit has no prior over sequences and is left out), and whether each answer has the
    ideal's targets in order."""
    model_name, error_rate, ideal_index, seed_index, shifts = task
    scene, cfg = _scene, IGAConfig()
    space = GenomeSpace.from_scene(scene, shifts=shifts)
    ideal = random_ideal(scene, ideal_targets(space, ideal_index), _stream(ideal_index, shifts)).genome
    run_seed = 1000 * ideal_index + seed_index
    out = {"ideal": ideal_index, "scale": None}
    gens = [c // (cfg.population - 1) for c in CHECKPOINTS]
    _play_engines(out, scene, space, ideal, model_name, error_rate, run_seed, gens)
    rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
    out["random"], genomes, _, holders, model = _random_search(scene, space, rater,
                                                               _stream(ideal_index, seed_index, 1, shifts))
    out["random"]["in_order"] = genomes[holders[-1]].targets == ideal.targets
    out["random"]["model_in_order"] = genomes[assisted.pick(model, _acfg.pick_sd)].targets == ideal.targets
    return out


def report_sequences(rows, model_name, error_rate, shifts) -> dict:
    """Print one (rater model, error rate) block of K-shift cases; return the figures the goals need."""
    tag = "  (realistic)" if error_rate == REALISTIC else ""
    print(f"\n{shifts} gaze shifts, rater {model_name}, error_rate {error_rate:g}{tag}: {len(rows)} cases")
    print(f"  {'method':<44}{'search: median best shown':>27}{'pick: q1':>10}{'median':>8}{'q3':>7}{'in order':>10}")
    lines = (("paper engine (answer: last champion)", "paper", "pick", "in_order"),
             ("assisted engine (answer: model's best)", "assisted", "pick", "in_order"),
             ("random search, king of the hill", "random", "pick", "in_order"),
             ("random search, assisted model's pick", "random", "model_pick", "model_in_order"))
    for label, method, pick, order in lines:
        s = np.median([r[method]["search"][-1] for r in rows])
        q1, med, q3 = np.percentile([r[method][pick][-1] for r in rows], [25, 50, 75])
        share = 100 * np.mean([r[method][order] for r in rows])
        print(f"  {label:<44}{s:>27.2f}{q1:>10.2f}{med:>8.2f}{q3:>7.2f}{share:>9.0f}%")
    share = "; ".join(f"{m} {100 * np.mean([r[m]['right_target'] for r in rows]):.0f}%" for m in ("paper", "assisted"))
    print(f"  bred individuals (generations 2-10) with the ideal's targets in order: {share}")
    out = {}
    pairs = (("pick: paper vs random, both king of the hill", ("paper", "pick"), ("random", "pick"), "paper"),
             ("pick: assisted vs random, both the model's pick", ("assisted", "pick"), ("random", "model_pick"), "assisted"),
             ("pick: assisted vs paper", ("assisted", "pick"), ("paper", "pick"), "assisted_vs_paper"),
             ("search: assisted vs random (oracle vs oracle)", ("assisted", "search"), ("random", "search"), "search"))
    print(f"  {'paired, 70 ' + _unit():<50}{'beats':>12}{'ties':>6}{'gap: median':>13}{'mean +- s.e.':>15}{'fresh vote':>14}")
    for label, a, b, key in pairs:
        c = compare(rows, a, b)
        out[key] = c
        print(f"  {label:<50}{100 * c['beats']:>6.0f}% +-{100 * c['beats_se']:<3.0f}{100 * c['ties']:>5.0f}%"
              f"{c['median_gap']:>+13.2f}{c['mean_gap']:>+9.2f} +-{c['gap_se']:<4.2f}"
              f"{100 * c['fresh']:>8.0f}% +-{100 * c['fresh_se']:.0f}")
    print(f"  answer's median loss after {', '.join(map(str, CHECKPOINTS))} {_unit()}:")
    for label, key in (("paper", ("paper", "pick")), ("assisted", ("assisted", "pick")),
                       ("random, king of the hill", ("random", "pick")), ("random, model's pick", ("random", "model_pick"))):
        print(f"    {label:<28}" + "".join(f"{v:>8.2f}" for v in np.median([_get(r, key) for r in rows], axis=0)))
    return out


def sequence_goals(results: dict) -> None:
    print("\ngoals of gaze sequences (issue 20; noiseless; at error rate 0.2 the figures above are reported):")
    for (model_name, e, shifts), r in results.items():
        if e == 0:
            a = r["assisted"]["beats"]
            print(f"  rater {model_name:<7} {'MET    ' if a >= 0.8 else 'NOT MET'} {shifts} shifts: assisted beats "
                  f"random search (same pick) >= 80%: {100 * a:.0f}%")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cases", choices=list(CASE_SETS), default="held-out",
                   help="tuning: ideals 0-59, run seed 0 (where variants are chosen); held-out (default): "
                        "ideals 60-179, run seeds 1-2 (where they are reported)")
    p.add_argument("--ideals", type=int, default=None, help="hidden ideals of the set (default all: 60 / 120)")
    p.add_argument("--seeds", type=int, default=None, help="run seeds per ideal (default all of the set's: 1 / 2)")
    p.add_argument("--quick", action="store_true", help="15 ideals of the set, for development")
    p.add_argument("--noise", type=float, nargs="+", default=list(NOISE_LEVELS), help="error rates")
    p.add_argument("--raters", nargs="+", default=list(RATER_MODELS), choices=RATER_MODELS)
    p.add_argument("--panel", type=int, default=1,
                   help="votes a match (raters of one taste, each with noise of its own; default 1)")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument("--prior-draws", type=int, default=PRIOR_DRAWS, help="the true-model engine's prior draws")
    p.add_argument("--plot", type=Path, default=ROOT / "renders" / "bench-iga.png", help="PNG of loss vs votes")
    p.add_argument("--readme", action="store_true",
                   help=f"write this output into the marked section of {README.relative_to(ROOT)}")
    p.add_argument("--assisted", nargs="*", default=[], metavar="KEY=VALUE",
                   help="assisted engine settings to try (AssistedConfig fields), e.g. candidates=48")
    p.add_argument("--quorums", action="store_true",
                   help="quorum policies as methods (fixed 1, 2, 3 votes a match and auto), both engines; its "
                        "own README section")
    p.add_argument("--quorum-rules", nargs="*", default=[], metavar="KEY=VALUE,...",
                   help="with --quorums: auto rules to try beside the default, e.g. boundary=3,exponent=0.5")
    p.add_argument("--quorum-engines", nargs="+", default=list(quorum_policies.ENGINES),
                   choices=quorum_policies.ENGINES, help="with --quorums: the engines (default both)")
    p.add_argument("--variant-only", action="store_true",
                   help="only the assisted engine (with --assisted): its pick, search and pick gap, quickly")
    p.add_argument("--shifts", type=int, nargs="+", default=[1, 2], choices=range(1, MAX_SHIFTS + 1),
                   help="gaze shifts a clip: 1 (the paper's) and/or sequences, whose ideals are sequences of as "
                        "many shifts, their target orders in turn (default 1 2)")
    args = p.parse_args(argv)
    first, most, seed_set = CASE_SETS[args.cases]
    ideals = min(most, 15 if args.quick else args.ideals or most)
    seeds = seed_set[: args.seeds or len(seed_set)]
    acfg = _parse_assisted(args.assisted)
    if args.panel < 1:
        raise SystemExit("--panel: at least 1 vote a match")
    captured = _Tee(sys.stdout)
    sys.stdout = captured
    try:
        votes = f"{VOTES} votes" if args.panel == 1 else f"{VOTES} matches x {args.panel} votes"
        print(f"bench-iga: {args.cases} cases, ideals {first}-{first + ideals - 1} x run seeds "
              f"{', '.join(map(str, seeds))} = {ideals * len(seeds)} cases per rater and error rate, "
              + ("quorum policies as methods (votes a match vary), " if args.quorums else f"{votes} per method, ")
              + f"scene {SCENE.name}\nassisted engine: {acfg}\n"
              + (f"true-model engine: {args.prior_draws} prior draws; " if 1 in args.shifts and not args.quorums else "")
              + (f"gaze shifts a clip: {', '.join(map(str, args.shifts))}; " if args.shifts != [1] and not args.quorums
                 else "")
              + f"load average at the start {os.getloadavg()[0]:.1f}")
        t0 = time.perf_counter()
        tasks = [(m, e, i, s) for m in args.raters for e in args.noise for i in range(first, first + ideals) for s in seeds]
        _init(acfg, args.panel)
        if args.quorums:
            main_quorums(args, tasks, ideals * len(seeds), t0)
            return _finish(args, argv, captured)
        if args.shifts != [1] and not args.variant_only:
            sequence_blocks = [(m, e, k) for k in args.shifts if k > 1 for m in args.raters for e in args.noise]
            sequence_tasks = [(m, e, i, s, k) for m, e, k in sequence_blocks for i in range(first, first + ideals)
                              for s in seeds]
            with multiprocessing.Pool(args.workers, initializer=_init, initargs=(acfg, args.panel)) as pool:
                sequence_rows = pool.map(run_sequence_case, sequence_tasks, chunksize=2)
            if 1 not in args.shifts:
                _report_sequences(sequence_blocks, sequence_rows, ideals * len(seeds), t0)
                return 0
        measure = true_model.Measure(_scene)
        prior = true_model.draw_prior(_scene, _space, args.prior_draws, _stream(999), measure)
        with multiprocessing.Pool(args.workers, initializer=_init, initargs=(acfg, args.panel, prior, measure)) as pool:
            rows = pool.map(run_variant if args.variant_only else run_case, tasks, chunksize=2)
        n = ideals * len(seeds)
        if args.variant_only:
            for k, (m, e) in enumerate((m, e) for m in args.raters for e in args.noise):
                report_variant(rows[k * n:(k + 1) * n], m, e)
            seconds = np.concatenate([r["seconds"] for r in rows])
            print(f"fit + breed per generation: median {1000 * np.median(seconds[:, 0]):.0f} ms, max "
                  f"{1000 * seconds[:, 0].max():.0f} ms; {time.perf_counter() - t0:.0f} s")
            return 0
        results = {}
        for k, (m, e) in enumerate((m, e) for m in args.raters for e in args.noise):
            results[(m, e)] = report(rows[k * n:(k + 1) * n], m, e)
        seconds = np.concatenate([r["seconds"] for r in rows])
        for k, clock in enumerate(("wall clock", "CPU time of the process")):
            print(f"{'' if k else chr(10)}assisted engine, model fit + breeding per generation ({clock}): median "
                  f"{1000 * np.median(seconds[:, k]):.0f} ms, 95th percentile {1000 * np.percentile(seconds[:, k], 95):.0f} ms, "
                  f"max {1000 * seconds[:, k].max():.0f} ms (goal < 1 s)")
        goals(results)
        if args.shifts != [1]:
            _report_sequences(sequence_blocks, sequence_rows, n, None)
        print(f"\nplot: {plot(results, args.plot)}; {time.perf_counter() - t0:.0f} s, load average at the end "
              f"{os.getloadavg()[0]:.1f}")
    finally:
        sys.stdout = captured.stream
    return _finish(args, argv, captured)


def _finish(args, argv, captured) -> int:
    """Write the captured output into its README section (`--readme`)."""
    sys.stdout = captured.stream
    if args.readme:
        command = "make bench-iga" if argv is None and sys.argv[1:] == ["--readme"] else \
            "python benchmarks/bench_iga.py " + " ".join(sys.argv[1:] if argv is None else argv)
        section = "bench-iga" if not args.quorums else "bench-iga quorums" + (
            "" if len(args.quorum_engines) > 1 else f" {args.quorum_engines[0]}")
        write_readme_section(README, command, captured.text(), section)
        print(f"wrote the tables into {README}")
    return 0


def _report_sequences(blocks, rows, n, t0) -> None:
    """The K-shift blocks, the assisted engine's time per generation on them, their goals."""
    results = {(m, e, k): report_sequences(rows[b * n:(b + 1) * n], m, e, k) for b, (m, e, k) in enumerate(blocks)}
    seconds = np.concatenate([r["seconds"] for r in rows])
    print(f"\nassisted engine on gaze sequences, model fit + breeding per generation (wall clock): median "
          f"{1000 * np.median(seconds[:, 0]):.0f} ms, max {1000 * seconds[:, 0].max():.0f} ms")
    sequence_goals(results)
    if t0 is not None:
        print(f"\n{time.perf_counter() - t0:.0f} s, load average at the end {os.getloadavg()[0]:.1f}")


README = ROOT / "benchmarks" / "README.md"


class _Tee:
    """Standard output that also keeps what was printed."""

    def __init__(self, stream):
        self.stream, self.parts = stream, []

    def write(self, text):
        self.parts.append(text)
        return self.stream.write(text)

    def flush(self):
        self.stream.flush()

    def text(self) -> str:
        return "".join(self.parts)


def write_readme_section(path: Path, command: str, output: str, section: str = "bench-iga") -> None:
    """Replace the marked section `section` of `path` (appended if there is none) with this run's output."""
    begin, end = f"<!-- {section}: begin (written by benchmarks/bench_iga.py --readme) -->", f"<!-- {section}: end -->"
    body = (f"{begin}\nThe output of `{command}` ({time.strftime('%Y-%m-%d', time.gmtime())}); regenerated by that "
            f"command, never edited by hand.\n\n```text\n{output.rstrip()}\n```\n{end}")
    old = path.read_text() if path.exists() else ""
    if begin in old and end in old:
        new = old[: old.index(begin)] + body + old[old.index(end) + len(end):]
    else:
        title = "quorum policies" if section != "bench-iga" else "the latest figures"
        new = (old.rstrip() + "\n\n" if old.strip() else "") + f"## IGA benchmark: {title}\n\n" + body + "\n"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(new)
    os.replace(tmp, path)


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
