"""Ballot CSV: round trips through real files, every kind of bad row, aggregation, merging."""

from __future__ import annotations

import csv
import dataclasses
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gazeiga.errors import BallotError
from gazeiga.formats.ballot_csv import FRESH, HEADER, OpenRound, ballot_text, parse_votes, write_ballot
from gazeiga.ga.tournament import Match
from gazeiga.ga.votes import VOTES, Vote, merge_votes

RUN = "crossing-01"


def open_round(generation: int = 1, round_: int = 2) -> OpenRound:
    pairs = {1: (3, 6), 2: (7, 0)}
    matches = {m: Match(round_, m, a, b) for m, (a, b) in pairs.items()}
    videos = {m: f"pairs/g{generation:03d}-r{round_}-m{m}.mp4" for m in pairs}
    return OpenRound(RUN, generation, round_, matches, videos)


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def write_rows(path: Path, rows: list[dict[str, str]], *, header=HEADER, bom=False, crlf=False,
               trailing: str = "") -> Path:
    """Write rows (dicts over `header`) as a spreadsheet or editor might, plus raw `trailing` text."""
    with open(path, "w", newline="", encoding="utf-8-sig" if bom else "utf-8") as f:
        end = "\r\n" if crlf else "\n"
        csv.writer(f, lineterminator=end).writerow(header)
        for row in rows:
            cells = [row.get(h, "") for h in header]
            quoting = csv.QUOTE_ALL if any("\r" in c for c in cells) else csv.QUOTE_MINIMAL
            csv.writer(f, lineterminator=end, quoting=quoting).writerow(cells)
        f.write(trailing)
    return path


def good_row(m: int = 1, vote: str = "A-2", rater: str = "ann", **over) -> dict[str, str]:
    """A valid row for match m of the open round; keyword overrides replace cells."""
    ref = open_round().matches[m]
    row = {"run": RUN, "generation": "1", "round": "2", "match": str(m), "a": str(ref.a),
           "b": str(ref.b), "video": open_round().videos[m], "rater": rater, "vote": vote, "comment": ""}
    row.update(over)
    return row


def filled_ballot(tmp_path: Path, votes: dict[int, str], rater: str = "ann", **write) -> Path:
    """write_ballot, then fill the vote column the way a rater would."""
    path = tmp_path / "votes.csv"
    write_ballot(path, open_round(), rater=rater)
    rows = read_rows(path)
    for row in rows:
        row["vote"] = votes.get(int(row["match"]), "")
    return write_rows(path, rows, **write)


def vote(match=1, rater="ann", v="A-2", comment="", line=0, source="", round_=2) -> Vote:
    a, b = open_round().matches[match].a, open_round().matches[match].b
    return Vote(RUN, 1, round_, match, a, b, rater, v, comment, line, source)


# ---------------------------------------------------------------------------------------------
# Ballot out and round trips


def test_ballot_text_lists_open_matches_with_empty_votes():
    lines = ballot_text(open_round(), rater="ann").split("\n")[:-1]
    assert lines[0] == ",".join(HEADER)
    assert lines[1:] == [f"{RUN},1,2,1,3,6,pairs/g001-r2-m1.mp4,ann,,",
                         f"{RUN},1,2,2,7,0,pairs/g001-r2-m2.mp4,ann,,"]
    assert ballot_text(open_round()).splitlines()[1] == f"{RUN},1,2,1,3,6,pairs/g001-r2-m1.mp4,,,"


def test_write_ballot_writes_atomically(tmp_path):
    path = tmp_path / "ballots" / "g001-r2.csv"
    write_ballot(path, open_round(), rater="bo")
    assert path.read_text(encoding="utf-8") == ballot_text(open_round(), rater="bo")
    assert [p.name for p in path.parent.iterdir()] == ["g001-r2.csv"]


def test_round_trip(tmp_path):
    path = filled_ballot(tmp_path, {1: "A-1", 2: "B-2"})
    got = parse_votes(path, open_round())
    assert got == [vote(1, v="A-1"), vote(2, v="B-2")]
    assert [(v.line, v.source) for v in got] == [(2, str(path)), (3, str(path))]


def test_unvoted_rows_are_skipped(tmp_path):
    assert parse_votes(filled_ballot(tmp_path, {2: "B-1"}), open_round()) == [vote(2, v="B-1")]
    assert parse_votes(filled_ballot(tmp_path, {}), open_round()) == []


@pytest.mark.parametrize("bom", [False, True])
@pytest.mark.parametrize("crlf", [False, True])
def test_bom_and_crlf_accepted(tmp_path, bom, crlf):
    path = filled_ballot(tmp_path, {1: "A-1", 2: "B-2"}, bom=bom, crlf=crlf)
    assert path.read_bytes().startswith(b"\xef\xbb\xbf") == bom
    assert (b"\r\n" in path.read_bytes()) == crlf
    assert parse_votes(path, open_round()) == [vote(1, v="A-1"), vote(2, v="B-2")]


@pytest.mark.parametrize("written, canonical",
                         [("a-1", "A-1"), (" A-2 ", "A-2"), ("\tb-2", "B-2"), ("b-1  ", "B-1")])
def test_vote_case_and_spaces_ignored(tmp_path, written, canonical):
    path = filled_ballot(tmp_path, {1: written})
    assert [v.vote for v in parse_votes(path, open_round())] == [canonical]


def test_cell_whitespace_trailing_empty_rows_and_columns_tolerated(tmp_path):
    row = {k: f"  {v} " for k, v in good_row(comment="nice").items()}
    path = write_rows(tmp_path / "v.csv", [row], trailing=",,,,,,,,,\n\n,,,,,,,,,,,\r\n   ,\n")
    assert parse_votes(path, open_round()) == [vote(comment="nice")]
    # a spreadsheet that saved two extra empty columns everywhere
    text = "".join(line + ",,\n" for line in path.read_text().splitlines())
    (tmp_path / "w.csv").write_text(text)
    assert parse_votes(tmp_path / "w.csv", open_round()) == [vote(comment="nice")]


def test_comment_with_commas_quotes_and_newline_keeps_line_numbers(tmp_path):
    rows = [good_row(1, comment='eyes lag, "too slow"\nsecond line'), good_row(2, vote="b-1")]
    got = parse_votes(write_rows(tmp_path / "v.csv", rows), open_round())
    assert got[0].comment == 'eyes lag, "too slow"\nsecond line'
    assert [v.line for v in got] == [2, 4]  # the comment spans physical lines 2-3


def test_default_rater_fills_empty_rater_cells_only(tmp_path):
    path = write_rows(tmp_path / "v.csv", [good_row(1, rater=""), good_row(2, rater="cy")])
    got = parse_votes(path, open_round(), default_rater="dee")
    assert [v.rater for v in got] == ["dee", "cy"]


def test_identical_duplicates_collapse(tmp_path):
    path = write_rows(tmp_path / "v.csv", [good_row(1), good_row(2), good_row(1, vote=" a-2")])
    assert parse_votes(path, open_round()) == [vote(1), vote(2)]


# ---------------------------------------------------------------------------------------------
# Bad rows: one line `file:line: reason; fix`, nothing returned

BAD_ROWS = {
    "bad vote": ([good_row(vote="A3")], 2,
                 "vote must be one of A-1, A-2, B-2, B-1, got 'A3' (leave it empty to skip the match)"),
    "wrong run": ([good_row(run="other-run")], 2,
                  "ballot is for run 'other-run', this run is 'crossing-01'; "),
    "empty run": ([good_row(run="")], 2, "the run cell is empty"),
    "closed round": ([good_row(round="1")], 2,
                     "this row's round is closed (generation 2 round 1: generation cell 1, counted from 0 as in "
                     "gen-000); the open round is generation 2 round 2: get a fresh ballot of the open round"),
    "closed generation": ([good_row(generation="0", round="3")], 2,
                          "this row's round is closed (generation 1 round 3: generation cell 0"),
    "not yet open": ([good_row(generation="2", round="1")], 2,
                     "this row's round is not open yet (generation 3 round 1: generation cell 2, counted from 0 "
                     "as in gen-000); the open round is generation 2 round 2"),
    "unknown match": ([good_row(), good_row(match="9")], 3,
                      "generation 2 round 2 has no open match 9 (open: 1, 2); "),
    "swapped a/b": ([good_row(a="6", b="3")], 2,
                    "match 1 has a=3 (left) and b=6 (right), this row has them swapped; "),
    "wrong a/b": ([good_row(a="3", b="7")], 2, "match 1 is a=3 b=6, this row says a=3 b=7; "),
    "missing rater": ([good_row(rater=" ")], 2, "no rater; write your name in the rater column"),
    "non-integer match": ([good_row(match="one")], 2, "match must be a whole number, got 'one'; "),
    "non-integer a": ([good_row(a="3.0")], 2, "a must be a whole number, got '3.0'; "),
    "empty generation": ([good_row(generation="")], 2, "generation must be a whole number, got ''; "),
    "5000-digit match": ([good_row(match="9" * 5000)], 2,
                         f"match must be a whole number, got '{'9' * 24}'... (5000 characters); "),
    "another match's video": ([good_row(video="pairs/g001-r2-m2.mp4")], 2,
                              "the video cell 'pairs/g001-r2-m2.mp4' is not match 1's pair: it is "
                              "pairs/g001-r2-m1.mp4; copy the video column from a fresh ballot"),
    "empty video": ([good_row(video="")], 2, "the video cell is empty: it is pairs/g001-r2-m1.mp4; "),
    "conflicting duplicate": ([good_row(1), good_row(2), good_row(1, vote="B-1")], 4,
                              "rater 'ann' voted A-2 on match 1 at line 2 and B-1 here; "
                              "keep one of the two rows"),
}


@pytest.mark.parametrize("rows, line, message", BAD_ROWS.values(), ids=BAD_ROWS.keys())
def test_bad_row_message(tmp_path, rows, line, message):
    path = write_rows(tmp_path / "votes.csv", rows)
    with pytest.raises(BallotError) as e:
        parse_votes(path, open_round())
    text = str(e.value)
    assert text.startswith(f"{path}:{line}: {message}")
    assert "\n" not in text and "more bad row" not in text
    # a fix that is a fresh ballot is carried as that need (the CLI words it as its command), and only then
    assert (e.value.need is FRESH) == (FRESH.text in text)


def test_row_with_missing_cells(tmp_path):
    path = write_rows(tmp_path / "votes.csv", [good_row()])
    with open(path, "a") as f:
        f.write(f"{RUN},1,2,2,7,0,ann,B-2\n")
    with pytest.raises(BallotError, match=r":3: row has 8 cells, the header has 10; "):
        parse_votes(path, open_round())


BAD_HEADERS = {
    "missing": ([h for h in HEADER if h != "rater"], "header has missing column 'rater'; "),
    "unexpected": (["voter" if h == "rater" else h for h in HEADER],
                   "header has unexpected column 'voter' and missing column 'rater'; "),
    "extra": ([*HEADER[:9], "score", "comment"], "header has unexpected column 'score'; "),
    "repeated": ([*HEADER, "vote"], "header has repeated column 'vote'; "),
    "order": ([*HEADER[1:], HEADER[0]], "header has columns in a different order; "),
    "semicolons": ([";".join(HEADER)], "cells are separated by ';', not commas; "),
}


@pytest.mark.parametrize("header, message", BAD_HEADERS.values(), ids=BAD_HEADERS.keys())
def test_bad_header_message(tmp_path, header, message):
    path = write_rows(tmp_path / "votes.csv", [], header=header)
    with pytest.raises(BallotError) as e:
        parse_votes(path, open_round())
    assert str(e.value).startswith(f"{path}:1: {message}")
    assert str(e.value).endswith("the header must be exactly " + ",".join(HEADER)
                                 + " (get a fresh ballot of the open round)")


def test_empty_file(tmp_path):
    (tmp_path / "votes.csv").write_bytes(b"\xef\xbb\xbf")
    with pytest.raises(BallotError, match=r"votes\.csv:1: the file is empty; the header must be"):
        parse_votes(tmp_path / "votes.csv", open_round())


def test_one_bad_row_among_good_rejects_the_whole_file(tmp_path):
    path = write_rows(tmp_path / "votes.csv",
                      [good_row(1), good_row(2, vote="B-3"), good_row(2, rater="bo")])
    before = path.read_bytes()
    recorded = [vote(1, rater="cy")]
    snapshot = list(recorded)
    with pytest.raises(BallotError) as e:
        recorded.extend(parse_votes(path, open_round()))
    assert str(e.value).startswith(f"{path}:3: vote must be one of A-1, A-2, B-2, B-1, got 'B-3'")
    assert str(e.value).endswith("(leave it empty to skip the match)")
    assert recorded == snapshot and path.read_bytes() == before


def test_several_bad_rows_report_the_first_and_count_the_rest(tmp_path):
    rows = [good_row(1, rater=""), good_row(2), good_row(2, match="x"), good_row(1, run="z")]
    path = write_rows(tmp_path / "votes.csv", rows)
    with pytest.raises(BallotError) as e:
        parse_votes(path, open_round())
    assert str(e.value).startswith(f"{path}:2: no rater; ")
    assert str(e.value).endswith(" (and 2 more bad rows)")
    path = write_rows(tmp_path / "votes.csv", rows[:3])
    with pytest.raises(BallotError, match=r"\(and 1 more bad row\)$"):
        parse_votes(path, open_round())


def test_unreadable_and_non_utf8_files(tmp_path):
    with pytest.raises(BallotError, match=r"nope\.csv: cannot read the ballot file"):
        parse_votes(tmp_path / "nope.csv", open_round())
    path = write_rows(tmp_path / "votes.csv", [good_row(), good_row(2, comment="x")])
    path.write_bytes(path.read_bytes().replace(b",x\n", b",caf\xe9\n"))
    with pytest.raises(BallotError, match=r"votes\.csv:3: the file is not UTF-8 text; "):
        parse_votes(path, open_round())


def test_broken_quotes(tmp_path):
    path = write_rows(tmp_path / "votes.csv", [good_row()])
    with open(path, "a") as f:
        f.write(f'{RUN},1,2,2,7,0,v.mp4,ann,B-2,"unterminated\n')
    with pytest.raises(BallotError, match=r"votes\.csv:3: not valid CSV"):
        parse_votes(path, open_round())


printable = st.text(st.characters(blacklist_categories=("Cs", "Cc"), blacklist_characters="\ufeff")
                    | st.sampled_from([",", '"', "\n", "\r", " "]), max_size=20)


names = st.text(st.characters(blacklist_categories=("Cs", "Cc"), blacklist_characters="\ufeff")
                | st.sampled_from([",", '"', " "]), max_size=20)   # a rater's name holds no line break


@settings(max_examples=40, deadline=None)
@given(rater=names.filter(str.strip), comment=printable, v=st.sampled_from(VOTES))
def test_round_trip_any_rater_and_comment(rater, comment, v):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "votes.csv"
        write_ballot(path, open_round(), rater=rater)
        rows = read_rows(path)
        rows[1].update(vote=v.lower(), comment=comment)
        write_rows(path, rows)
        got = parse_votes(path, open_round())
    assert [(g.match, g.rater, g.vote, g.comment) for g in got] == [
        (2, rater.strip(), v, comment.strip())]


# ---------------------------------------------------------------------------------------------
# Votes read from a ballot merge as the run merges them (merge_votes and aggregate: tests/ga/test_votes.py)


def test_merge_is_idempotent(tmp_path):
    path = filled_ballot(tmp_path, {1: "A-1", 2: "B-2"})
    first = parse_votes(path, open_round())
    merged, added, unchanged = merge_votes([], first)
    assert (merged, added, unchanged) == (first, 2, 0)
    again = merge_votes(merged, parse_votes(path, open_round()))
    assert again == (merged, 0, 2)


def test_ballot_text_quotes_a_lone_carriage_return(tmp_path):
    text = ballot_text(open_round(), rater="a\rb")
    assert '"a\rb"' in text and text.count("\n") == 3
    path = filled_ballot(tmp_path, {1: "A-1"}, rater="a\rb")   # written faithfully, but a name with a
    with pytest.raises(BallotError, match=r":2: the rater name 'a\\rb' contains a control character"):
        parse_votes(path, open_round())                         # line break is no rater's name


def test_cells_a_spreadsheet_would_run_as_formulas_are_neutralised_and_read_back(tmp_path):
    evil = OpenRound("=cmd|'/c calc'!A1", 1, 2, open_round().matches, open_round().videos)
    text = ballot_text(evil, rater="@bob")
    row = next(csv.reader(text.splitlines()[1:]))
    assert row[0] == "'=cmd|'/c calc'!A1" and row[7] == "'@bob"
    assert all(not cell.startswith(("=", "+", "-", "@")) for line in text.splitlines() for cell in line.split(","))
    path = tmp_path / "evil.csv"
    rows = list(csv.reader(text.splitlines()))
    rows[1][8], rows[1][9] = "A-1", "'-1 looked odd"
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    [vote] = parse_votes(path, evil)
    assert (vote.run, vote.rater, vote.comment) == ("=cmd|'/c calc'!A1", "@bob", "-1 looked odd")


def test_a_filled_ballot_is_the_blank_one_with_votes_and_comments_and_reads_back(tmp_path):
    comments = {1: 'looked "odd", twice\nsecond line', 2: "=1+2"}
    text = ballot_text(open_round(), rater="ann", filled={1: ("A-1", comments[1]), 2: ("", comments[2])})
    blank = ballot_text(open_round(), rater="ann").splitlines(keepends=True)
    lines = text.splitlines(keepends=True)
    assert lines[0] == blank[0]
    assert text == blank[0] + blank[1][:-3] + ',A-1,"looked ""odd"", twice\nsecond line"\n' + blank[2][:-3] + ",,'=1+2\n"
    path = tmp_path / "filled.csv"
    path.write_text(text, encoding="utf-8")
    assert [(v.match, v.vote, v.comment) for v in parse_votes(path, open_round())] == [(1, "A-1", comments[1])]


def test_a_filled_comment_holding_a_carriage_return_quotes_its_whole_row(tmp_path):
    text = ballot_text(open_round(), rater="ann", filled={2: ("B-2", "one\rtwo")})
    assert text.split("\n")[2] + "\n" == f'"{RUN}","1","2","2","7","0","pairs/g001-r2-m2.mp4","ann","B-2","one\rtwo"\n'
    path = tmp_path / "cr.csv"
    path.write_bytes(text.encode())
    assert [(v.match, v.comment) for v in parse_votes(path, open_round())] == [(2, "one\rtwo")]


def test_a_ballot_of_another_run_with_the_same_name_is_told_apart_by_its_id(tmp_path):
    ours = dataclasses.replace(open_round(), run=f"{RUN}#aaaa1111")
    cases = {f"{RUN}#bbbb2222": f"ballot is from another run also named {RUN!r} (run id bbbb2222; this run's id "
                                "is aaaa1111); ingest it into the run it came from",
             RUN: f"the run cell {RUN!r} lacks this run's id ('{RUN}#aaaa1111'); copy the rows from a fresh ballot"}
    for cell, message in cases.items():
        path = write_rows(tmp_path / "votes.csv", [good_row(run=cell)])
        with pytest.raises(BallotError) as e:
            parse_votes(path, ours)
        assert str(e.value).startswith(f"{path}:2: {message}")
    assert len(parse_votes(write_rows(tmp_path / "ok.csv", [good_row(run=ours.run)]), ours)) == 1
