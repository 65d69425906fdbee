"""Quorum policies as methods of bench-iga (`bench_iga.py --quorums`): fixed 1, 2 and 3 votes a match and
`auto` (`gazeiga.ga.quorum`), at equal footing: the same cases, ideals, run seeds and rater streams, for the
paper and the assisted engine. Measured: the true loss of the answer after 10 generations against the
votes the run spent; paired, auto against fixed 2 (share of cases where auto's answer has the lower loss,
votes ratio) and against fixed 3 (mean loss gap, votes ratio), the figures of issue 29's goals.

`--quorum-rules` adds auto rules to try (`boundary=3,exponent=0.5,model_weight=1`; the tuning of
`gazeiga.ga.quorum`'s defaults), each reported beside the default `auto`; `doubt=D,stakes=S` is the
value-of-information rule for the assisted engine (`quorum.Belief`, the model's `match_belief`).
"""

from __future__ import annotations

import numpy as np

from gazeiga.ga import evolution
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.quorum import Quorum
from gazeiga.ga.rater import SimulatedRater, random_ideal
from gazeiga.ga.simulate import simulate

FIXED = {"fixed 1": Quorum(1), "fixed 2": Quorum(2), "fixed 3": Quorum(3)}
ENGINES = ("paper", "assisted")


def parse_rules(items) -> dict:
    """{label: Quorum}: `auto` (the defaults) and every `KEY=VALUE,...` rule given (fields of `Quorum`)."""
    rules = {"auto": Quorum(None)}
    for item in items:
        fields = dict(part.split("=", 1) for part in item.split(","))
        try:
            rules[f"auto {item}"] = Quorum(None, **{k: (int if k == "max_votes" else float)(v) for k, v in fields.items()})
        except (TypeError, ValueError) as e:
            raise SystemExit(f"--quorum-rules {item}: {e}")
    return rules


def run_quorum_case(task: tuple, scene, space, stream, acfg, rules: dict, engines=ENGINES) -> dict:
    """One case: each of `engines` with every policy; {engine: {policy: (final answer loss, votes)}}."""
    model_name, error_rate, ideal_index, seed_index = task
    ideal = random_ideal(scene, ideal_index % space.n_targets, stream(ideal_index)).genome
    run_seed = 1000 * ideal_index + seed_index
    out = {"ideal": ideal_index}
    for engine_name in engines:
        out[engine_name] = {}
        for label, quorum in {**FIXED, **rules}.items():
            if engine_name == "paper" and (quorum.model_weight or quorum.doubt):
                continue  # the paper engine holds no belief about a match: the same run as without
            rater = SimulatedRater(scene, ideal, error_rate=error_rate, model=model_name)
            engine = (evolution.AssistedEngine(scene, space, acfg) if engine_name == "assisted"
                      else evolution.PaperEngine(space))
            sim = simulate(scene, rater, IGAConfig(), run_seed, engine=engine, raters=quorum)
            out[engine_name][label] = (float(sim.answer_loss_deg[-1]), sim.votes)
    return out


def report_quorums(rows, model_name, error_rate, clustered_se) -> dict:
    """Print one (rater model, error rate) block; return {engine: {policy: figures}} for the goals."""
    engines = [e for e in ENGINES if e in rows[0]]
    print(f"\nquorum policies, rater {model_name}, error_rate {error_rate:g}: {len(rows)} cases, 10 generations")
    ideals = [r["ideal"] for r in rows]
    out = {}
    for engine in engines:
        print(f"  {engine + ' engine':<44}{'votes a run':>12}{'loss: mean':>12}{'median':>8}"
              f"{'vs fixed 2: beats':>19}{'gap +- s.e.':>15}{'votes':>7}{'vs fixed 3: gap':>17}{'votes':>7}")
        out[engine] = {}
        ref2 = np.array([r[engine]["fixed 2"][0] for r in rows]), np.array([r[engine]["fixed 2"][1] for r in rows])
        ref3 = np.array([r[engine]["fixed 3"][0] for r in rows]), np.array([r[engine]["fixed 3"][1] for r in rows])
        for label in rows[0][engine]:  # fixed 1, 2, 3, auto, then the rules tried
            loss = np.array([r[engine][label][0] for r in rows])
            votes = np.array([r[engine][label][1] for r in rows])
            gap2 = ref2[0] - loss
            f = {"votes": votes.mean(), "loss": loss.mean(), "beats2": np.mean(loss < ref2[0]),
                 "beats2_se": clustered_se(loss < ref2[0], ideals), "gap2": gap2.mean(),
                 "gap2_se": clustered_se(gap2, ideals), "votes2": votes.mean() / ref2[1].mean(),
                 "gap3": float(np.mean(loss - ref3[0])), "votes3": votes.mean() / ref3[1].mean()}
            out[engine][label] = f
            print(f"  {label:<44}{f['votes']:>12.1f}{f['loss']:>12.2f}{np.median(loss):>8.2f}"
                  f"{100 * f['beats2']:>13.0f}% +-{100 * f['beats2_se']:<3.0f}{f['gap2']:>+9.2f} +-{f['gap2_se']:<4.2f}"
                  f"{f['votes2']:>6.2f}x{f['gap3']:>+16.2f}{f['votes3']:>6.2f}x")
    return out


def quorum_goals(results: dict) -> None:
    """Issue 29's goals at the realistic error rate, per rater model, for the default `auto`."""
    print("\ngoals (issue 29; error rate 0.2, each rater model; the default auto rule):")
    for (model_name, e), r in results.items():
        if e != 0.2:
            continue
        checks = []
        if "paper" in r:
            p = r["paper"]["auto"]
            checks += [(f"paper: auto beats fixed 2 in >= 60% with <= 1.1x its votes: {100 * p['beats2']:.0f}%, "
                   f"{p['votes2']:.2f}x", p["beats2"] >= 0.6 and p["votes2"] <= 1.1),
                  (f"paper: auto within 0.1 deg of fixed 3 with <= 0.75x its votes: {p['gap3']:+.2f} deg, "
                   f"{p['votes3']:.2f}x", p["gap3"] <= 0.1 and p["votes3"] <= 0.75)]
        if "assisted" in r:
            a = r["assisted"]["auto"]
            checks += [(f"assisted: auto beats fixed 2 in >= 55% with <= 1.1x its votes: {100 * a['beats2']:.0f}%, "
                   f"{a['votes2']:.2f}x", a["beats2"] >= 0.55 and a["votes2"] <= 1.1)]
        for text, ok in checks:
            print(f"  rater {model_name:<7} {'MET    ' if ok else 'NOT MET'} {text}")
