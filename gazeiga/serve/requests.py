"""What a served request may carry, checked once at the door: a vote's JSON becomes a typed `VoteRequest`
(the `GivenVote` the run records, with the match built here) or a `Refused` 4xx naming the field. Nothing
past this module sees a raw body."""

from __future__ import annotations

from dataclasses import dataclass

from gazeiga.errors import BallotError
from gazeiga.ga.tournament import Match
from gazeiga.ga.votes import VOTES
from gazeiga.review.desk import GivenVote

MAX_COMMENT = 500          # characters of a comment
MAX_ID = 10**6             # generations, rounds, matches and individual ids are below this
FIELDS = ("generation", "round", "match", "a", "b", "vote", "comment", "seconds", "rater")


class Refused(Exception):
    """A request that changes nothing: an HTTP status and a short reason for the rater."""

    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


@dataclass(frozen=True)
class VoteRequest:
    """A checked vote of the link's rater: what the run records, and the seconds the rater took (the panel's)."""

    given: GivenVote
    seconds: float


def parse_vote(data, rater: str) -> VoteRequest:
    """The vote request of `rater` (whose link it came by) from its parsed JSON. Refused 400 names the first
    bad field; 403 when the body names another rater."""
    if not isinstance(data, dict):
        raise Refused(400, "the body must be a JSON object")
    extra = sorted(set(data) - set(FIELDS))
    if extra:
        raise Refused(400, f"unknown field {str(extra[0])[:40]!r}")
    claimed = data.get("rater", rater)
    if not isinstance(claimed, str):
        raise Refused(400, "field rater: must be text")
    if claimed != rater:
        raise Refused(403, f"this link votes as {rater}, not as {claimed[:40]}")
    generation = _whole(data, "generation", 0)
    match = _match(data)
    if data.get("vote") not in VOTES:
        raise Refused(400, f"field vote: must be one of {', '.join(VOTES)}")
    comment = _comment(data.get("comment", ""))
    seconds = data.get("seconds", 0)
    if not (isinstance(seconds, (int, float)) and not isinstance(seconds, bool) and 0 <= seconds < 86400):
        raise Refused(400, "field seconds: must be a number of seconds >= 0, under a day")
    try:
        given = GivenVote(rater, generation, match, data["vote"], comment)
    except (ValueError, BallotError) as e:
        raise Refused(400, f"field {e}"[:160]) from None
    return VoteRequest(given, float(seconds))


def _whole(data: dict, key: str, minimum: int) -> int:
    value = data.get(key)
    if not (isinstance(value, int) and not isinstance(value, bool) and minimum <= value < MAX_ID):
        raise Refused(400, f"field {key}: must be a whole number from {minimum} to {MAX_ID - 1}")
    return value


def _match(data: dict) -> Match:
    """The match as the rater was shown it: round and number from 1, two different individuals."""
    rnd, number = _whole(data, "round", 1), _whole(data, "match", 1)
    a, b = _whole(data, "a", 0), _whole(data, "b", 0)
    if a == b:
        raise Refused(400, "fields a and b: must be two different individuals")
    return Match(rnd, number, a, b)


def _comment(comment) -> str:
    ok = isinstance(comment, str) and len(comment) <= MAX_COMMENT and \
        not any(ord(c) < 32 and c not in "\t\n" or ord(c) == 127 for c in comment)
    if ok:
        try:
            comment.encode("utf-8")   # a lone surrogate ("\ud800") is JSON but no text the journal can hold
        except UnicodeEncodeError:
            ok = False
    if not ok:
        raise Refused(400, f"field comment: must be text of at most {MAX_COMMENT} characters, no control characters")
    return comment
