"""The vote desk of a run: where ballot files, the terminal and the served page record votes. An
interactive vote is one typed value (`GivenVote`: who, on which match as it was shown, what answer) and a
vote not recorded has a typed reason (`Refusal`): the served review builds a `GivenVote` from a checked
request and `VoteDesk.record_votes` answers each with None (recorded) or a `Refusal`.

Every vote takes the run's lock, re-reads the journal, checks, then journals (`Run.journal`)."""

from __future__ import annotations

import enum
import hashlib
from dataclasses import dataclass
from pathlib import Path

from gazeiga.errors import BallotError, Need, Option, RunError
from gazeiga.formats import ballot_csv
from gazeiga.ga import votes
from gazeiga.ga.tournament import Match
from gazeiga.ga.votes import VOTES, rater_name
from gazeiga.review import events
from gazeiga.review.journal import locked


class Refusal(enum.Enum):
    """Why a vote was not recorded (nothing changed)."""

    NOT_OPEN = "is closed"             # its round closed, or the match shown is not the open one
    DECIDED = "is decided already"     # the match has its quorum and takes no new rater


@dataclass(frozen=True)
class GivenVote:
    """One rater's answer on the match they were shown: `generation` and `match` (its round, number and
    individuals A, B) as shown, so an answer never lands on another round's clips. Built only valid:
    ValueError names the field otherwise."""

    rater: str
    generation: int
    match: Match
    answer: str
    comment: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "rater", rater_name(self.rater))
        if self.answer not in VOTES:
            raise ValueError(f"vote: must be one of {', '.join(VOTES)}, got {self.answer!r}")
        if not isinstance(self.generation, int) or isinstance(self.generation, bool) or self.generation < 0:
            raise ValueError(f"generation: must be a whole number >= 0, got {self.generation!r}")
        if not isinstance(self.comment, str):
            raise ValueError("comment: must be text")


class VoteDesk:
    """The votes of one run (`Run.desk`): every method changes the run only by journalling votes."""

    def __init__(self, run):
        self.run = run

    def check_writable(self) -> None:
        """RunError now if a mutation could not write the run (before a rater spends time on it)."""
        with locked(self.run.dir):
            pass

    def ingest(self, paths: list, *, replace: bool = False, default_rater: str | None = None) -> dict:
        """Validate every file whole, then record their new votes. Nothing is recorded if any is bad.
        The files are read before the lock is taken: a FIFO or device is refused without waiting."""
        files = [(Path(path), ballot_csv.read_ballot(path)) for path in paths]
        with locked(self.run.dir) as notices:
            self.run.reload()
            open_round = self.run.open_round()
            existing = list(self.run.state.open_round.votes)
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
                    raise BallotError(f"{e}; ingest with `", Option("replace"), "` to let the new vote replace the "
                                      "old one, or fix the row") from None
                self.refuse_decided(before, existing[len(existing) - added:])
                unchanged += same
                if added:
                    batches.append((path.name, hashlib.sha256(data).hexdigest(), existing[len(existing) - added:]))
            for name, digest, batch in batches:
                self.run.journal(events.VOTES_CAST, events.encode_votes(open_round.generation, open_round.round, batch,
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
        with locked(self.run.dir):
            self.run.reload()
            rnd = self.run.state.open_round
            if rnd is None or match not in rnd.matches:
                raise RunError(f"{self.run.dir}: match {match} is not open")
            if shown is not None and (rnd.generation, rnd.matches[match]) != shown:
                raise RunError(f"{self.run.dir}: the round of match {match} closed while you watched it (match {match} "
                               f"is now A = individual {rnd.matches[match].a}, B = individual "
                               f"{rnd.matches[match].b}); nothing was recorded: ",
                               Need("vote-again", "vote again", str(self.run.dir)))
            m = rnd.matches[match]
            self.refuse_decided(rnd.votes, [votes.Vote(self.run.config.label, rnd.generation, rnd.number, match, m.a, m.b,
                                                        rater, answer)])
            vote = votes.Vote(self.run.config.label, rnd.generation, rnd.number, match, m.a, m.b, rater, answer, comment)
            self.run.journal(events.VOTES_CAST, events.encode_votes(rnd.generation, rnd.number, [vote], source=source))

    def record_votes(self, given: list, *, source: str = "page") -> list:
        """Interactive votes of several raters in one journal event: the served review records what
        arrived together with one durable append. `given`: `desk.GivenVote`s; a later answer of a rater on
        the same match replaces the earlier, and an answer the journal already holds (same rater, match,
        answer and comment: a page sending again after a lost reply) is recorded once, not again.
        Returns, per vote, None when it is recorded or the `desk.Refusal` why not (those change nothing)."""
        with locked(self.run.dir):
            self.run.refresh()
            rnd = self.run.state.open_round
            accepted, outcome = {}, []
            for g in given:
                m = None if rnd is None else rnd.matches.get(g.match.number)
                if m is None or (rnd.generation, m) != (g.generation, g.match):
                    outcome.append(Refusal.NOT_OPEN)
                    continue
                vote = votes.Vote(self.run.config.label, rnd.generation, rnd.number, m.number, m.a, m.b, g.rater,
                                  g.answer, g.comment)
                held = [v for v in [*rnd.votes, *accepted.values()] if (v.rater, v.match) == (g.rater, m.number)]
                if held and (held[-1].vote, held[-1].comment) == (vote.vote, vote.comment):
                    outcome.append(None)   # already recorded: the same answer again is one vote
                    continue
                try:   # a quorum takes no first vote on a match that is decided already
                    self.refuse_decided([*rnd.votes, *accepted.values()], [vote])
                except BallotError:
                    outcome.append(Refusal.DECIDED)
                    continue
                accepted.pop((g.rater, m.number), None)
                accepted[(g.rater, m.number)] = vote
                outcome.append(None)
            if accepted:
                self.run.journal(events.VOTES_CAST, events.encode_votes(rnd.generation, rnd.number,
                                                                    list(accepted.values()), source=source))
        return outcome

    def refuse_decided(self, recorded, added) -> None:
        """BallotError if one of the `added` votes is a first vote of its rater on a match the votes before it
        (`recorded`, then the added ones in order) already decide: the quorum asks no more of it (auto: the
        answers decide it; a fixed quorum of N: N raters answered). A rater changing an own answer is not a
        new vote. Only new votes are checked: a journal that recorded more (before this rule) replays as it was."""
        policy, seen = self.run.config.policy, list(recorded)
        for v in added:
            on_match = [w for w in seen if w.match == v.match and w.rater != v.rater]
            if all(w.rater != v.rater for w in seen if w.match == v.match) and \
                    policy.decided([votes.VOTE_SCORE[w.vote] for w in on_match]):
                raise BallotError(f"{v.where + ': ' if v.source else ''}match {v.match} is decided already ({policy.why([w.vote for w in on_match])}"
                                  f", quorum {policy.label}) and takes no more votes; nothing was recorded: leave that "
                                  f"row's vote empty, or get a fresh ballot with only the matches that still need ",
                                  Need("ballot-for-rater", f"{v.rater}'s vote", str(self.run.dir)))
            seen.append(v)
