"""Ballot CSV: a blank ballot of the open round out, filled-in votes back in, checked whole.

A ballot lists the open matches of one tournament round, one row per match, with an empty `vote`
column. Raters fill it in (an editor, a spreadsheet, the review page) whenever they like;
`parse_votes` checks the whole file against the round that is open now and returns its votes, or
raises one `BallotError` and returns nothing.

Format: header `run,generation,round,match,a,b,video,rater,vote,comment`; `a` and `b` are the
individual ids shown left and right in `video`; `vote` is one of `A-1 A-2 B-2 B-1` (case and
surrounding spaces ignored, empty = not voted); UTF-8 with or without BOM, LF or CRLF.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

from gazeiga.errors import BallotError, Need
from gazeiga.formats import fields, shown
from gazeiga.fsio import atomic_write_text, read_input
from gazeiga.ga.tournament import Match
from gazeiga.ga.votes import VOTES, Vote, rater_name

HEADER = ("run", "generation", "round", "match", "a", "b", "video", "rater", "vote", "comment")
FRESH = Need("fresh-ballot", "get a fresh ballot of the open round")   # the fix of most bad rows
_INT_COLUMNS = ("generation", "round", "match", "a", "b")
# A cell that a spreadsheet would run as a formula is written with a leading apostrophe (shown as
# text); reading a ballot takes that apostrophe off again.
FORMULA_LEADS = ("=", "+", "-", "@", "\t", "\r")


@dataclass(frozen=True)
class OpenRound:
    """The round of the tournament that is open for votes: its matches by number, and the pair video
    of each (a path relative to the run directory)."""

    run: str
    generation: int
    round: int
    matches: dict[int, Match]
    videos: dict[int, str]

    @property
    def name(self) -> str:
        """The run's name: `run` without the `#id` a run adds to tell two runs of one name apart."""
        return self.run.rpartition("#")[0] if "#" in self.run else self.run

    def __post_init__(self) -> None:
        for number, match in self.matches.items():
            if (match.round, match.number) != (self.round, number) or number not in self.videos:
                raise ValueError(f"OpenRound g{self.generation} r{self.round}: match key {number} holds {match}")


# ---------------------------------------------------------------------------------------------
# Ballot out


def cell_out(value) -> str:
    """A cell as written: text a spreadsheet would take for a formula gets a leading apostrophe."""
    text = str(value)
    return "'" + text if text.startswith(FORMULA_LEADS) else text


def cell_in(text: str) -> str:
    """A cell as read: the apostrophe `cell_out` put before a formula lead is taken off."""
    return text[1:] if text.startswith("'") and text[1:].startswith(FORMULA_LEADS) else text


def ballot_rows(open_round: OpenRound, rater: str = "", filled: Mapping[int, tuple[str, str]] | None = None
                ) -> list[list[str]]:
    """The cells of each data row as written (`cell_out` applied), one row per open match in match order:
    the rater prefilled if given; vote and comment from `filled` (match -> (vote, comment)), else empty."""
    filled = filled or {}
    rows = []
    for number in sorted(open_round.matches):
        match = open_round.matches[number]
        vote, comment = filled.get(number, ("", ""))
        rows.append([cell_out(c) for c in (open_round.run, open_round.generation, open_round.round, number,
                                           match.a, match.b, open_round.videos[number], rater.strip(),
                                           vote, comment)])
    return rows


def row_text(cells: Sequence[str], *, quote_all: bool | None = None) -> str:
    """One ballot line with its LF: csv's minimal quoting, or every cell quoted when a cell holds a CR
    (`quote_all=None`): with an LF terminator csv leaves a lone CR unquoted, and readers take it as a
    line end."""
    if quote_all is None:
        quote_all = any("\r" in c for c in cells)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n", quoting=csv.QUOTE_ALL if quote_all else csv.QUOTE_MINIMAL).writerow(cells)
    return buf.getvalue()


def ballot_text(open_round: OpenRound, rater: str = "", filled: Mapping[int, tuple[str, str]] | None = None) -> str:
    """The ballot CSV (UTF-8 text, LF, no BOM): header, then one row per open match in match order,
    with the rater prefilled if given, and vote and comment from `filled` (a blank ballot without)."""
    return row_text(HEADER) + "".join(row_text(row) for row in ballot_rows(open_round, rater, filled))


def write_ballot(path: Path | str, open_round: OpenRound, rater: str = "") -> None:
    """Write `ballot_text(open_round, rater)` to `path` atomically."""
    atomic_write_text(path, ballot_text(open_round, rater))


# ---------------------------------------------------------------------------------------------
# Votes in


class _BadRow(Exception):
    """The first problem of one row, as `reason; fix`: a message's parts (`errors.GazeigaError`; internal)."""


def parse_votes(path: Path | str, open_round: OpenRound, *, default_rater: str | None = None,
                data: bytes | None = None) -> list[Vote]:
    """Read a filled ballot and check every row against `open_round`; return its votes in file order.

    Rows with an empty vote, and rows whose cells are all empty, are skipped. A row with no rater
    takes `default_rater`. The same rater voting the same on a match twice counts once. If any row
    is bad, raises one BallotError `file:line: reason; fix (and N more bad rows)` and returns nothing.
    `data`: the file's bytes, when the caller has read them already (`read_ballot`).
    """
    source = str(path)
    text = _decode(path, read_ballot(path) if data is None else data)
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    bad: list[tuple] = []    # each bad row's message, as its parts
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
            if "field larger than field limit" in str(e):
                bad.append((f"{source}:{line}: a cell is longer than {csv.field_size_limit()} characters; "
                            "shorten the comment (or the cell that ran on)",))
            else:
                bad.append((f"{source}:{reader.line_num}: not valid CSV ({e}); check the quotes around this cell",))
            break
        if not header_done:
            header_done = True
            problem = _header_problem(cells)
            if problem:
                raise BallotError(f"{source}:{line}: ", *problem)
            continue
        if not any(c.strip() for c in cells):
            continue  # empty rows: spreadsheets append them
        try:
            vote = _row_vote(cells, line, source, open_round, default_rater)
        except _BadRow as e:
            bad.append((f"{source}:{line}: ", *e.args))
            continue
        if vote is None:
            continue
        first = seen.get((vote.rater, vote.match))
        if first is None:
            seen[(vote.rater, vote.match)] = vote
            votes.append(vote)
        elif first.vote != vote.vote:
            bad.append((f"{source}:{line}: rater {vote.rater!r} voted {first.vote} on match "
                        f"{vote.match} at line {first.line} and {vote.vote} here; keep one of the two rows",))
    if not header_done:
        raise BallotError(f"{source}:1: the file is empty; ", *_EXACT)
    if bad:
        more = len(bad) - 1
        suffix = f" (and {more} more bad row{'s' if more > 1 else ''})" if more else ""
        raise BallotError(*bad[0], suffix)
    return votes


def read_ballot(path: Path | str) -> bytes:
    """The bytes of a ballot file: a regular file of at most 16 MB (a FIFO or device is never opened)."""
    return read_input(path, "ballot", error=BallotError)


def _decode(path: Path | str, data: bytes) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise BallotError(f"{path}:{line}: the file is not UTF-8 text; "
                          "save it as CSV with UTF-8 encoding") from None


_EXACT = (f"the header must be exactly {','.join(HEADER)} (", FRESH, ")")


def _header_problem(cells: Sequence[str]) -> tuple | None:
    """None if the header is the contract's (spaces and trailing empty cells aside), else why not (parts)."""
    names = [c.strip() for c in cells]
    while names and not names[-1]:
        names.pop()
    if names == list(HEADER):
        return None
    if len(names) == 1 and (";" in names[0] or "\t" in names[0]):
        sep = "';'" if ";" in names[0] else "tabs"
        return f"cells are separated by {sep}, not commas; save as CSV with commas: ", *_EXACT
    if not names:
        return "the header line is empty; ", *_EXACT

    def listed(what: str, cols: list[str]) -> str:
        names_shown = ", ".join(repr(c) if c else "(empty)" for c in cols)
        return f"{what} column{'s' if len(cols) > 1 else ''} {names_shown}"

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
    return f"header has {' and '.join(parts)}; ", *_EXACT


def _row_vote(cells: list[str], line: int, source: str, open_round: OpenRound,
              default_rater: str | None) -> Vote | None:
    """The vote of one data row, None if not voted; raises _BadRow with the row's first problem."""
    cells = [cell_in(c.strip()) for c in cells]
    while len(cells) > len(HEADER) and not cells[-1]:
        cells.pop()
    if len(cells) != len(HEADER):
        raise _BadRow(f"row has {len(cells)} cells, the header has {len(HEADER)}; check for a "
                      "missing or extra comma (a comment with commas must be in double quotes)")
    row = dict(zip(HEADER, cells))
    if not row["vote"]:
        return None
    try:
        vote = fields.choice(row["vote"], VOTES, fold=str.upper)
    except fields.Bad as e:
        raise _BadRow(f"vote {e} (leave it empty to skip the match)") from None
    run = row["run"]
    if run != open_round.run:
        raise _BadRow(*_other_run(run, open_round.run))
    n = {}
    for col in _INT_COLUMNS:
        try:
            n[col] = fields.whole_text(row[col])
        except fields.Bad as e:
            raise _BadRow(f"{col} {e}; copy the {col} column from a fresh ballot (", FRESH, ")") from None
    here = (n["generation"], n["round"])
    if here != (open_round.generation, open_round.round):
        state = "closed" if here < (open_round.generation, open_round.round) else "not open yet"
        raise _BadRow(f"this row's round is {state} (generation {here[0] + 1} round {here[1]}: generation cell "
                      f"{here[0]}, counted from 0 as in gen-000); the open round is generation "
                      f"{open_round.generation + 1} round {open_round.round}: ", FRESH)
    ref = open_round.matches.get(n["match"])
    if ref is None:
        open_list = ", ".join(str(m) for m in sorted(open_round.matches)) or "none"
        raise _BadRow(f"generation {here[0] + 1} round {here[1]} has no open match {n['match']} "
                      f"(open: {open_list}); copy the match column from a fresh ballot")
    if (n["a"], n["b"]) != (ref.a, ref.b):
        if (n["a"], n["b"]) == (ref.b, ref.a):
            raise _BadRow(f"match {ref.number} has a={ref.a} (left) and b={ref.b} (right), this row "
                          "has them swapped; put them back: a and b say which side is which")
        raise _BadRow(f"match {ref.number} is a={ref.a} b={ref.b}, this row says a={n['a']} "
                      f"b={n['b']}; copy a and b from a fresh ballot")
    expected = open_round.videos[ref.number]
    if row["video"] != expected:
        what = "is empty" if not row["video"] else f"{shown(row['video'])} is not match {ref.number}'s pair"
        raise _BadRow(f"the video cell {what}: it is {expected}; copy the video column from a fresh ballot "
                      "(a changed video would credit the vote to the wrong clips)")
    rater = row["rater"] or (default_rater or "").strip()
    if not rater:
        raise _BadRow("no rater; write your name in the rater column")
    try:
        rater = rater_name(rater)
    except BallotError as e:
        raise _BadRow(f"{e} in the rater column") from None
    return Vote(run=run, generation=here[0], round=here[1], match=ref.number, a=ref.a, b=ref.b,
                rater=rater, vote=vote, comment=row["comment"], line=line, source=source)


def _other_run(cell: str, run: str) -> tuple:
    """Why a run cell (`name#id`, the id made when the run was created) is not this run's."""
    if not cell:
        return f"the run cell is empty, this run is {run!r}; copy the rows from a fresh ballot (", FRESH, ")"
    name, has_id, ident = cell.rpartition("#") if "#" in cell else (cell, "", "")
    our_name, _, our_id = run.rpartition("#") if "#" in run else (run, "", "")
    if name == our_name and has_id:
        return (f"ballot is from another run also named {name!r} (run id {ident}; this run's id is {our_id}); "
                "ingest it into the run it came from"),
    if name == our_name:
        return f"the run cell {cell!r} lacks this run's id ({run!r}); copy the rows from a fresh ballot (", FRESH, ")"
    return f"ballot is for run {shown(cell)}, this run is {run!r}; ingest it into run {shown(cell)}",
