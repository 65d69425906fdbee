"""The vote desk's values: an interactive vote as one typed value (who, on which match as it was shown,
what answer) and the typed reasons a vote is refused. The served review builds a `GivenVote` from a
checked request and `Run.record_votes` answers each with None (recorded) or a `Refusal`."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from gazeiga.ga.tournament import Match
from gazeiga.ga.votes import VOTES, rater_name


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
