"""The paper's four answers and what they decide: vote codes, one rater's vote, the merging of a
rater's later votes, and the aggregation of several raters' votes into a match's `tournament.Result`. Pure.

A vote is one of A-1 (A clearly more suitable), A-2 (A more suitable), B-2 (B more suitable),
B-1 (B clearly more suitable); A is the clip on the left. Several raters per match: each vote scores
+2 +1 -1 -2 from A's side, the mean decides the winner, `|mean| >= 1.5` is "clearly", and a tie is
broken by one draw from a seeded generator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from gazeiga.errors import BallotError
from gazeiga.ga.tournament import Match, Result

A_CLEARLY, A_BETTER, B_BETTER, B_CLEARLY = "A-1", "A-2", "B-2", "B-1"
VOTES = (A_CLEARLY, A_BETTER, B_BETTER, B_CLEARLY)
MEANINGS = {A_CLEARLY: "A clearly more suitable", A_BETTER: "A more suitable",
            B_BETTER: "B more suitable", B_CLEARLY: "B clearly more suitable"}
# The keys 1-4 of the four answers, in the terminal (`gazeiga vote`) and on the review page.
VOTE_KEYS = {str(k): code for k, code in enumerate(VOTES, start=1)}
# Score of each vote from A's point of view; the mean over raters decides a match.
VOTE_SCORE = {A_CLEARLY: +2, A_BETTER: +1, B_BETTER: -1, B_CLEARLY: -2}
CLEARLY_MEAN = 1.5  # |mean| >= this is a clear win (e_wide instead of e_narrow)


def rater_name(raw: str) -> str:
    """A rater's name as it is recorded: spaces around it taken off; BallotError if that leaves nothing or
    it holds a control character (a tab, a line break), so one person is one name in every path."""
    name = str(raw).strip()
    if not name:
        raise BallotError("the rater name is empty; give one (one vote per rater per match, so one name per person)")
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        raise BallotError(f"the rater name {name!r} contains a control character (a tab or line break); "
                          "give a plain name")
    return name


def vote_result(match: Match, vote: str) -> Result:
    """One vote on `match` read as a result of its own, as `aggregate` decides a match of that one vote
    (score > 0: A wins; |score| >= CLEARLY_MEAN: clearly)."""
    score = VOTE_SCORE[vote]
    winner, loser = (match.a, match.b) if score > 0 else (match.b, match.a)
    return Result(match, winner, loser, clearly=abs(score) >= CLEARLY_MEAN, mean=float(score))


def vote_code(a_wins: bool, clearly: bool) -> str:
    """The code of an answer: which side won, and whether clearly."""
    if a_wins:
        return A_CLEARLY if clearly else A_BETTER
    return B_CLEARLY if clearly else B_BETTER


@dataclass(frozen=True)
class Vote:
    """One rater's vote on one match. `vote` is canonical (`A-1`, `A-2`, `B-2`, `B-1`).

    `line` and `source` say where it was read (file line of the row, file path as given); they are
    not part of equality, so the same vote read from two files compares equal."""

    run: str
    generation: int
    round: int
    match: int
    a: int
    b: int
    rater: str
    vote: str
    comment: str = ""
    line: int = field(default=0, compare=False)
    source: str = field(default="", compare=False)

    @property
    def key(self) -> tuple[str, int, int, int, str]:
        """What one rater may vote on once: (run, generation, round, match, rater)."""
        return (self.run, self.generation, self.round, self.match, self.rater)

    @property
    def where(self) -> str:
        """`file:line` of the row this vote came from (for messages)."""
        return f"{self.source or '<votes>'}:{self.line}"


class VoteConflict(ValueError):
    """A rater's new vote on a match differs from the one recorded (`old`): the caller decides whether
    the new one replaces it."""

    def __init__(self, old: Vote, new: Vote):
        at = f" at {old.where}" if old.source or old.line else ""
        super().__init__(f"{new.where}: rater {new.rater!r} already voted {old.vote}{at} on generation "
                         f"{new.generation + 1} round {new.round} match {new.match}, this row says {new.vote}")
        self.old, self.new = old, new


def merge_votes(existing: Sequence[Vote], new: Iterable[Vote], *,
                replace: bool = False) -> tuple[list[Vote], int, int]:
    """Fold `new` votes into `existing` (neither is modified); returns (merged, added, unchanged).

    One vote per `Vote.key` (run, generation, round, match, rater). A new vote equal in value to the
    recorded one is unchanged (the comment is not compared). A different value raises VoteConflict
    unless `replace`, in which case it supersedes. `merged` is `existing` minus superseded votes,
    followed by the `added` votes (new or superseding) in the order of `new`: they are
    `merged[len(merged) - added:]`.
    """
    recorded = {v.key: v for v in existing}
    fresh: dict[tuple, Vote] = {}
    unchanged = 0
    for v in new:
        old = fresh.get(v.key) or recorded.get(v.key)
        if old is None:
            fresh[v.key] = v
        elif old.vote == v.vote:
            unchanged += 1
        elif replace:
            fresh.pop(v.key, None)
            fresh[v.key] = v
        else:
            raise VoteConflict(old, v)
    merged = [v for v in existing if v.key not in fresh] + list(fresh.values())
    return merged, len(fresh), unchanged


def aggregate(votes: Sequence[Vote], rng: np.random.Generator) -> Result:
    """Outcome of one match from its raters' votes (at least one, one per rater).

    The mean score (+2 +1 -1 -2 from a's side) decides: > 0 a wins, < 0 b wins; `|mean| >= 1.5` is
    a clear win. A tie (mean 0) takes exactly one draw from `rng` and is never clear; otherwise
    `rng` is not used. ValueError if the votes are not one vote per rater on one match, in the four codes.
    """
    votes = list(votes)
    if not votes:
        raise ValueError("no votes to aggregate; a match needs at least one vote")
    first = votes[0]
    raters: set[str] = set()
    for v in votes:
        if (v.run, v.generation, v.round, v.match, v.a, v.b) != (
                first.run, first.generation, first.round, first.match, first.a, first.b):
            raise ValueError(
                f"{v.where}: vote is for run {v.run!r} generation {v.generation} round {v.round} "
                f"match {v.match} (a={v.a} b={v.b}), the others for run {first.run!r} generation "
                f"{first.generation} round {first.round} match {first.match} (a={first.a} "
                f"b={first.b}); aggregate one match at a time")
        if v.vote not in VOTE_SCORE:
            raise ValueError(f"{v.where}: vote {v.vote!r} is not one of {', '.join(VOTES)}")
        if v.rater in raters:
            raise ValueError(f"{v.where}: rater {v.rater!r} has two votes on match {v.match}; "
                             "merge a rater's votes first (merge_votes)")
        raters.add(v.rater)
    total = sum(VOTE_SCORE[v.vote] for v in votes)
    n = len(votes)
    tie = total == 0
    a_wins = total > 0 if not tie else bool(rng.integers(0, 2) == 0)
    winner, loser = (first.a, first.b) if a_wins else (first.b, first.a)
    clearly = abs(total) >= CLEARLY_MEAN * n  # |mean| >= 1.5 without rounding the mean
    return Result(Match(first.round, first.match, first.a, first.b), winner, loser, clearly,
                  mean=total / n, n_votes=n, tie_broken=tie)
