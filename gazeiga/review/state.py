"""The state of a run, replayed from its journal events: generations, their tournament rounds, the
votes and outcomes of each round, and whether the run has finished. Pure: no files.

The events, in the order the run's state machine allows them:
`created` (config) -> `generation` (individuals) -> `round_opened` (matches) -> `votes`* ->
`round_closed` (outcomes) -> ... -> `generation` -> ... -> `finished` (the champion).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gazeiga.errors import RunError
from gazeiga.ga.evolution import Individual
from gazeiga.ga.tournament import Match, Result
from gazeiga.ga.votes import MatchOutcome, Vote


@dataclass
class Round:
    generation: int
    number: int
    matches: dict                                   # match number (from 1) -> Match
    votes: list = field(default_factory=list)       # Vote
    ballots: dict = field(default_factory=dict)     # rater -> names of the files their votes came in ("" = terminal)
    outcomes: dict | None = None                    # match number -> MatchOutcome, once closed

    def results(self) -> list:
        """The closed round's outcomes as tournament results, in match order."""
        return [Result(self.matches[n], o.winner, o.loser, bool(o.clearly)) for n, o in sorted(self.outcomes.items())]


@dataclass
class Generation:
    number: int
    individuals: dict        # id -> Individual, in bracket order
    rounds: list = field(default_factory=list)

    @property
    def complete(self) -> bool:
        last = self.rounds[-1] if self.rounds else None
        return bool(last and last.outcomes is not None and len(last.matches) == 1)

    @property
    def champion(self) -> int | None:
        """Id of the winner of the final, once the generation is complete."""
        return self.rounds[-1].outcomes[1].winner if self.complete else None

    def results(self) -> list:
        """Every result of the closed rounds, round by round."""
        return [r for rnd in self.rounds if rnd.outcomes is not None for r in rnd.results()]


@dataclass
class RunState:
    config: dict
    generations: list = field(default_factory=list)
    finished: dict | None = None
    sources: dict = field(default_factory=dict)   # sha256 of ingested files -> event seq
    n_events: int = 0

    @property
    def current(self) -> Generation:
        return self.generations[-1]

    @property
    def open_round(self) -> Round | None:
        if not self.generations or not self.current.rounds:
            return None
        last = self.current.rounds[-1]
        return last if last.outcomes is None else None

    def individual(self, ident: int) -> Individual:
        for gen in reversed(self.generations):
            if ident in gen.individuals:
                return gen.individuals[ident]
        raise KeyError(ident)


def replay(events: list, where: str = "journal.jsonl") -> RunState:
    """Fold the events into a RunState, checking they follow the run's state machine."""
    if not events or events[0]["event"] != "created":
        raise RunError(f"{where}:1: the journal must start with a 'created' event")
    state = RunState(config=events[0]["config"], n_events=1)
    for ev in events[1:]:
        try:
            apply_event(state, ev)
        except (KeyError, IndexError, TypeError, ValueError, AssertionError) as e:
            raise RunError(f"{where}:{ev.get('seq')}: event {ev.get('event')!r} does not fit the run's "
                           f"history ({type(e).__name__}: {e}); restore the run from a backup") from None
    return state


def apply_event(state: RunState, ev: dict) -> None:
    """Fold one event into `state` (replay, and a mutation keeping its state current after appending)."""
    _apply(state, ev)
    state.n_events += 1


def _apply(state: RunState, ev: dict) -> None:
    kind, run = ev["event"], state.config["run"]
    if kind == "generation":
        if state.generations and not state.current.complete or state.finished:
            raise ValueError("a new generation before the previous one was rated")
        if ev["generation"] != len(state.generations):
            raise ValueError(f"generation {ev['generation']} out of order")
        state.generations.append(Generation(ev["generation"], {
            i["id"]: Individual.from_json(i) for i in ev["individuals"]}))
    elif kind == "round_opened":
        gen = state.current
        if ev["generation"] != gen.number or state.open_round or ev["round"] != len(gen.rounds) + 1:
            raise ValueError("a round opened out of order")
        gen.rounds.append(Round(gen.number, ev["round"], {
            m["match"]: Match(ev["round"], m["match"], m["a"], m["b"]) for m in ev["matches"]}))
    elif kind == "votes":
        rnd = state.open_round
        if rnd is None or (ev["generation"], ev["round"]) != (rnd.generation, rnd.number):
            raise ValueError("votes for a round that is not open")
        superseded = {(v["match"], v["rater"]) for v in ev["votes"]}
        rnd.votes = [v for v in rnd.votes if (v.match, v.rater) not in superseded]
        rnd.votes += [_vote_from(v, run, rnd) for v in ev["votes"]]
        for v in ev["votes"]:
            files = rnd.ballots.setdefault(v["rater"], [])
            if ev.get("file", "") not in files:
                files.append(ev.get("file", ""))
        if ev.get("sha256"):
            state.sources[ev["sha256"]] = ev["seq"]
    elif kind == "round_closed":
        rnd = state.open_round
        if rnd is None or (ev["generation"], ev["round"]) != (rnd.generation, rnd.number):
            raise ValueError("closing a round that is not open")
        rnd.outcomes = {o["match"]: MatchOutcome(o["winner"], o["loser"], o["clearly"], o["mean"],
                                                 o["n_votes"], o["tie_broken"]) for o in ev["outcomes"]}
    elif kind == "finished":
        if not state.current.complete:
            raise ValueError("finished before the last generation was rated")
        state.finished = {k: v for k, v in ev.items() if k not in ("seq", "event")}
    else:
        raise ValueError(f"unknown event kind {kind!r}")


def _vote_from(data: dict, run: str, rnd: Round) -> Vote:
    match = rnd.matches[data["match"]]
    return Vote(run, rnd.generation, rnd.number, match.number, match.a, match.b, data["rater"], data["vote"],
                data.get("comment", ""))
