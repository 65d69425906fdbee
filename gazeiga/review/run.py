"""A run directory as an object, read-only: its layout and config, its state (replayed from the journal,
kept fresh by one stamp), its scene and genome space, and the queries every front end asks. What changes a
run lives beside it, each job in its module: the vote desk (`run.desk`, `gazeiga.review.desk`: ballots,
terminal and served votes) and the round state machine (`gazeiga.review.advance`). Both journal through
`Run.journal`, the one writer, under the run's lock. Rendering a round (`gazeiga.review.rendering`) and
reporting (`gazeiga.review.status`) are functions that take a run.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from gazeiga.anim.genome import Genome
from gazeiga.anim.placed import PlacedScene, place
from gazeiga.errors import Need, RunError
from gazeiga.formats import ballot_csv
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga import evolution
from gazeiga.ga.space import GenomeSpace
from gazeiga.ga.tournament import Match, tournament_fitness
from gazeiga.review import events
from gazeiga.review.desk import VoteDesk
from gazeiga.review.events import RunConfig
from gazeiga.review.journal import append_event, load_state
from gazeiga.review.layout import RunLayout
from gazeiga.review.state import apply_event, matches_to_vote


class Run:
    """An existing run directory, read. Opening it replays the journal once; a mutation (the desk's, the
    state machine's) re-reads it under the lock, and `state` stays current after each event it journals."""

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

    def refresh(self) -> bool:
        """`reload` if the journal changed since this object last read or wrote it (whoever wrote to it: a
        server, `vote`, `ingest`); True if it did. Under the lock no one else writes, so a server recording
        votes skips a replay per batch. The one freshness stamp of a run."""
        if self._journal_stamp() != self._read_stamp or self.warnings:
            self.reload()
            return True
        return False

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
            raise RunError(f"{self.dir}: ", *self._no_open_round_reason())
        numbers = sorted(rnd.matches if only is None else only)
        return ballot_csv.OpenRound(self.config.label, rnd.generation, rnd.number, {n: rnd.matches[n] for n in numbers},
                                    {n: self.layout.relative(self.pair_path(rnd.generation, rnd.matches[n]))
                                     for n in numbers})

    def ballot_round(self, rater: str | None = None) -> ballot_csv.OpenRound:
        """The open round as a ballot for `rater` shows it: only the matches that still need that rater's vote
        (`state.matches_to_vote`), or with no rater every match that is not decided yet. RunError if none."""
        if self.state.open_round is None:
            raise RunError(f"{self.dir}: ", *self._no_open_round_reason())
        rater = rater.strip() if rater else None
        numbers = self.matches_to_vote(rater) if rater else self.missing_quorum()
        if not numbers:
            rnd = self.state.open_round
            who = f"from {rater!r}" if rater else "from anyone"
            raise RunError(f"{self.dir}: generation {rnd.generation + 1} round {rnd.number} needs no vote {who}: ",
                           *self._nothing_to_vote())
        return self.open_round(numbers)

    def matches_to_vote(self, rater: str) -> list:
        """The open matches `rater` should vote on next, the most needed first (`state.matches_to_vote`)."""
        return matches_to_vote(self.state, rater)

    def _nothing_to_vote(self) -> tuple:
        """The message's parts saying why no vote is needed (with the step that comes next if it is the user's)."""
        if self.missing_quorum():
            return (f"they answered every match that still waits ({', '.join(map(str, self.missing_quorum()))}); "
                    "another rater's vote closes the round"),
        return "every match is decided; ", Need("advance", "close the round", str(self.dir))

    def _no_open_round_reason(self) -> tuple:
        if self.state.finished:
            return "the run is finished; ", Need("see-export", "see its export/ folder", str(self.dir))
        return "no round is open; ", Need("advance-to-open", "advance the run to open the next one", str(self.dir))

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

    @functools.cached_property
    def desk(self) -> VoteDesk:
        """Where votes are recorded (ballot files, the terminal, the served page)."""
        return VoteDesk(self)

    # ------------------------------------------------------------------ the one writer
    def journal(self, kind: str, data: dict) -> None:
        """Journal one event (the caller holds the run's lock) and fold it into the state, which stays current."""
        apply_event(self.state, append_event(self.dir, kind, data, self.state.n_events + 1))
        self._read_stamp = self._journal_stamp()   # what this object wrote, it knows
