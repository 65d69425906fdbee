"""A run with `--quorum auto`: ballots, the review page, the terminal, status and advance ask only for the
votes that decide a match (no GL: `--no-render`, the page's folder checked without videos)."""

import csv
import io

from conftest import fill_ballot, invoke, new_run
from gazeiga.review.desk import GivenVote, Refusal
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


def given(run, *answers):
    """GivenVotes (rater, match, answer) on the open round's matches as shown."""
    rnd = run.state.open_round
    return [GivenVote(r, rnd.generation, rnd.matches[m], a) for r, m, a in answers]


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


# ------------------------------------------------------------------ a fixed quorum of N takes N raters' votes

def rows_of(path):
    return list(csv.reader(io.StringIO(path.read_text())))


def test_a_fixed_quorum_refuses_a_ballot_vote_beyond_n(tmp_path):
    run_dir = new_run(tmp_path, "--quorum", 2)
    invoke("ingest", run_dir, vote_file(run_dir, "ann", {1: "A-1", 2: "A-2", 3: "B-1", 4: "B-2"}, tmp_path / "ann.csv"))
    invoke("ingest", run_dir, vote_file(run_dir, "bob", {1: "A-2", 2: "B-2"}, tmp_path / "bob.csv"))
    assert Run(run_dir).missing_quorum() == [3, 4]
    assert ballot_matches(run_dir, "cat") == [3, 4]      # 1 and 2 have their two raters
    assert ballot_matches(run_dir, "bob") == [3, 4] and ballot_matches(run_dir, "") == [3, 4]
    assert "waits for 1 more vote (quorum 2) (B-1)" in invoke("status", run_dir).output

    # cat's stale ballot of every match: refused whole, naming the file, the line and what to do
    stale = tmp_path / "stale.csv"
    stale.write_text((tmp_path / "ann.csv").read_text().replace(",ann,", ",cat,"))
    before = (run_dir / JOURNAL).read_bytes()
    result = invoke("ingest", run_dir, stale, ok=False)
    assert result.exit_code == 1 and result.output.count("\n") == 1
    assert "stale.csv:2: match 1 is decided already (decided (A-1, A-2), quorum 2) and takes no more votes; " \
           "nothing was recorded: leave that row's vote empty, or get a fresh ballot with only the matches that " \
           "still need cat's vote (`gazeiga ballot --rater`)" in result.output, result.output
    assert (run_dir / JOURNAL).read_bytes() == before

    # one file holding two new raters' rows on match 3, which waits for one (a merged sheet): the second
    # is the third vote, and its line is named
    header, *rows = rows_of(tmp_path / "ann.csv")
    row3 = next(r for r in rows if r[3] == "3")
    merged = [header, [*row3[:7], "dan", "A-1", ""], [*row3[:7], "eve", "B-1", ""]]
    sheet = tmp_path / "sheet.csv"
    with open(sheet, "w", newline="") as f:
        csv.writer(f).writerows(merged)
    result = invoke("ingest", run_dir, sheet, ok=False)
    assert "sheet.csv:3: match 3 is decided already (decided (B-1, A-1), quorum 2)" in result.output, result.output
    assert (run_dir / JOURNAL).read_bytes() == before

    # a rater changing an own answer on a decided match is not a new vote
    assert "needs no vote from 'ann'" in invoke("ballot", run_dir, "--rater", "ann", ok=False).output
    change = tmp_path / "change.csv"
    change.write_text((tmp_path / "ann.csv").read_text().replace(",A-1,", ",B-2,"))
    invoke("ingest", run_dir, change, "--replace")
    by_match = Run(run_dir).votes_by_match()
    assert [(v.rater, v.vote) for v in by_match[1]] == [("bob", "A-2"), ("ann", "B-2")]

    # cat's fresh ballot holds 3 and 4 only; filled, it closes the round with two votes a match
    invoke("ingest", run_dir, vote_file(run_dir, "cat", {3: "B-2", 4: "A-2"}, tmp_path / "cat.csv"))
    assert "closed generation 1 round 1" in invoke("advance", run_dir, "--no-render").output
    closed = Run(run_dir).state.generations[0].rounds[0]
    assert [o.n_votes for _, o in sorted(closed.outcomes.items())] == [2, 2, 2, 2]


def test_a_fixed_quorum_batch_takes_the_first_n_raters_of_a_match(tmp_path):
    """Votes that arrive together (the served page's batch): in order, a rater beyond N is refused alone."""
    run_dir = new_run(tmp_path, "--quorum", 2)
    run = Run(run_dir)
    outcome = run.desk.record_votes(given(run, ("ann", 1, "A-1"), ("bob", 1, "B-2"), ("cat", 1, "A-2"), ("ann", 1, "A-2"),
                                     ("cat", 2, "B-1")))
    assert outcome == [None, None, Refusal.DECIDED, None, None]
    assert sorted((v.rater, v.match, v.vote) for v in Run(run_dir).state.open_round.votes) == \
        [("ann", 1, "A-2"), ("bob", 1, "B-2"), ("cat", 2, "B-1")]


def test_the_terminal_offers_a_fixed_quorum_s_open_matches_and_refuses_one_decided_meanwhile(tmp_path, monkeypatch):
    from gazeiga.cli import votes as cli_votes

    run_dir = new_run(tmp_path, "--quorum", 2)
    invoke("ingest", run_dir, vote_file(run_dir, "ann", {1: "A-1", 2: "A-2", 3: "B-1", 4: "B-2"}, tmp_path / "ann.csv"))
    invoke("ingest", run_dir, vote_file(run_dir, "bob", {1: "A-2"}, tmp_path / "bob.csv"))

    def bob_votes_meanwhile(player, video):   # while cat watches match 2, bob's vote gives it its quorum
        if "-m2-" in str(video) or "m2" in video.name:
            Run(run_dir).desk.record_vote("bob", 2, "B-2")

    monkeypatch.setenv("GAZEIGA_PLAYER", "true")
    monkeypatch.setattr(cli_votes, "_play", bob_votes_meanwhile)
    before = [(v.rater, v.match) for v in Run(run_dir).state.open_round.votes]
    out = invoke("vote", run_dir, "--rater", "cat", "--play", input="1\n2\n3\n").output
    assert "3 matches to rate" in out and "match 1" not in out         # 1 has ann's and bob's: not offered
    assert "match 2 (1/3)" in out
    assert "not recorded: match 2 is decided already (decided (A-2, B-2), quorum 2) and takes no more votes" in out
    assert "recorded B-2" in out and "recorded A-1" not in out
    votes = Run(run_dir).state.open_round.votes
    assert [(v.rater, v.match) for v in votes] == [*before, ("bob", 2), ("cat", 4), ("cat", 3)]
    assert invoke("vote", run_dir, "--rater", "dan", input="").output.startswith(
        "generation 1 round 1: 0 matches to rate")


def test_a_journal_from_before_the_cap_with_more_than_n_votes_replays_as_it_was(tmp_path):
    """Before this rule a fixed quorum took every rater's vote: a journal may hold 3 votes on a quorum-2
    match. Built here as that library wrote it (one `votes` event per vote, appended under the run's
    lock), it replays to the same state, its round closes on all 3 votes, and only new votes are refused."""
    from gazeiga.ga import votes as ga_votes
    from gazeiga.review import events
    from gazeiga.review.journal import append_event, locked, read_journal
    from gazeiga.review.state import replay

    run_dir = new_run(tmp_path, "--quorum", 2)
    invoke("ingest", run_dir, vote_file(run_dir, "ann", {1: "A-2", 2: "A-2", 3: "B-1", 4: "B-2"}, tmp_path / "a.csv"))
    invoke("ingest", run_dir, vote_file(run_dir, "bob", {1: "B-1", 2: "A-1", 3: "B-2", 4: "A-2"}, tmp_path / "b.csv"))
    run = Run(run_dir)
    rnd = run.state.open_round
    with locked(run_dir):   # what `record_vote` wrote before: cat's third vote on matches 1 and 4
        for match, answer in ((1, "B-1"), (4, "B-1")):
            m = rnd.matches[match]
            vote = ga_votes.Vote(run.config.label, rnd.generation, rnd.number, match, m.a, m.b, "cat", answer)
            n = len(read_journal(run_dir)) + 1
            append_event(run_dir, events.VOTES_CAST, events.encode_votes(rnd.generation, rnd.number, [vote]), n)
    journal = (run_dir / JOURNAL).read_bytes()

    run = Run(run_dir)   # opens, and replays what was recorded
    by_match = run.votes_by_match()
    assert [len(by_match[m]) for m in (1, 2, 3, 4)] == [3, 2, 2, 3] and run.missing_quorum() == []
    assert replay(read_journal(run_dir)).open_round.votes == run.state.open_round.votes
    assert "match 1: " in invoke("status", run_dir).output
    result = invoke("vote", run_dir, "--rater", "dan", input="1\n").output   # nothing is offered to a 4th
    assert "0 matches to rate" in result
    refused = run.desk.record_votes(given(run, ("dan", 1, "A-1")))
    assert refused == [Refusal.DECIDED] and (run_dir / JOURNAL).read_bytes() == journal
    assert run.desk.record_votes(given(run, ("cat", 1, "B-2"))) == [None]   # cat changes an answer from before
    run.desk.record_votes(given(run, ("cat", 1, "B-1")))                     # and back

    invoke("advance", run_dir, "--no-render")
    closed = Run(run_dir).state.generations[0].rounds[0]
    assert [closed.outcomes[m].n_votes for m in (1, 2, 3, 4)] == [3, 2, 2, 3]
    assert closed.outcomes[1].mean == (1 - 2 - 2) / 3 and closed.outcomes[4].mean == (-1 + 1 - 2) / 3
    assert len(closed.vote_results()) == 10   # the assisted engine would fit all ten
    again = Run(run_dir)
    assert again.state.generations[0].rounds[0].outcomes == closed.outcomes
    assert again.history() == Run(run_dir).history()
