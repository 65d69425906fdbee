"""What the operator's page tells about the panel of raters, from the journal's votes (every round,
closed or open) and the server's timings: per rater, the votes given, the open round's progress, the
agreement with the others (the share of their answers on the side the other raters' mean took, on
matches where others voted and did not tie), the share of A answers (a side bias: about half is
expected, since A and B are drawn at random) and the median seconds a served vote took (an answer
quicker than the clip is long was not watched to its end)."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

from gazeiga.ga.votes import VOTE_SCORE


def all_votes(state) -> list:
    """Every vote of the run, round by round."""
    return [v for gen in state.generations for rnd in gen.rounds for v in rnd.votes]


def agreement(votes: list) -> dict:
    """rater -> (agreeing, comparable): votes on the side of the others' mean on the same match."""
    by_match = {}
    for v in votes:
        by_match.setdefault((v.generation, v.round, v.match), []).append(v)
    out = {}
    for group in by_match.values():
        for v in group:
            others = [VOTE_SCORE[o.vote] for o in group if o.rater != v.rater]
            mean = sum(others) / len(others) if others else 0.0
            agree, seen = out.get(v.rater, (0, 0))
            if mean != 0:
                agree, seen = agree + (VOTE_SCORE[v.vote] * mean > 0), seen + 1
            out[v.rater] = (agree, seen)
    return out


def read_timings(path: Path) -> dict:
    """rater -> seconds of each served vote (lines that cannot be read are skipped: a torn last line)."""
    out = {}
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return out
    for line in lines:
        try:
            entry = json.loads(line)
            out.setdefault(str(entry["rater"]), []).append(float(entry["seconds"]))
        except (ValueError, KeyError, TypeError):
            continue
    return out


def raters_table(state, raters: list, timings: dict) -> list:
    """One row a rater (the served ones first, then anyone who voted otherwise): name, votes given,
    open-round matches rated, agreement (0-1 or None), share of A answers, median seconds a vote."""
    votes = all_votes(state)
    rnd = state.open_round
    agreed = agreement(votes)
    names = list(raters) + sorted({v.rater for v in votes} - set(raters))
    rows = []
    for name in names:
        mine = [v for v in votes if v.rater == name]
        agree, seen = agreed.get(name, (0, 0))
        seconds = timings.get(name, [])
        rows.append({"rater": name, "votes": len(mine), "served": name in raters,
                     "open_round": sum(1 for v in (rnd.votes if rnd else []) if v.rater == name),
                     "agreement": agree / seen if seen else None,
                     "share_a": sum(v.vote.startswith("A") for v in mine) / len(mine) if mine else None,
                     "median_s": statistics.median(seconds) if seconds else None})
    return rows
