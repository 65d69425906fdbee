"""The state of a run, replayed from its journal events: generations, their tournament rounds, the
votes and outcomes of each round, and whether the run has finished. Pure: no files.

The events, in the order the run's state machine allows them:
`created` (config) -> `generation` (individuals) -> `round_opened` (matches) -> `votes`* ->
`round_closed` (outcomes) -> ... -> `generation` -> ... -> `finished` (the champion).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from gazeiga.errors import RunError
from gazeiga.ga import quorum
from gazeiga.ga.evolution import ENGINES, Individual
from gazeiga.ga.votes import VOTE_SCORE, rater_name, vote_result
from gazeiga.review import events
from gazeiga.review.events import BadEvent, Finished, RunConfig


@dataclass
class Round:
    generation: int
    number: int
    matches: dict                                   # match number (from 1) -> Match
    votes: list = field(default_factory=list)       # Vote
    ballots: dict = field(default_factory=dict)     # rater -> names of the files their votes came in ("" = terminal)
    sources: dict = field(default_factory=dict)     # rater -> where their votes came from (events.SOURCES), in order
    outcomes: dict | None = None                    # match number -> tournament.Result, once closed

    def results(self, draws: bool = False) -> list:
        """The closed round's outcomes as tournament results, in match order; `draws`: an evenly split
        panel is a draw (`Result.draw`, an auto quorum's reading), else only the seeded draw's winner."""
        return [replace(o, draw=True) if draws and o.tie_broken else o for _, o in sorted(self.outcomes.items())]

    def votes_by_match(self) -> dict:
        """Match number -> its votes (one per rater), every match of the round."""
        out = {m: [] for m in self.matches}
        for v in self.votes:
            out[v.match].append(v)
        return out

    def undecided(self, policy: quorum.Quorum) -> list:
        """The match numbers whose votes so far leave them undecided by `policy` (they wait for more)."""
        return [m for m, vs in self.votes_by_match().items() if not policy.decided([VOTE_SCORE[v.vote] for v in vs])]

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

    def results(self, draws: bool = False) -> list:
        """Every result of the closed rounds, round by round (`draws`: see `Round.results`)."""
        return [r for rnd in self.rounds if rnd.outcomes is not None for r in rnd.results(draws)]

    def vote_results(self) -> list:
        """Every vote of the closed rounds as a result of its own (`Round.vote_results`), round by round."""
        return [r for rnd in self.rounds if rnd.outcomes is not None for r in rnd.vote_results()]


@dataclass
class RunState:
    config: RunConfig
    generations: list = field(default_factory=list)
    finished: Finished | None = None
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


def matches_to_vote(state: RunState, rater: str) -> list:
    """The open round's match numbers that `rater` should vote on next, the most needed first: every
    match the run's quorum does not call decided yet and that `rater` has not answered (fewest votes
    first, then the most split; `gazeiga.ga.quorum.to_vote`). [] when no round is open or nothing is
    left for `rater`. BallotError if `rater` is not a usable name. Pure: every front end (ballot,
    review page, terminal, served review) asks this."""
    rnd = state.open_round
    if rnd is None:
        return []
    return quorum.to_vote(rnd.votes_by_match(), rater_name(rater), state.config.policy)


def replay(journal: list, where: str = "journal.jsonl") -> RunState:
    """Fold the events into a RunState, checking each field and that they follow the run's state machine."""
    if not journal or journal[0].get("event") != events.CREATED:
        raise RunError(f"{where}:1: the journal must start with a 'created' event")
    try:
        config = events.decode_created(journal[0])
    except BadEvent as e:
        raise RunError(f"{where}:1: event 'created' {e}; restore the run from a backup") from None
    state = RunState(config=config, n_events=1)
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
    _APPLY.get(ev.get("event"), _unknown)(state, ev)
    state.n_events += 1


def _generation(state: RunState, ev: dict) -> None:
    number, members = events.decode_generation(ev, state.config.shifts)
    if state.generations and not state.current.complete or state.finished:
        raise ValueError("a new generation before the previous one was rated")
    if number != len(state.generations):
        raise ValueError(f"generation {number} out of order")
    state.generations.append(Generation(number, {m.id: m for m in members}, seq=ev.get("seq", 0)))


def _round_opened(state: RunState, ev: dict) -> None:
    number, rnd = events.round_key(ev)
    if not state.generations or state.finished:
        raise ValueError("a round opened out of order")
    gen = state.current
    if number != gen.number or state.open_round or rnd != len(gen.rounds) + 1:
        raise ValueError("a round opened out of order")
    entrants = (list(gen.individuals) if rnd == 1 else
                [o.winner for _, o in sorted(gen.rounds[-1].outcomes.items())])
    matches = events.decode_round_opened(ev, set(gen.individuals), entrants)
    gen.rounds.append(Round(gen.number, rnd, {m.number: m for m in matches}))


def _open_round_of(state: RunState, ev: dict, doing: str) -> Round:
    rnd = state.open_round
    if rnd is None or events.round_key(ev) != (rnd.generation, rnd.number):
        raise ValueError(f"{doing} a round that is not open")
    return rnd


def _votes(state: RunState, ev: dict) -> None:
    rnd = _open_round_of(state, ev, "votes for")
    file, source, votes = events.decode_votes(ev, state.config.label, rnd.matches)
    superseded = {(v.match, v.rater) for v in votes}
    rnd.votes = [v for v in rnd.votes if (v.match, v.rater) not in superseded] + votes
    for v in votes:
        files, sources = rnd.ballots.setdefault(v.rater, []), rnd.sources.setdefault(v.rater, [])
        if source != "page" and file not in files:   # the served page's votes come in no file
            files.append(file)
        if source not in sources:
            sources.append(source)


def _round_closed(state: RunState, ev: dict) -> None:
    rnd = _open_round_of(state, ev, "closing")
    rnd.outcomes = events.decode_round_closed(ev, rnd.matches)


def _finished(state: RunState, ev: dict) -> None:
    if not state.generations or not state.current.complete or state.finished:
        raise ValueError("finished before the last generation was rated")
    finished = events.decode_finished(ev)
    if finished.generation != state.current.number:
        raise BadEvent("generation", f"must be the last generation, {state.current.number}")
    if ENGINES[state.config.engine].answer_is_champion and finished.best != state.current.champion:
        raise BadEvent("best", f"must be the champion of the last generation, {state.current.champion}")
    if not any(finished.best in g.individuals for g in state.generations):  # the assisted engine: any one shown
        raise BadEvent("best", "must be an individual of the run")
    state.finished = finished


def _unknown(state: RunState, ev: dict) -> None:
    raise ValueError(f"unknown event kind {ev.get('event')!r}")


_APPLY = {events.GENERATION: _generation, events.ROUND_OPENED: _round_opened, events.VOTES_CAST: _votes,
          events.ROUND_CLOSED: _round_closed, events.FINISHED: _finished}
