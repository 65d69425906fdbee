"""A run directory as an object: its state (replayed from the journal), vote ingestion, and `advance`,
the round state machine.

Every mutation takes the run lock, re-reads the journal, decides, appends events, then derives files
(population.json, the blank ballot) that can always be re-derived from the journal. `advance` is
resumable: killed anywhere, running it again finishes the same step the same way, because every
random draw comes from `rng_for(seed, generation, purpose, ...)`. Rendering a round
(`gazeiga.review.rendering`) and reporting (`gazeiga.review.status`) are functions that take a run.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gazeiga.anim.genome import Genome
from gazeiga.anim.placed import PlacedScene, place
from gazeiga.errors import BallotError, Need, RunError
from gazeiga.formats import ballot_csv
from gazeiga.formats.scene_toml import load_scene
from gazeiga.fsio import write_if_changed
from gazeiga.ga import evolution, votes
from gazeiga.ga.space import GenomeSpace
from gazeiga.ga.tournament import Match, tournament_fitness
from gazeiga.review import events
from gazeiga.review.events import RunConfig
from gazeiga.review.journal import append_event, load_state, locked
from gazeiga.review.layout import RunLayout
from gazeiga.review.state import apply_event, matches_to_vote


@dataclass(frozen=True)
class Advanced:
    """What one `Run.advance` did: its steps, one line each for people, and the export it wrote."""

    steps: list
    exported: dict | None = None  # `export_run`'s report, when this advance wrote the run's export


class Run:
    """An existing run directory. Opening it replays the journal once; a mutation re-reads it under
    the lock, and `state` stays current after each event it appends."""

    def __init__(self, run_dir: str | Path):
        self.layout = RunLayout(run_dir)
        self.dir = self.layout.root
        self.reload()
        scene = load_scene(self.layout.scene_copy)
        if scene.digest != self.config.scene_digest:
            raise RunError(f"{self.layout.scene_copy}: the run's scene copy was changed after the run was "
                           f"created; restore it (sha256 {self.config.scene_digest[:12]}...) or start a new run")
        self.scene: PlacedScene = place(scene)
        self.space = GenomeSpace.from_scene(self.scene, shifts=self.config.shifts)
        self._check_targets()
        self.ga_config = self.config.iga
        self.settings = self.config.render
        self.engine = evolution.engine_for(self.config.engine, self.scene, self.space)

    def reload(self) -> None:
        """Read the journal again (a mutation does this once it holds the lock)."""
        self._read_stamp = self._journal_stamp()   # before reading: a line appended meanwhile reads again next time
        self.warnings = []  # e.g. a torn last journal line, left out until a mutation sets it aside
        self.state = load_state(self.dir, self.warnings)
        self.config: RunConfig = self.state.config
        if hasattr(self, "space"):
            self._check_targets()

    def _journal_stamp(self) -> tuple | None:
        try:
            st = self.layout.journal.stat()
        except OSError:
            return None
        return st.st_ino, st.st_size, st.st_mtime_ns

    def _reload_if_changed(self) -> None:
        """`reload`, unless the journal is the one last read or written by this object (the caller holds
        the lock, so no one else is writing): a server recording votes skips a replay per batch."""
        if self._journal_stamp() != self._read_stamp or self.warnings:
            self.reload()

    def _check_targets(self) -> None:
        """Every individual's target is one of the scene's (the journal alone cannot tell)."""
        for gen in self.state.generations:
            for k, ind in enumerate(gen.individuals.values()):
                if max(ind.targets) >= self.space.n_targets:
                    raise RunError(f"{self.layout.journal}:{gen.seq}: event 'generation' field individuals[{k}]."
                                   f"target: must be a target index 0..{self.space.n_targets - 1} of the run's "
                                   f"scene, got {events.encode_individual(ind)['target']}; restore the run from a backup")

    # ------------------------------------------------------------------ reading
    def genome(self, ident: int) -> Genome:
        ind = self.state.individual(ident)
        return self.space.decode(ind.targets, np.array(ind.u))

    def clip_path(self, ident: int) -> Path:
        return self.layout.clip(self.scene, self.genome(ident), self.settings)

    def pair_path(self, generation: int, match: Match) -> Path:
        """The pair video of `match`, named by what it shows (`gazeiga.review.layout.pair_name`)."""
        return self.layout.pair(generation, match, self.clip_path(match.a).name, self.clip_path(match.b).name)

    def open_round(self, only=None) -> ballot_csv.OpenRound:
        """The open round as ballots show it: the run as `name#id`, its matches and their pair videos
        (`only`: just these match numbers, in match order)."""
        rnd = self.state.open_round
        if rnd is None:
            reason, need = self._no_open_round_reason()
            raise RunError(f"{self.dir}: {reason}", need=need)
        numbers = sorted(rnd.matches if only is None else only)
        return ballot_csv.OpenRound(self.config.label, rnd.generation, rnd.number, {n: rnd.matches[n] for n in numbers},
                                    {n: self.layout.relative(self.pair_path(rnd.generation, rnd.matches[n]))
                                     for n in numbers})

    def ballot_round(self, rater: str | None = None) -> ballot_csv.OpenRound:
        """The open round as a ballot for `rater` shows it: only the matches that still need that rater's vote
        (`state.matches_to_vote`), or with no rater every match that is not decided yet. RunError if none."""
        if self.state.open_round is None:
            reason, need = self._no_open_round_reason()
            raise RunError(f"{self.dir}: {reason}", need=need)
        rater = rater.strip() if rater else None
        numbers = self.matches_to_vote(rater) if rater else self.missing_quorum()
        if not numbers:
            rnd = self.state.open_round
            who = f"from {rater!r}" if rater else "from anyone"
            reason, need = self._nothing_to_vote()
            raise RunError(f"{self.dir}: generation {rnd.generation + 1} round {rnd.number} needs no vote {who}: "
                           f"{reason}", need=need)
        return self.open_round(numbers)

    def matches_to_vote(self, rater: str) -> list:
        """The open matches `rater` should vote on next, the most needed first (`state.matches_to_vote`)."""
        return matches_to_vote(self.state, rater)

    def _nothing_to_vote(self) -> tuple[str, Need | None]:
        """(why no vote is needed, the step that comes next if it is the user's)."""
        if self.missing_quorum():
            return (f"they answered every match that still waits ({', '.join(map(str, self.missing_quorum()))}); "
                    "another rater's vote closes the round"), None
        need = Need("advance", "close the round", str(self.dir))
        return f"every match is decided; {need.text}", need

    def _no_open_round_reason(self) -> tuple[str, Need]:
        if self.state.finished:
            need = Need("see-export", "see its export/ folder", str(self.dir))
            return f"the run is finished; {need.text}", need
        need = Need("advance-to-open", "advance the run to open the next one", str(self.dir))
        return f"no round is open; {need.text}", need

    def fitness(self, generation: int) -> dict:
        """id -> fitness of a fully rated generation (paper eq. 2-3), else {}."""
        gen = self.state.generations[generation]
        return tournament_fitness(gen.results(self.config.policy.auto), self.ga_config) if gen.complete else {}

    def history(self) -> list:
        """Every fully rated generation as the engine sees it (members in bracket order, results, votes)."""
        draws = self.config.policy.auto  # an auto quorum reads an evenly split panel as a draw
        return [evolution.Rated(tuple(gen.individuals.values()), tuple(gen.results(draws)), tuple(gen.vote_results()))
                for gen in self.state.generations if gen.complete]

    def answer(self) -> tuple | None:
        """(generation, Answer): the engine's answer after the latest fully rated generation (the
        paper engine: its champion; the assisted engine: the shown individual of best model mean)."""
        history = self.history()
        if not history:
            return None
        return len(history) - 1, self.engine.answer(self.ga_config, history)

    def best(self) -> tuple | None:
        """(generation, id) of the run's answer so far (see `answer`); a finished run's is journalled."""
        if self.state.finished:
            return self.state.finished.generation, self.state.finished.best
        answer = self.answer()
        return None if answer is None else (answer[0], answer[1].id)

    def answer_text(self, generation: int) -> str:
        """What the answer after `generation` is, for people: the paper engine's champion of that
        generation, or the assisted model's best of every generation shown until then."""
        return self.engine.answer_text(generation)

    def votes_by_match(self) -> dict:
        """Match number -> its votes, for the open round ({} when none is open)."""
        rnd = self.state.open_round
        return rnd.votes_by_match() if rnd else {}

    def waiting_for(self) -> str:
        """What the open round still needs, for people: each undecided match and why it waits."""
        rnd, policy = self.state.open_round, self.config.policy
        by_match = self.votes_by_match()
        short = [f"match {m} {policy.why([v.vote for v in by_match[m]])}" for m in self.missing_quorum()]
        if not short:
            return f"generation {rnd.generation + 1} round {rnd.number} has every vote it needs"
        need = (f"needs {policy.votes} rater{'s' if policy.votes > 1 else ''} per match" if not policy.auto
                else f"closes each match once its votes decide it (quorum {policy.label})")
        return (f"waiting for votes: generation {rnd.generation + 1} round {rnd.number} {need}; short: "
                f"{'; '.join(short)}")

    def missing_quorum(self) -> list:
        """The open round's matches that are not decided yet (they wait for more votes), in match order."""
        rnd = self.state.open_round
        return rnd.undecided(self.config.policy) if rnd else []

    # ------------------------------------------------------------------ derived files
    def write_derived(self) -> list:
        """population.json of every generation (with fitness once rated) and the blank ballot of the open
        round; a file that already holds what it should is left alone. Returns the files written."""
        written = []
        for gen in self.state.generations:
            fitness = self.fitness(gen.number)
            people = [{"id": i, "source": ind.source, "parents": None if ind.parents is None else list(ind.parents),
                       "fitness": fitness.get(i), "genome": self.genome(i).to_dict()}
                      for i, ind in gen.individuals.items()]
            path = self.layout.population(gen.number)
            if write_if_changed(path, json.dumps(people, indent=1) + "\n"):
                written.append(path)
        if self.state.open_round is not None:
            open_round = self.open_round()
            ballot = self.layout.ballot(open_round.generation, open_round.round)
            if write_if_changed(ballot, ballot_csv.ballot_text(open_round)):
                written.append(ballot)
        return written

    def check_writable(self) -> None:
        """RunError now if a mutation could not write the run (before a rater spends time on it)."""
        with locked(self.dir):
            pass

    # ------------------------------------------------------------------ votes
    def ingest(self, paths: list, *, replace: bool = False, default_rater: str | None = None) -> dict:
        """Validate every file whole, then record their new votes. Nothing is recorded if any is bad.
        The files are read before the lock is taken: a FIFO or device is refused without waiting."""
        files = [(Path(path), ballot_csv.read_ballot(path)) for path in paths]
        with locked(self.dir) as notices:
            self.reload()
            open_round = self.open_round()
            existing = list(self.state.open_round.votes)
            batches, unchanged = [], 0
            for path, data in files:
                new = ballot_csv.parse_votes(path, open_round, default_rater=default_rater, data=data)
                if not new:
                    raise BallotError(f"{path}: the file held no votes; fill the vote column of at least one "
                                      f"match with {', '.join(votes.VOTES)}")
                try:
                    before = existing
                    existing, added, same = votes.merge_votes(existing, new, replace=replace)
                except votes.VoteConflict as e:
                    raise BallotError(f"{e}; ingest with `--replace` to let the new vote replace the old one, "
                                      "or fix the row") from None
                self._refuse_decided(before, existing[len(existing) - added:])
                unchanged += same
                if added:
                    batches.append((path.name, hashlib.sha256(data).hexdigest(), existing[len(existing) - added:]))
            for name, digest, batch in batches:
                self._append(events.VOTES_CAST, events.encode_votes(open_round.generation, open_round.round, batch,
                                                                    name, digest))
        return {"added": sum(len(b[2]) for b in batches), "unchanged": unchanged, "notices": notices}

    def record_vote(self, rater: str, match: int, answer: str, comment: str = "", *, shown=None,
                    source: str = "terminal") -> None:
        """One interactive vote (`gazeiga vote`, or the served page: `source` "page"); a changed answer
        replaces the rater's earlier one.
        `shown`: (generation, `Match`) the rater was shown; the vote is refused if that is no longer open
        (the round closed meanwhile), so an answer never lands on another round's clips."""
        if answer not in votes.VOTES:
            raise BallotError(f"vote {answer!r} is not one of {', '.join(votes.VOTES)}")
        rater = votes.rater_name(rater)
        with locked(self.dir):
            self.reload()
            rnd = self.state.open_round
            if rnd is None or match not in rnd.matches:
                raise RunError(f"{self.dir}: match {match} is not open")
            if shown is not None and (rnd.generation, rnd.matches[match]) != shown:
                need = Need("vote-again", "vote again", str(self.dir))
                raise RunError(f"{self.dir}: the round of match {match} closed while you watched it (match {match} "
                               f"is now A = individual {rnd.matches[match].a}, B = individual "
                               f"{rnd.matches[match].b}); nothing was recorded: {need.text}", need=need)
            m = rnd.matches[match]
            self._refuse_decided(rnd.votes, [votes.Vote(self.config.label, rnd.generation, rnd.number, match, m.a, m.b,
                                                        rater, answer)])
            vote = votes.Vote(self.config.label, rnd.generation, rnd.number, match, m.a, m.b, rater, answer, comment)
            self._append(events.VOTES_CAST, events.encode_votes(rnd.generation, rnd.number, [vote], source=source))

    def record_votes(self, given: list, *, source: str = "page") -> list:
        """Interactive votes of several raters in one journal event: the served review records what
        arrived together with one durable append. `given`: (rater, match, answer, comment, shown) each, as
        `record_vote` takes them; a later answer of a rater on the same match replaces the earlier.
        Returns, per vote, None when it was recorded or why it was not (those change nothing)."""
        with locked(self.dir):
            self._reload_if_changed()
            rnd = self.state.open_round
            accepted, outcome = {}, []
            for rater, match, answer, comment, shown in given:
                m = None if rnd is None else rnd.matches.get(match)
                if m is None or (shown is not None and (rnd.generation, m) != shown):
                    outcome.append(f"match {match} is not open")
                elif answer not in votes.VOTES:
                    outcome.append(f"vote {answer!r} is not one of {', '.join(votes.VOTES)}")
                else:
                    name = votes.rater_name(rater)
                    vote = votes.Vote(self.config.label, rnd.generation, rnd.number, match, m.a, m.b, name, answer,
                                      comment)
                    try:   # a quorum takes no first vote on a match that is decided already
                        self._refuse_decided([*rnd.votes, *accepted.values()], [vote])
                    except BallotError:
                        outcome.append(f"match {match} is decided already")
                        continue
                    accepted.pop((name, match), None)
                    accepted[(name, match)] = vote
                    outcome.append(None)
            if accepted:
                self._append(events.VOTES_CAST, events.encode_votes(rnd.generation, rnd.number,
                                                                    list(accepted.values()), source=source))
        return outcome

    def _refuse_decided(self, recorded, added) -> None:
        """BallotError if one of the `added` votes is a first vote of its rater on a match the votes before it
        (`recorded`, then the added ones in order) already decide: the quorum asks no more of it (auto: the
        answers decide it; a fixed quorum of N: N raters answered). A rater changing an own answer is not a
        new vote. Only new votes are checked: a journal that recorded more (before this rule) replays as it was."""
        policy, seen = self.config.policy, list(recorded)
        for v in added:
            on_match = [w for w in seen if w.match == v.match and w.rater != v.rater]
            if all(w.rater != v.rater for w in seen if w.match == v.match) and \
                    policy.decided([votes.VOTE_SCORE[w.vote] for w in on_match]):
                need = Need("ballot-for-rater", f"{v.rater}'s vote", str(self.dir))
                raise BallotError(f"{v.where + ': ' if v.source else ''}match {v.match} is decided already ({policy.why([w.vote for w in on_match])}"
                                  f", quorum {policy.label}) and takes no more votes; nothing was recorded: leave that "
                                  f"row's vote empty, or get a fresh ballot with only the matches that still need "
                                  f"{need.text}", need=need)
            seen.append(v)

    # ------------------------------------------------------------------ the state machine
    def advance(self, *, render_missing: bool = True) -> Advanced:
        """Take every step that is due: close the open round if it has its quorum, open the next round,
        breed the next generation, or finish the run and write its export (`RUN/export/`, rendering the
        answer's clip if it is missing unless `render_missing` is False).

        A finished run has nothing due: its export is left as it is (an edited best-*.json stays), unless
        it is missing because the advance that finished the run was stopped before writing it."""
        steps, finished_before = self._take_steps()
        if not self.state.finished:
            return Advanced(steps)
        from gazeiga.review.export import export_run, shows_the_answer

        if finished_before and shows_the_answer(self, self.layout.export):
            return Advanced(steps + [f"the run is finished: nothing to do (its export is in {self.layout.export})"])
        if finished_before:
            steps.append("the run is finished, but its export is missing: writing it")
        return Advanced(steps, export_run(self, self.layout.export, render_missing=render_missing))

    def _take_steps(self) -> tuple:
        """(what happened, one line per step; whether the run was finished already)."""
        steps = []
        with locked(self.dir) as notices:
            steps += notices
            self.reload()
            if self.state.finished:
                return steps, True  # nothing is due and nothing is written
            while (step := self._next_step()) is not None:
                steps.append(step)
        if not steps and self.state.open_round is not None:
            steps.append(self.waiting_for())
        self.write_derived()
        return steps, False

    def _next_step(self) -> str | None:
        state, seed = self.state, self.config.seed
        if state.finished:
            return None
        rnd = state.open_round
        gen = state.current
        if rnd is not None:
            if self.missing_quorum():
                return None
            outcomes = {m: votes.aggregate(vs, evolution.tiebreak_rng(seed, gen.number, rnd.number, m))
                        for m, vs in sorted(self.votes_by_match().items())}
            self._append(events.ROUND_CLOSED, events.encode_round_closed(gen.number, rnd.number, outcomes))
            ties = [f"match {m} was a tie, broken by the run's seeded draw: individual {o.winner} won"
                    for m, o in sorted(outcomes.items()) if o.tie_broken]
            return f"closed generation {gen.number + 1} round {rnd.number}" + "".join(f" ({t})" for t in ties)
        if not gen.rounds:  # a bred generation (or a crash right after breeding): open its round 1
            first = evolution.first_matches(seed, gen.number, list(gen.individuals.values()))
            self._append(events.ROUND_OPENED, events.encode_round_opened(gen.number, 1, first))
            return f"opened generation {gen.number + 1} round 1"
        last = gen.rounds[-1]
        if len(last.matches) > 1:
            matches = evolution.next_matches(seed, gen.number, last.results())
            self._append(events.ROUND_OPENED, events.encode_round_opened(gen.number, last.number + 1, matches))
            return f"opened generation {gen.number + 1} round {last.number + 1}"
        if gen.number + 1 < self.ga_config.generations:
            self._breed(gen)
            return f"bred generation {gen.number + 2} of {self.ga_config.generations}"
        _, answer = self.answer()
        self._append(events.FINISHED, events.encode_finished(events.Finished(gen.number, answer.id)))
        return f"finished: {self.engine.final_text(gen.number)} is individual {answer.id}"

    def _breed(self, gen) -> None:
        members = self.engine.next_generation(self.ga_config, self.config.seed, gen.number + 1, self.history())
        self._append(events.GENERATION, events.encode_generation(gen.number + 1, members))

    def _append(self, kind: str, data: dict) -> None:
        """Journal one event (the caller holds the lock) and fold it into the state, which stays current."""
        apply_event(self.state, append_event(self.dir, kind, data, self.state.n_events + 1))
        self._read_stamp = self._journal_stamp()   # what this object wrote, it knows
