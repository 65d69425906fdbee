"""A run with `--quorum auto`: ballots, the review page, the terminal, status and advance ask only for the
votes that decide a match (no GL: `--no-render`, the page's folder checked without videos)."""

import csv
import io

from conftest import fill_ballot, invoke, new_run
from gazeiga.review.journal import JOURNAL
from gazeiga.review.page import page_data
from gazeiga.review.run import Run
from gazeiga.review.state import matches_to_vote


def ballot_matches(run_dir, rater):
    rows = list(csv.reader(io.StringIO(invoke("ballot", run_dir, "--rater", rater).output)))
    return [int(r[3]) for r in rows[1:]]


def answers(by_match):
    """A scripted rater that answers match m (by the a, b of its row) with by_match[m]."""
    def choose(a, b):
        return by_match.get(a, "")  # empty: no vote on that match
    return choose


def vote_file(run_dir, rater, codes, path):
    """A ballot of `rater` filled with codes {match: code}, for the matches the ballot lists."""
    rnd = Run(run_dir).state.open_round
    return fill_ballot(run_dir, rater, answers({rnd.matches[m].a: c for m, c in codes.items()}), path)


def test_an_auto_run_asks_only_for_the_votes_that_decide(tmp_path):
    run_dir = new_run(tmp_path, "--quorum", "auto")
    assert ballot_matches(run_dir, "ann") == [1, 2, 3, 4]
    invoke("ingest", run_dir, vote_file(run_dir, "ann", {1: "A-1", 2: "A-2", 3: "B-1", 4: "B-2"}, tmp_path / "ann.csv"))
    run = Run(run_dir)
    assert run.missing_quorum() == [2, 4]
    status = invoke("status", run_dir).output
    assert "match 1: " in status and "1 of 1-3 votes, decided (A-1)" in status
    assert "1 of 1-3 votes, waits for a second vote: the first was narrow (A-2)" in status
    assert "waiting for votes" in invoke("advance", run_dir, "--no-render").output  # nothing closes
    assert Run(run_dir).state.open_round.number == 1

    # ann answered everything that waits: her ballot is refused with why; bob's lists only 2 and 4
    refused = invoke("ballot", run_dir, "--rater", "ann", ok=False)
    assert refused.exit_code == 1 and "needs no vote from 'ann'" in refused.output
    assert "another rater's vote closes the round" in refused.output
    assert ballot_matches(run_dir, "bob") == [2, 4] and matches_to_vote(run.state, "bob") == [2, 4]
    assert ballot_matches(run_dir, "") == [2, 4]  # no rater: every match that waits

    # a ballot with a vote on a decided match is refused whole, saying what to do; nothing is recorded
    stale = tmp_path / "stale.csv"  # ann's ballot of every match, handed on to bob
    stale.write_text((tmp_path / "ann.csv").read_text().replace(",ann,", ",bob,"))
    before = (run_dir / JOURNAL).read_bytes()
    result = invoke("ingest", run_dir, stale, ok=False)
    assert result.exit_code == 1 and result.output.count("\n") == 1
    assert "stale.csv:2: match 1 is decided already (decided (A-1), quorum auto (1 to 3 votes))" in result.output
    assert "leave that row's vote empty, or get a fresh ballot" in result.output
    assert (run_dir / JOURNAL).read_bytes() == before

    # bob agrees on 2 (decided) and splits 4 (a third vote is asked for, from anyone but ann and bob)
    invoke("ingest", run_dir, vote_file(run_dir, "bob", {2: "A-2", 4: "A-2"}, tmp_path / "bob.csv"))
    assert Run(run_dir).missing_quorum() == [4]
    assert "waits for vote 3 of at most 3: the 2 votes are split (B-2, A-2)" in invoke("status", run_dir).output
    assert ballot_matches(run_dir, "cat") == [4]
    assert invoke("ballot", run_dir, "--rater", "bob", ok=False).exit_code == 1
    out = invoke("vote", run_dir, "--rater", "cat", input="1\n").output
    assert "1 match to rate" in out and "match 4 (1/1)" in out and "every match has its quorum" in out
    assert "closed generation 1 round 1" in invoke("advance", run_dir, "--no-render").output
    closed = Run(run_dir).state.generations[0].rounds[0]
    assert [o.n_votes for _, o in sorted(closed.outcomes.items())] == [1, 2, 1, 3]


def test_the_review_page_lists_only_what_the_rater_still_needs(tmp_path):
    run_dir = new_run(tmp_path, "--quorum", "auto")
    invoke("ingest", run_dir, vote_file(run_dir, "ann", {1: "A-1", 2: "A-2"}, tmp_path / "ann.csv"))
    run = Run(run_dir)
    assert [m["match"] for m in page_data(run.ballot_round("bob"), "bob")["matches"]] == [2, 3, 4]
    assert [m["match"] for m in page_data(run.ballot_round("ann"), "ann")["matches"]] == [3, 4]


def test_a_cap_below_one_and_a_cap_without_auto_are_refused(tmp_path):
    for extra, message in ((("--quorum", "auto", "--max-votes", 0), "--max-votes 0: an auto quorum closes a match "
                            "after 1 to --max-votes votes, so the cap must be 1 or more (default 3)"),
                           (("--quorum", 2, "--max-votes", 3), "--max-votes 3: a cap applies to --quorum auto only"),
                           (("--quorum", "many"), "--quorum many: give a whole number of votes a match (1 or more), "
                            "or auto")):
        result = invoke("new", tmp_path / "run", "--scene", "scenes/crossing.toml", "--no-render", *extra, ok=False)
        assert result.exit_code == 1 and message in result.output, result.output
        assert not (tmp_path / "run").exists()


def test_a_cap_of_one_closes_every_match_on_its_first_vote(tmp_path):
    run_dir = new_run(tmp_path, "--quorum", "auto", "--max-votes", 1)
    invoke("ingest", run_dir, vote_file(run_dir, "ann", {1: "A-2", 2: "A-2", 3: "B-2", 4: "B-2"}, tmp_path / "a.csv"))
    assert Run(run_dir).missing_quorum() == []
    assert "auto" in (run_dir / "run.toml").read_text() and "max_votes = 1" in (run_dir / "run.toml").read_text()
