"""The journal's events, checked field by field before a run replays them.

A journal line whose CRC is right can still have been edited (the CRC is recomputed in a minute), or
written by a buggy or newer gazeiga. Each event's fields are checked here for type and for fitting the
state it is replayed onto (ids in the generation, matches of the open round, winners of the previous
round), so replay never meets a KeyError: the `check_*` functions raise `BadEvent("field matches[0].a:
must be a whole number >= 0, got 'zz'")` and the caller adds the journal line. Fields this version does not know are
ignored (a newer gazeiga may add some).
"""

from __future__ import annotations

import math
from dataclasses import fields

from gazeiga.anim.genome import MAX_SHIFTS, Layout
from gazeiga.errors import RenderError
from gazeiga.formats import shown
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.evolution import ENGINES
from gazeiga.ga.votes import VOTES
from gazeiga.render.settings import RenderSettings


class BadEvent(ValueError):
    """One field of an event that cannot be replayed: `field <path>: <problem>`."""

    def __init__(self, path: str, problem: str):
        super().__init__(f"field {path}: {problem}")


def _get(data: dict, key: str, path: str):
    if key not in data:
        raise BadEvent(f"{path}{key}", "missing")
    return data[key]


def whole(data: dict, key: str, path: str = "", minimum: int = 0) -> int:
    value = _get(data, key, path)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise BadEvent(f"{path}{key}", f"must be a whole number >= {minimum}, got {shown(value)}")
    return value


def text(data: dict, key: str, path: str = "", *, empty: bool = True) -> str:
    value = _get(data, key, path)
    if not isinstance(value, str) or (not empty and not value):
        raise BadEvent(f"{path}{key}", f"must be text{'' if empty else ' (not empty)'}, got {shown(value)}")
    return value


def table(data: dict, key: str, path: str = "") -> dict:
    value = _get(data, key, path)
    if not isinstance(value, dict):
        raise BadEvent(f"{path}{key}", f"must be an object, got {shown(value)}")
    return value


def rows(data: dict, key: str, path: str = "") -> list:
    """A list of objects."""
    value = _get(data, key, path)
    if not isinstance(value, list):
        raise BadEvent(f"{path}{key}", f"must be a list, got {shown(value)}")
    for k, item in enumerate(value):
        if not isinstance(item, dict):
            raise BadEvent(f"{path}{key}[{k}]", f"must be an object, got {shown(item)}")
    return value


# ---------------------------------------------------------------------------------------------- kinds

def check_config(config) -> None:
    """The `created` event's config: what `review.run.Run` reads from it."""
    if not isinstance(config, dict):
        raise BadEvent("config", f"must be an object, got {shown(config)}")
    for key in ("run", "scene_source", "scene_digest"):
        text(config, key, "config.")
    if "run_id" in config:
        text(config, "run_id", "config.")
    whole(config, "seed", "config.")
    whole(config, "quorum", "config.", minimum=1)
    if "shifts" in config and not 1 <= whole(config, "shifts", "config.", minimum=1) <= MAX_SHIFTS:
        raise BadEvent("config.shifts", f"must be 1 to {MAX_SHIFTS} gaze shifts, got {config['shifts']}")
    if config.get("engine", "paper") not in ENGINES:  # a run made before engines were a choice has none
        raise BadEvent("config.engine", f"must be one of {', '.join(ENGINES)}, got {shown(config['engine'])}")
    try:
        RenderSettings.from_dict(table(config, "render", "config."))
    except (RenderError, TypeError) as e:
        raise BadEvent("config.render", str(e)) from None
    iga = table(config, "iga", "config.")
    for f in fields(IGAConfig):
        _get(iga, f.name, "config.iga.")
    try:
        IGAConfig(**{f.name: iga[f.name] for f in fields(IGAConfig)}).validate()
    except (ValueError, TypeError) as e:
        raise BadEvent("config.iga", str(e)) from None


def run_shifts(config: dict) -> int:
    """The gaze shifts of a run's genomes (1, the paper's, for runs made before sequences)."""
    return config.get("shifts", 1)


def check_individuals(ev: dict, shifts: int = 1) -> None:
    """A `generation` event: individuals with distinct ids, a target index (a list of `shifts` of
    them for a sequence), and the unit genes of their layout (16 for one shift)."""
    seen, size = set(), Layout(shifts).size
    for k, ind in enumerate(rows(ev, "individuals")):
        where = f"individuals[{k}]."
        ident = whole(ind, "id", where)
        if ident in seen:
            raise BadEvent(f"{where}id", f"id {ident} appears twice")
        seen.add(ident)
        if shifts == 1:
            whole(ind, "target", where)
        else:
            targets = _get(ind, "target", where)
            if not (isinstance(targets, list) and len(targets) == shifts and all(_id(j) for j in targets)):
                raise BadEvent(f"{where}target", f"must be a list of {shifts} target indices (one per gaze shift), "
                                                 f"got {shown(targets)}")
        u = _get(ind, "u", where)
        if not (isinstance(u, list) and len(u) == size and all(_unit(x) for x in u)):
            raise BadEvent(f"{where}u", f"must be a list of {size} numbers in [0, 1], got {shown(u)}")
        for key in ("source", "parents"):
            value = ind.get(key)
            ids = [value] if key == "source" else value
            if value is not None and not (isinstance(ids, list) and all(_id(i) for i in ids)):
                raise BadEvent(f"{where}{key}", f"must be null or individual ids, got {shown(value)}")


def _unit(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and 0.0 <= x <= 1.0


def _id(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= 0


def check_matches(ev: dict, members: set, entrants: list) -> None:
    """A `round_opened` event: matches 1..n pairing each of `entrants` (ids) once, all in `members`."""
    matches = rows(ev, "matches")
    met = []
    for k, m in enumerate(matches):
        where = f"matches[{k}]."
        if whole(m, "match", where, minimum=1) != k + 1:
            raise BadEvent(f"{where}match", f"must be {k + 1} (matches are numbered from 1 in order)")
        for side in ("a", "b"):
            ident = whole(m, side, where)
            if ident not in members:
                raise BadEvent(f"{where}{side}", f"individual {ident} is not in generation {ev['generation']}")
            if ident not in entrants:
                raise BadEvent(f"{where}{side}", f"individual {ident} is not in this round (it lost, or is "
                                                 "not in the bracket)")
            met.append(ident)
    if sorted(met) != sorted(entrants):
        raise BadEvent("matches", f"must pair each of {sorted(entrants)} once, got {sorted(met)}")


def check_votes(ev: dict, open_matches: dict) -> None:
    """A `votes` event: each vote for an open match, by a named rater, one of the four answers."""
    for k, v in enumerate(rows(ev, "votes")):
        where = f"votes[{k}]."
        match = whole(v, "match", where, minimum=1)
        if match not in open_matches:
            raise BadEvent(f"{where}match", f"no match {match} is open")
        text(v, "rater", where, empty=False)
        if _get(v, "vote", where) not in VOTES:
            raise BadEvent(f"{where}vote", f"must be one of {', '.join(VOTES)}, got {shown(v['vote'])}")
        if "comment" in v:
            text(v, "comment", where)
    for key in ("file", "sha256"):
        if key in ev:
            text(ev, key)


def check_outcomes(ev: dict, open_matches: dict) -> None:
    """A `round_closed` event: one outcome per match of the round, between its two individuals."""
    outcomes = rows(ev, "outcomes")
    if sorted(o.get("match") for o in outcomes) != sorted(open_matches):
        raise BadEvent("outcomes", f"must give every match of the round once ({sorted(open_matches)})")
    for k, o in enumerate(outcomes):
        where = f"outcomes[{k}]."
        match = open_matches[o["match"]]
        pair = sorted((match.a, match.b))
        if sorted((whole(o, "winner", where), whole(o, "loser", where))) != pair:
            raise BadEvent(f"{where}winner", f"must be one of the match's two individuals {pair}, with the "
                                             "other the loser")
        for key in ("clearly", "tie_broken"):
            if not isinstance(_get(o, key, where), bool):
                raise BadEvent(f"{where}{key}", f"must be true or false, got {shown(o[key])}")
        mean = _get(o, "mean", where)
        if isinstance(mean, bool) or not isinstance(mean, (int, float)) or not math.isfinite(mean):
            raise BadEvent(f"{where}mean", f"must be a number, got {shown(mean)}")
        whole(o, "n_votes", where)
