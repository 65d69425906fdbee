"""The journal's events, each kind in one place: `encode_*` gives an event's fields from the values a
run works with, `decode_*` checks the fields and gives those values back. A new field touches only
its kind's pair here.

A journal line whose CRC is right can still have been edited (the CRC is recomputed in a minute), or
written by a buggy or newer gazeiga. So `decode_*` checks each field for type and for fitting the state
it is replayed onto (ids in the generation, matches of the open round, winners of the previous round),
and replay never meets a KeyError: it raises `BadEvent("field matches[0].a: must be a whole number
>= 0, got 'zz'")` and the caller adds the journal line. Fields this version does not know are ignored
(a newer gazeiga may add some).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass

from gazeiga.anim.genome import MAX_SHIFTS, Layout
from gazeiga.errors import RenderError
from gazeiga.formats import fields, shown
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.evolution import ENGINES, Individual
from gazeiga.ga.quorum import AUTO, Quorum
from gazeiga.ga.tournament import Match, Result
from gazeiga.ga.votes import VOTES, Vote
from gazeiga.render.settings import RenderSettings
from gazeiga.values import is_unit, is_whole

CREATED, GENERATION, ROUND_OPENED, VOTES_CAST, ROUND_CLOSED, FINISHED = (
    "created", "generation", "round_opened", "votes", "round_closed", "finished")


class BadEvent(ValueError):
    """One field of an event that cannot be replayed: `field <path>: <problem>`."""

    def __init__(self, path: str, problem: str):
        super().__init__(f"field {path}: {problem}")


# ---------------------------------------------------------------------------------------------- fields

def _get(data: dict, key: str, path: str):
    if key not in data:
        raise BadEvent(f"{path}{key}", "missing")
    return data[key]


def field(data: dict, key: str, path: str, check, *args, **kwargs):
    """`data[key]` checked by `check` (a `gazeiga.formats.fields` check); BadEvent names the field."""
    try:
        return check(_get(data, key, path), *args, **kwargs)
    except fields.Bad as e:
        raise BadEvent(f"{path}{key}", str(e)) from None


def whole(data: dict, key: str, path: str = "", minimum: int = 0) -> int:
    return field(data, key, path, fields.whole, minimum)


def text(data: dict, key: str, path: str = "", *, empty: bool = True) -> str:
    return field(data, key, path, fields.text, empty=empty)


def flag(data: dict, key: str, path: str = "") -> bool:
    return field(data, key, path, fields.flag)


def table(data: dict, key: str, path: str = "") -> dict:
    return field(data, key, path, fields.table)


def rows(data: dict, key: str, path: str = "") -> list:
    """A list of objects."""
    value = field(data, key, path, fields.items)
    for k, item in enumerate(value):
        field({f"[{k}]": item}, f"[{k}]", f"{path}{key}", fields.table)
    return value


def round_key(ev: dict) -> tuple:
    """(generation, round) of an event about one round: `round_opened`, `votes`, `round_closed`."""
    return whole(ev, "generation"), whole(ev, "round", minimum=1)


# ---------------------------------------------------------------------------------------------- created

@dataclass(frozen=True)
class RunConfig:
    """The `created` event: everything the run will ever need to know about its settings.
    run_id: drawn at random when the run is made, so ballots of two runs with one name are told apart."""

    run: str
    run_id: str
    scene_source: str
    scene_digest: str
    seed: int
    quorum: int | str        # votes a match, or "auto" (`gazeiga.ga.quorum`)
    engine: str
    render: RenderSettings
    iga: IGAConfig
    shifts: int = 1          # gaze shifts a clip holds (1, the paper's, for runs made before sequences)
    # "auto": {"max_votes", "boundary", "exponent"}. A run's quorum asks no engine for a prior, so its rule
    # holds no model_weight (runs made before it was left out hold model_weight 0.0, dropped on reading).
    quorum_rule: dict | None = None

    @property
    def policy(self) -> Quorum:
        """The quorum as the rule that decides a match (`gazeiga.ga.quorum.Quorum`)."""
        return Quorum(self.quorum) if self.quorum != AUTO else Quorum(None, **self.quorum_rule)

    @property
    def label(self) -> str:
        """The run as ballots and exports name it: `name#id`."""
        return f"{self.run}#{self.run_id}"

    def encode(self) -> dict:
        return {"run": self.run, "run_id": self.run_id, "scene_source": self.scene_source,
                "scene_digest": self.scene_digest, "seed": self.seed, "quorum": self.quorum, "engine": self.engine,
                "render": self.render.to_dict(), "iga": asdict(self.iga), "shifts": self.shifts,
                **({"quorum_rule": dict(self.quorum_rule)} if self.quorum == AUTO else {})}

    @classmethod
    def decode(cls, config) -> RunConfig:
        field({"config": config}, "config", "", fields.table)
        where = "config."
        names = {key: text(config, key, where, empty=key != "run_id") for key in ("run", "run_id", "scene_source",
                                                                                  "scene_digest")}
        engine = field(config, "engine", where, fields.choice, tuple(ENGINES))
        shifts = whole(config, "shifts", where, minimum=1) if "shifts" in config else 1
        if shifts > MAX_SHIFTS:
            raise BadEvent("config.shifts", f"must be 1 to {MAX_SHIFTS} gaze shifts, got {shifts}")
        quorum, rule = _quorum(config)
        return cls(**names, seed=whole(config, "seed", where), quorum=quorum,
                   engine=engine, render=_render(table(config, "render", where)), iga=_iga(table(config, "iga", where)),
                   shifts=shifts, quorum_rule=rule)


def _quorum(config: dict) -> tuple:
    """(quorum, quorum_rule) of a `created` event: a whole number >= 1 and no rule, or "auto" and its rule."""
    if config.get("quorum") != AUTO:
        return whole(config, "quorum", "config.", minimum=1), None
    rule = dict(table(config, "quorum_rule", "config."))
    names = ("max_votes", "boundary", "exponent")
    weight = rule.pop("model_weight", 0.0)   # held by runs made before the rule left it out: always 0.0
    if isinstance(weight, bool) or weight != 0.0:
        raise BadEvent("config.quorum_rule.model_weight", f"must be 0.0 (a run's quorum asks no engine for a "
                       f"prior), got {shown(weight)}")
    if sorted(rule) != sorted(names):
        raise BadEvent("config.quorum_rule", f"must hold exactly {', '.join(names)}, got {shown(sorted(rule))}")
    try:
        Quorum(None, **rule)
    except ValueError as e:
        raise BadEvent("config.quorum_rule", str(e)) from None
    return AUTO, dict(rule)


def _render(data: dict) -> RenderSettings:
    try:
        return RenderSettings.from_dict(data)
    except (RenderError, TypeError) as e:
        raise BadEvent("config.render", str(e)) from None


def _iga(data: dict) -> IGAConfig:
    for f in dataclasses.fields(IGAConfig):
        _get(data, f.name, "config.iga.")
    try:
        return IGAConfig(**{f.name: data[f.name] for f in dataclasses.fields(IGAConfig)}).validate()
    except (ValueError, TypeError) as e:
        raise BadEvent("config.iga", str(e)) from None


def encode_created(config: RunConfig) -> dict:
    return {"config": config.encode()}


def decode_created(ev: dict) -> RunConfig:
    return RunConfig.decode(ev.get("config"))


# ---------------------------------------------------------------------------------------------- generation

def encode_generation(number: int, members: list) -> dict:
    return {"generation": number, "individuals": [encode_individual(m) for m in members]}


def encode_individual(m: Individual) -> dict:
    """A target index (a list of them, one per gaze shift, for a sequence) and the unit genes. One
    shift's target is the index itself: the journal form of runs made before sequences."""
    target = m.targets[0] if len(m.targets) == 1 else list(m.targets)
    return {"id": m.id, "target": target, "u": list(m.u), "source": m.source,
            "parents": None if m.parents is None else list(m.parents)}


def decode_generation(ev: dict, shifts: int = 1) -> tuple:
    """(generation number, [Individual]): distinct ids, a target index (a list of `shifts` of them for
    a sequence) and the unit genes of their layout (16 for one shift) each."""
    number = whole(ev, "generation")
    members, seen, size = [], set(), Layout(shifts).size
    for k, ind in enumerate(rows(ev, "individuals")):
        where = f"individuals[{k}]."
        ident = whole(ind, "id", where)
        if ident in seen:
            raise BadEvent(f"{where}id", f"id {ident} appears twice")
        seen.add(ident)
        target = (whole(ind, "target", where),) if shifts == 1 else _targets(ind, shifts, where)
        u = _get(ind, "u", where)
        if not (isinstance(u, list) and len(u) == size and all(is_unit(x) for x in u)):
            raise BadEvent(f"{where}u", f"must be a list of {size} numbers in [0, 1], got {shown(u)}")
        source, parents = _ids(ind, "source", where), _ids(ind, "parents", where)
        members.append(Individual(ident, target, tuple(float(x) for x in u), None if source is None else source[0],
                                  None if parents is None else tuple(parents)))
    return number, members


def _targets(ind: dict, shifts: int, where: str) -> tuple:
    """A sequence's target gene: `shifts` target indices."""
    targets = _get(ind, "target", where)
    if not (isinstance(targets, list) and len(targets) == shifts and all(is_whole(j, 0) for j in targets)):
        raise BadEvent(f"{where}target", f"must be a list of {shifts} target indices (one per gaze shift), got "
                                         f"{shown(targets)}")
    return tuple(targets)


def _ids(ind: dict, key: str, where: str) -> list | None:
    """`source` (one id) or `parents` (a list of ids) as a list, or None."""
    value = ind.get(key)
    ids = [value] if key == "source" else value
    if value is not None and not (isinstance(ids, list) and all(is_whole(i, 0) for i in ids)):
        raise BadEvent(f"{where}{key}", f"must be null or individual ids, got {shown(value)}")
    return None if value is None else ids


# ---------------------------------------------------------------------------------------------- round_opened

def encode_round_opened(generation: int, rnd: int, matches: list) -> dict:
    """Tournament matches, numbered from 1 as in every file."""
    return {"generation": generation, "round": rnd,
            "matches": [{"match": m.number, "a": m.a, "b": m.b} for m in matches]}


def decode_round_opened(ev: dict, members: set, entrants: list) -> list:
    """The round's [Match]: matches 1..n pairing each of `entrants` (ids) once, all in `members`."""
    generation, rnd = round_key(ev)
    matches, met = [], []
    for k, m in enumerate(rows(ev, "matches")):
        where = f"matches[{k}]."
        if whole(m, "match", where, minimum=1) != k + 1:
            raise BadEvent(f"{where}match", f"must be {k + 1} (matches are numbered from 1 in order)")
        for side in ("a", "b"):
            ident = whole(m, side, where)
            if ident not in members:
                raise BadEvent(f"{where}{side}", f"individual {ident} is not in generation {generation}")
            if ident not in entrants:
                raise BadEvent(f"{where}{side}", f"individual {ident} is not in this round (it lost, or is "
                                                 "not in the bracket)")
            met.append(ident)
        matches.append(Match(rnd, k + 1, m["a"], m["b"]))
    if sorted(met) != sorted(entrants):
        raise BadEvent("matches", f"must pair each of {sorted(entrants)} once, got {sorted(met)}")
    return matches


# ---------------------------------------------------------------------------------------------- votes

SOURCES = ("file", "terminal", "page")  # where votes came from: a ballot CSV, `vote` in a terminal, the served page


def encode_votes(generation: int, rnd: int, votes: list, file: str = "", sha256: str = "", *,
                 source: str | None = None) -> dict:
    """Votes of one round, as one ballot file (its name and digest), the terminal or the served page gave
    them (`source`, one of SOURCES: by default "file" when a file is named, else "terminal")."""
    source = source or ("file" if file else "terminal")
    if source not in SOURCES:
        raise ValueError(f"vote source {source!r} is not one of {', '.join(SOURCES)}")
    return {"generation": generation, "round": rnd, "file": file, "sha256": sha256, "source": source,
            "votes": [{"match": v.match, "rater": v.rater, "vote": v.vote, "comment": v.comment} for v in votes]}


def decode_votes(ev: dict, run: str, matches: dict) -> tuple:
    """(file name, source, [Vote]) for the open round's `matches` (number -> Match) of the run labelled
    `run`: each vote for an open match, by a named rater, one of the four answers. `source` is one of
    SOURCES; journals written before it was recorded give "file" when a file is named, else "terminal"."""
    generation, rnd = round_key(ev)
    votes = []
    for k, v in enumerate(rows(ev, "votes")):
        where = f"votes[{k}]."
        number = whole(v, "match", where, minimum=1)
        if number not in matches:
            raise BadEvent(f"{where}match", f"no match {number} is open")
        rater = text(v, "rater", where, empty=False)
        field(v, "vote", where, fields.choice, VOTES)
        comment = text(v, "comment", where) if "comment" in v else ""
        m = matches[number]
        votes.append(Vote(run, generation, rnd, number, m.a, m.b, rater, v["vote"], comment))
    names = [text(ev, key) if key in ev else "" for key in ("file", "sha256")]
    source = field(ev, "source", "", fields.choice, SOURCES) if "source" in ev else "file" if names[0] else "terminal"
    return names[0], source, votes


# ---------------------------------------------------------------------------------------------- round_closed

def encode_round_closed(generation: int, rnd: int, outcomes: dict) -> dict:
    """`outcomes`: match number -> its `Result` (from `votes.aggregate`), for every match of the round."""
    return {"generation": generation, "round": rnd, "outcomes": [
        {"match": n, "winner": o.winner, "loser": o.loser, "clearly": o.clearly, "mean": o.mean,
         "n_votes": o.n_votes, "tie_broken": o.tie_broken} for n, o in sorted(outcomes.items())]}


def decode_round_closed(ev: dict, matches: dict) -> dict:
    """Match number -> `Result`: one outcome per match of the round, between its two individuals."""
    round_key(ev)
    outcomes = rows(ev, "outcomes")
    if sorted(o.get("match") for o in outcomes) != sorted(matches):
        raise BadEvent("outcomes", f"must give every match of the round once ({sorted(matches)})")
    decoded = {}
    for k, o in enumerate(outcomes):
        where = f"outcomes[{k}]."
        match = matches[o["match"]]
        pair = sorted((match.a, match.b))
        winner, loser = whole(o, "winner", where), whole(o, "loser", where)
        if sorted((winner, loser)) != pair:
            raise BadEvent(f"{where}winner", f"must be one of the match's two individuals {pair}, with the "
                                             "other the loser")
        clearly, tie_broken = flag(o, "clearly", where), flag(o, "tie_broken", where)
        mean = field(o, "mean", where, fields.number)
        decoded[o["match"]] = Result(match, winner, loser, clearly, mean, whole(o, "n_votes", where), tie_broken)
    return decoded


# ---------------------------------------------------------------------------------------------- finished

@dataclass(frozen=True)
class Finished:
    """The run's end: its last generation and the individual its engine answered with."""

    generation: int
    best: int


def encode_finished(finished: Finished) -> dict:
    return {"generation": finished.generation, "best": finished.best}


def decode_finished(ev: dict) -> Finished:
    return Finished(whole(ev, "generation"), whole(ev, "best"))
