"""Ballot CSV out, vote CSV in: validation against the open round, aggregation of several raters.

A ballot lists the open matches of one tournament round, one row per match, with an empty `vote`
column. Raters fill it in (an editor, a spreadsheet) whenever they like; `parse_votes` checks the whole
file against the round that is open now and returns the votes, or raises one `BallotError` and returns
nothing. `merge_votes` folds them into the votes already recorded; `aggregate` turns the votes of one
match into its outcome.

Contract (DESIGN section 4): header `run,generation,round,match,a,b,video,rater,vote,comment`; `a` and
`b` are the individual ids shown left and right in `video`; `vote` is one of `A-1 A-2 B-2 B-1` (case and
surrounding spaces ignored, empty = not voted); UTF-8 with or without BOM, LF or CRLF.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from gazeiga.errors import BallotError
from gazeiga.fsio import atomic_write_text

HEADER = ("run", "generation", "round", "match", "a", "b", "video", "rater", "vote", "comment")
VOTES = ("A-1", "A-2", "B-2", "B-1")
# Score of each vote from A's point of view; the mean over raters decides a match.
VOTE_SCORE = {"A-1": +2, "A-2": +1, "B-2": -1, "B-1": -2}
CLEARLY_MEAN = 1.5  # |mean| >= this is a clear win (e_wide instead of e_narrow)

FRESH_BALLOT = "get a fresh ballot with `gazeiga ballot RUN`"
_INT_COLUMNS = ("generation", "round", "match", "a", "b")
_WHOLE_NUMBER = re.compile(r"[0-9]+")


@dataclass(frozen=True)
class MatchRef:
    """One open match: individuals `a` (left) and `b` (right) of `video` (relative to the run dir)."""

    generation: int
    round: int
    match: int
    a: int
    b: int
    video: str


@dataclass(frozen=True)
class OpenRound:
    """The round of the tournament that is open for votes; `matches` maps match number -> MatchRef."""

    run: str
    generation: int
    round: int
    matches: dict[int, MatchRef]

    def __post_init__(self) -> None:
        for number, ref in self.matches.items():
            if (ref.generation, ref.round, ref.match) != (self.generation, self.round, number):
                raise ValueError(
                    f"OpenRound g{self.generation} r{self.round}: match key {number} holds {ref}")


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


@dataclass(frozen=True)
class MatchOutcome:
    """Result of one match: ids of `winner` and `loser`, `mean` score from a's point of view."""

    winner: int
    loser: int
    clearly: bool
    mean: float
    n_votes: int
    tie_broken: bool


# ---------------------------------------------------------------------------------------------
# Ballot out


def ballot_text(open_round: OpenRound, rater: str = "") -> str:
    """The ballot CSV (UTF-8 text, LF, no BOM): header, then one row per open match in match order,
    with the rater prefilled if given and empty vote and comment."""
    buf = io.StringIO()
    minimal = csv.writer(buf, lineterminator="\n")
    quote_all = csv.writer(buf, lineterminator="\n", quoting=csv.QUOTE_ALL)
    minimal.writerow(HEADER)
    for number in sorted(open_round.matches):
        ref = open_round.matches[number]
        row = [open_round.run, open_round.generation, open_round.round, number,
               ref.a, ref.b, ref.video, rater.strip(), "", ""]
        # With an LF terminator csv leaves a lone CR unquoted, and readers take it as a line end.
        (quote_all if any("\r" in str(c) for c in row) else minimal).writerow(row)
    return buf.getvalue()


def write_ballot(path: Path | str, open_round: OpenRound, rater: str = "") -> None:
    """Write `ballot_text(open_round, rater)` to `path` atomically."""
    atomic_write_text(path, ballot_text(open_round, rater))


# ---------------------------------------------------------------------------------------------
# Votes in


class _BadRow(Exception):
    """The first problem of one row, as `reason; fix` (internal)."""


def parse_votes(path: Path | str, open_round: OpenRound, *,
                default_rater: str | None = None) -> list[Vote]:
    """Read a filled ballot and check every row against `open_round`; return its votes in file order.

    Rows with an empty vote, and rows whose cells are all empty, are skipped. A row with no rater
    takes `default_rater`. The same rater voting the same on a match twice counts once. If any row
    is bad, raises one BallotError `file:line: reason; fix (and N more bad rows)` and returns nothing.
    """
    source = str(path)
    text = _read_text(path)
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    bad: list[str] = []
    votes: list[Vote] = []
    seen: dict[tuple[str, int], Vote] = {}
    header_done = False
    while True:
        line = reader.line_num + 1  # first physical line of the next row
        try:
            cells = next(reader)
        except StopIteration:
            break
        except csv.Error as e:
            bad.append(f"{source}:{reader.line_num}: not valid CSV ({e}); "
                       "check the quotes around this cell")
            break
        if not header_done:
            header_done = True
            problem = _header_problem(cells)
            if problem:
                raise BallotError(f"{source}:{line}: {problem}")
            continue
        if not any(c.strip() for c in cells):
            continue  # empty rows: spreadsheets append them
        try:
            vote = _row_vote(cells, line, source, open_round, default_rater)
        except _BadRow as e:
            bad.append(f"{source}:{line}: {e}")
            continue
        if vote is None:
            continue
        first = seen.get((vote.rater, vote.match))
        if first is None:
            seen[(vote.rater, vote.match)] = vote
            votes.append(vote)
        elif first.vote != vote.vote:
            bad.append(f"{source}:{line}: rater {vote.rater!r} voted {first.vote} on match "
                       f"{vote.match} at line {first.line} and {vote.vote} here; "
                       "keep one of the two rows")
    if not header_done:
        raise BallotError(f"{source}:1: the file is empty; the header must be exactly "
                          f"{','.join(HEADER)} ({FRESH_BALLOT})")
    if bad:
        more = len(bad) - 1
        suffix = f" (and {more} more bad row{'s' if more > 1 else ''})" if more else ""
        raise BallotError(bad[0] + suffix)
    return votes


def _read_text(path: Path | str) -> str:
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise BallotError(f"{path}: cannot read the file ({e.strerror}); check the path") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise BallotError(f"{path}:{line}: the file is not UTF-8 text; "
                          "save it as CSV with UTF-8 encoding") from None


def _header_problem(cells: Sequence[str]) -> str | None:
    """None if the header is the contract's (spaces and trailing empty cells aside), else why not."""
    names = [c.strip() for c in cells]
    while names and not names[-1]:
        names.pop()
    if names == list(HEADER):
        return None
    exact = f"the header must be exactly {','.join(HEADER)} ({FRESH_BALLOT})"
    if len(names) == 1 and (";" in names[0] or "\t" in names[0]):
        sep = "';'" if ";" in names[0] else "tabs"
        return f"cells are separated by {sep}, not commas; save as CSV with commas: {exact}"
    if not names:
        return f"the header line is empty; {exact}"

    def listed(what: str, cols: list[str]) -> str:
        shown = ", ".join(repr(c) if c else "(empty)" for c in cols)
        return f"{what} column{'s' if len(cols) > 1 else ''} {shown}"

    unexpected = [n for n in names if n not in HEADER]
    missing = [h for h in HEADER if h not in names]
    twice = [h for h in HEADER if names.count(h) > 1]
    parts = []
    if unexpected:
        parts.append(listed("unexpected", unexpected))
    if missing:
        parts.append(listed("missing", missing))
    if twice:
        parts.append(listed("repeated", twice))
    if not parts:
        parts.append("columns in a different order")
    return f"header has {' and '.join(parts)}; {exact}"


def _row_vote(cells: list[str], line: int, source: str, open_round: OpenRound,
              default_rater: str | None) -> Vote | None:
    """The vote of one data row, None if not voted; raises _BadRow with the row's first problem."""
    cells = [c.strip() for c in cells]
    while len(cells) > len(HEADER) and not cells[-1]:
        cells.pop()
    if len(cells) != len(HEADER):
        raise _BadRow(f"row has {len(cells)} cells, the header has {len(HEADER)}; check for a "
                      "missing or extra comma (a comment with commas must be in double quotes)")
    row = dict(zip(HEADER, cells))
    if not row["vote"]:
        return None
    vote = row["vote"].upper()
    if vote not in VOTE_SCORE:
        raise _BadRow(f"vote {row['vote']!r} is not one of {', '.join(VOTES)} "
                      "(leave it empty to skip the match)")
    run = row["run"]
    if run != open_round.run:
        if not run:
            raise _BadRow(f"the run cell is empty, this run is {open_round.run!r}; "
                          f"copy the rows from a fresh ballot ({FRESH_BALLOT})")
        raise _BadRow(f"ballot is for run {run!r}, this run is {open_round.run!r}; "
                      f"ingest it into run {run!r}")
    n = {}
    for col in _INT_COLUMNS:
        if not _WHOLE_NUMBER.fullmatch(row[col]):
            raise _BadRow(f"{col} {row[col]!r} is not a whole number; "
                          f"copy the {col} column from a fresh ballot ({FRESH_BALLOT})")
        n[col] = int(row[col])
    here = (n["generation"], n["round"])
    if here != (open_round.generation, open_round.round):
        state = "closed" if here < (open_round.generation, open_round.round) else "not open yet"
        raise _BadRow(f"generation {here[0]} round {here[1]} is {state}; the open round is "
                      f"generation {open_round.generation} round {open_round.round}: {FRESH_BALLOT}")
    ref = open_round.matches.get(n["match"])
    if ref is None:
        open_list = ", ".join(str(m) for m in sorted(open_round.matches)) or "none"
        raise _BadRow(f"generation {here[0]} round {here[1]} has no open match {n['match']} "
                      f"(open: {open_list}); copy the match column from a fresh ballot")
    if (n["a"], n["b"]) != (ref.a, ref.b):
        if (n["a"], n["b"]) == (ref.b, ref.a):
            raise _BadRow(f"match {ref.match} has a={ref.a} (left) and b={ref.b} (right), this row "
                          "has them swapped; put them back: a and b say which side is which")
        raise _BadRow(f"match {ref.match} is a={ref.a} b={ref.b}, this row says a={n['a']} "
                      f"b={n['b']}; copy a and b from a fresh ballot")
    rater = row["rater"] or (default_rater or "").strip()
    if not rater:
        raise _BadRow("no rater; write your name in the rater column")
    return Vote(run=run, generation=here[0], round=here[1], match=ref.match, a=ref.a, b=ref.b,
                rater=rater, vote=vote, comment=row["comment"], line=line, source=source)


# ---------------------------------------------------------------------------------------------
# Merging and aggregation


def merge_votes(existing: Sequence[Vote], new: Iterable[Vote], *,
                replace: bool = False) -> tuple[list[Vote], int, int]:
    """Fold `new` votes into `existing` (neither is modified); returns (merged, added, unchanged).

    One vote per `Vote.key` (run, generation, round, match, rater). A new vote equal in value to the
    recorded one is unchanged (the comment is not compared). A different value raises BallotError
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
            at = f" at {old.where}" if old.source or old.line else ""
            raise BallotError(
                f"{v.where}: rater {v.rater!r} already voted {old.vote}{at} on generation "
                f"{v.generation} round {v.round} match {v.match}, this row says {v.vote}; ingest "
                "with `--replace` to let the new vote replace the old one, or fix the row")
    merged = [v for v in existing if v.key not in fresh] + list(fresh.values())
    return merged, len(fresh), unchanged


def aggregate(votes: Sequence[Vote], rng: np.random.Generator) -> MatchOutcome:
    """Outcome of one match from its raters' votes (at least one, one per rater).

    The mean score (+2 +1 -1 -2 from a's side) decides: > 0 a wins, < 0 b wins; `|mean| >= 1.5` is
    a clear win. A tie (mean 0) takes exactly one draw from `rng` and is never clear; otherwise
    `rng` is not used.
    """
    votes = list(votes)
    if not votes:
        raise BallotError("no votes to aggregate; a match needs at least one vote")
    first = votes[0]
    raters: set[str] = set()
    for v in votes:
        if (v.run, v.generation, v.round, v.match, v.a, v.b) != (
                first.run, first.generation, first.round, first.match, first.a, first.b):
            raise BallotError(
                f"{v.where}: vote is for run {v.run!r} generation {v.generation} round {v.round} "
                f"match {v.match} (a={v.a} b={v.b}), the others for run {first.run!r} generation "
                f"{first.generation} round {first.round} match {first.match} (a={first.a} "
                f"b={first.b}); aggregate one match at a time")
        if v.vote not in VOTE_SCORE:
            raise BallotError(f"{v.where}: vote {v.vote!r} is not one of {', '.join(VOTES)}; "
                              "normalise votes with parse_votes")
        if v.rater in raters:
            raise BallotError(f"{v.where}: rater {v.rater!r} has two votes on match {v.match}; "
                              "merge votes with merge_votes first")
        raters.add(v.rater)
    total = sum(VOTE_SCORE[v.vote] for v in votes)
    n = len(votes)
    tie = total == 0
    a_wins = total > 0 if not tie else bool(rng.integers(0, 2) == 0)
    winner, loser = (first.a, first.b) if a_wins else (first.b, first.a)
    clearly = abs(total) >= CLEARLY_MEAN * n  # |mean| >= 1.5 without rounding the mean
    return MatchOutcome(winner=winner, loser=loser, clearly=clearly, mean=total / n, n_votes=n,
                        tie_broken=tie)
