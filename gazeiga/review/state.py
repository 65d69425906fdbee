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
from gazeiga.ga.votes import MatchOutcome, Vote, vote_result
from gazeiga.review import events
from gazeiga.review.events import BadEvent, whole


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

    def vote_results(self) -> list:
        """Every vote of the closed round read as a result of its own, by match then rater (so the order
        in which ballots came in does not matter)."""
        return [vote_result(self.matches[v.match], v.vote) for v in sorted(self.votes, key=lambda v: (v.match, v.rater))]


@dataclass
class Generation:
    number: int
    individuals: dict        # id -> Individual, in bracket order
    rounds: list = field(default_factory=list)
    seq: int = 0             # the journal line of its `generation` event (for error messages)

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

    def vote_results(self) -> list:
        """Every vote of the closed rounds as a result of its own (`Round.vote_results`), round by round."""
        return [r for rnd in self.rounds if rnd.outcomes is not None for r in rnd.vote_results()]


@dataclass
class RunState:
    config: dict
    generations: list = field(default_factory=list)
    finished: dict | None = None
    sources: dict = field(default_factory=dict)   # sha256 of ingested files -> event seq
    n_events: int = 0

    @property
    def label(self) -> str:
        """The run as ballots name it: `name#id` (the id is drawn when the run is created, so a ballot
        of another run with the same name is told apart), or just the name for runs made before ids."""
        run_id = self.config.get("run_id")
        return f"{self.config['run']}#{run_id}" if run_id else self.config["run"]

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


def replay(journal: list, where: str = "journal.jsonl") -> RunState:
    """Fold the events into a RunState, checking each field and that they follow the run's state machine."""
    if not journal or journal[0].get("event") != "created":
        raise RunError(f"{where}:1: the journal must start with a 'created' event")
    try:
        events.check_config(journal[0].get("config"))
    except BadEvent as e:
        raise RunError(f"{where}:1: event 'created' {e}; restore the run from a backup") from None
    state = RunState(config=journal[0]["config"], n_events=1)
    for ev in journal[1:]:
        try:
            apply_event(state, ev)
        except BadEvent as e:
            raise RunError(f"{where}:{ev.get('seq')}: event {ev.get('event')!r} {e}; restore the run from a "
                           f"backup") from None
        except (KeyError, IndexError, TypeError, ValueError) as e:
            raise RunError(f"{where}:{ev.get('seq')}: event {ev.get('event')!r} does not fit the run's history "
                           f"({e}); restore the run from a backup") from None
    return state


def apply_event(state: RunState, ev: dict) -> None:
    """Fold one event into `state` (replay, and a mutation keeping its state current after appending).
    BadEvent names a field that cannot be replayed, ValueError an event out of the state machine's order."""
    _apply(state, ev)
    state.n_events += 1


def _apply(state: RunState, ev: dict) -> None:
    kind = ev.get("event")
    if kind == "generation":
        number = whole(ev, "generation")
        events.check_individuals(ev, events.run_shifts(state.config))
        if state.generations and not state.current.complete or state.finished:
            raise ValueError("a new generation before the previous one was rated")
        if number != len(state.generations):
            raise ValueError(f"generation {number} out of order")
        state.generations.append(Generation(number, {
            i["id"]: Individual.from_json(i) for i in ev["individuals"]}, seq=ev.get("seq", 0)))
    elif kind == "round_opened":
        number, rnd = whole(ev, "generation"), whole(ev, "round", minimum=1)
        if not state.generations or state.finished:
            raise ValueError("a round opened out of order")
        gen = state.current
        if number != gen.number or state.open_round or rnd != len(gen.rounds) + 1:
            raise ValueError("a round opened out of order")
        entrants = (list(gen.individuals) if rnd == 1 else
                    [o.winner for _, o in sorted(gen.rounds[-1].outcomes.items())])
        events.check_matches(ev, set(gen.individuals), entrants)
        gen.rounds.append(Round(gen.number, rnd, {
            m["match"]: Match(rnd, m["match"], m["a"], m["b"]) for m in ev["matches"]}))
    elif kind in ("votes", "round_closed"):
        key = (whole(ev, "generation"), whole(ev, "round", minimum=1))
        rnd = state.open_round
        if rnd is None or key != (rnd.generation, rnd.number):
            raise ValueError(f"{'votes for' if kind == 'votes' else 'closing'} a round that is not open")
        if kind == "votes":
            events.check_votes(ev, rnd.matches)
            superseded = {(v["match"], v["rater"]) for v in ev["votes"]}
            rnd.votes = [v for v in rnd.votes if (v.match, v.rater) not in superseded]
            rnd.votes += [_vote_from(v, state.label, rnd) for v in ev["votes"]]
            for v in ev["votes"]:
                files = rnd.ballots.setdefault(v["rater"], [])
                if ev.get("file", "") not in files:
                    files.append(ev.get("file", ""))
            if ev.get("sha256"):
                state.sources[ev["sha256"]] = ev["seq"]
        else:
            events.check_outcomes(ev, rnd.matches)
            rnd.outcomes = {o["match"]: MatchOutcome(o["winner"], o["loser"], o["clearly"], o["mean"],
                                                     o["n_votes"], o["tie_broken"]) for o in ev["outcomes"]}
    elif kind == "finished":
        if not state.generations or not state.current.complete or state.finished:
            raise ValueError("finished before the last generation was rated")
        if whole(ev, "generation") != state.current.number:
            raise BadEvent("generation", f"must be the last generation, {state.current.number}")
        best = whole(ev, "best")
        if state.config.get("engine", "paper") == "paper" and best != state.current.champion:
            raise BadEvent("best", f"must be the champion of the last generation, {state.current.champion}")
        if not any(best in g.individuals for g in state.generations):  # the assisted engine: any one shown
            raise BadEvent("best", "must be an individual of the run")
        state.finished = {k: v for k, v in ev.items() if k not in ("seq", "event", "crc")}
    else:
        raise ValueError(f"unknown event kind {kind!r}")


def _vote_from(data: dict, run: str, rnd: Round) -> Vote:
    match = rnd.matches[data["match"]]
    return Vote(run, rnd.generation, rnd.number, match.number, match.a, match.b, data["rater"], data["vote"],
                data.get("comment", ""))
