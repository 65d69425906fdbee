"""The round state machine of a run: take every step that is due (close a round that has its quorum,
open the next, breed the next generation, finish and export) and derive the files that follow from the
journal (population.json, the blank ballot).

Every step takes the run's lock, re-reads the journal, decides, journals (`Run.journal`), then derives files
that can always be derived again. `advance` is resumable: killed anywhere, running it again finishes the
same step the same way, because every random draw comes from `rng_for(seed, generation, purpose, ...)`."""

from __future__ import annotations

import json
from dataclasses import dataclass

from gazeiga.formats import ballot_csv
from gazeiga.fsio import write_if_changed
from gazeiga.ga import evolution, votes
from gazeiga.review import events
from gazeiga.review.journal import locked


@dataclass(frozen=True)
class Advanced:
    """What one `advance` did: its steps, one line each for people, and the export it wrote."""

    steps: list
    exported: dict | None = None  # `export_run`'s report, when this advance wrote the run's export


def advance(run, *, render_missing: bool = True) -> Advanced:
    """Take every step that is due on `run` (a `gazeiga.review.run.Run`): see `RoundMachine.advance`."""
    return RoundMachine(run).advance(render_missing=render_missing)


def write_derived(run) -> list:
    """The files derived from `run`'s journal, written where they changed: see `RoundMachine.write_derived`."""
    return RoundMachine(run).write_derived()


class RoundMachine:
    """The steps of one run, in order; the run's state stays current after each."""

    def __init__(self, run):
        self.run = run

    def write_derived(self) -> list:
        """population.json of every generation (with fitness once rated) and the blank ballot of the open
        round; a file that already holds what it should is left alone. Returns the files written."""
        written = []
        for gen in self.run.state.generations:
            fitness = self.run.fitness(gen.number)
            people = [{"id": i, "source": ind.source, "parents": None if ind.parents is None else list(ind.parents),
                       "fitness": fitness.get(i), "genome": self.run.genome(i).to_dict()}
                      for i, ind in gen.individuals.items()]
            path = self.run.layout.population(gen.number)
            if write_if_changed(path, json.dumps(people, indent=1) + "\n"):
                written.append(path)
        if self.run.state.open_round is not None:
            open_round = self.run.open_round()
            ballot = self.run.layout.ballot(open_round.generation, open_round.round)
            if write_if_changed(ballot, ballot_csv.ballot_text(open_round)):
                written.append(ballot)
        return written

    def advance(self, *, render_missing: bool = True) -> Advanced:
        """Take every step that is due: close the open round if it has its quorum, open the next round,
        breed the next generation, or finish the run and write its export (`RUN/export/`, rendering the
        answer's clip if it is missing unless `render_missing` is False).

        A finished run has nothing due: its export is left as it is (an edited best-*.json stays), unless
        it is missing because the advance that finished the run was stopped before writing it."""
        steps, finished_before = self._take_steps()
        if not self.run.state.finished:
            return Advanced(steps)
        from gazeiga.review.export import export_run, shows_the_answer

        if finished_before and shows_the_answer(self.run, self.run.layout.export):
            return Advanced(steps + [f"the run is finished: nothing to do (its export is in {self.run.layout.export})"])
        if finished_before:
            steps.append("the run is finished, but its export is missing: writing it")
        return Advanced(steps, export_run(self.run, self.run.layout.export, render_missing=render_missing))

    def _take_steps(self) -> tuple:
        """(what happened, one line per step; whether the run was finished already)."""
        steps = []
        with locked(self.run.dir) as notices:
            steps += notices
            self.run.reload()
            if self.run.state.finished:
                return steps, True  # nothing is due and nothing is written
            while (step := self._next_step()) is not None:
                steps.append(step)
        if not steps and self.run.state.open_round is not None:
            steps.append(self.run.waiting_for())
        self.write_derived()
        return steps, False

    def _next_step(self) -> str | None:
        state, seed = self.run.state, self.run.config.seed
        if state.finished:
            return None
        rnd = state.open_round
        gen = state.current
        if rnd is not None:
            if self.run.missing_quorum():
                return None
            outcomes = {m: votes.aggregate(vs, evolution.tiebreak_rng(seed, gen.number, rnd.number, m))
                        for m, vs in sorted(self.run.votes_by_match().items())}
            self.run.journal(events.ROUND_CLOSED, events.encode_round_closed(gen.number, rnd.number, outcomes))
            ties = [f"match {m} was a tie, broken by the run's seeded draw: individual {o.winner} won"
                    for m, o in sorted(outcomes.items()) if o.tie_broken]
            return f"closed generation {gen.number + 1} round {rnd.number}" + "".join(f" ({t})" for t in ties)
        if not gen.rounds:  # a bred generation (or a crash right after breeding): open its round 1
            first = evolution.first_matches(seed, gen.number, list(gen.individuals.values()))
            self.run.journal(events.ROUND_OPENED, events.encode_round_opened(gen.number, 1, first))
            return f"opened generation {gen.number + 1} round 1"
        last = gen.rounds[-1]
        if len(last.matches) > 1:
            matches = evolution.next_matches(seed, gen.number, last.results())
            self.run.journal(events.ROUND_OPENED, events.encode_round_opened(gen.number, last.number + 1, matches))
            return f"opened generation {gen.number + 1} round {last.number + 1}"
        if gen.number + 1 < self.run.ga_config.generations:
            self._breed(gen)
            return f"bred generation {gen.number + 2} of {self.run.ga_config.generations}"
        _, answer = self.run.answer()
        self.run.journal(events.FINISHED, events.encode_finished(events.Finished(gen.number, answer.id)))
        return f"finished: {self.run.engine.final_text(gen.number)} is individual {answer.id}"

    def _breed(self, gen) -> None:
        run = self.run
        members = run.engine.next_generation(run.ga_config, run.config.seed, gen.number + 1, run.history())
        self.run.journal(events.GENERATION, events.encode_generation(gen.number + 1, members))
