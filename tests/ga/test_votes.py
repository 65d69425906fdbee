"""Votes: aggregating several raters' votes into a match outcome, and merging a rater's later votes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gazeiga.ga.tournament import Match, Result
from gazeiga.ga.votes import VOTE_SCORE, VOTES, Vote, VoteConflict, aggregate, merge_votes

RUN = "crossing-01"
MATCHES = {1: Match(2, 1, 3, 6), 2: Match(2, 2, 7, 0)}  # generation 1, round 2


def vote(match=1, rater="ann", v="A-2", comment="", line=0, source="", round_=2) -> Vote:
    return Vote(RUN, 1, round_, match, MATCHES[match].a, MATCHES[match].b, rater, v, comment, line, source)


# ---------------------------------------------------------------------------------------------
# Aggregation


def outcome(votes: list[str], seed: int = 0) -> Result:
    ballots = [vote(1, rater=f"r{i}", v=v) for i, v in enumerate(votes)]
    return aggregate(ballots, np.random.default_rng(seed))


def test_aggregate_unanimous():
    assert outcome(["A-1"] * 3) == Result(MATCHES[1], 3, 6, True, 2.0, 3, False)
    assert outcome(["B-2"] * 2) == Result(MATCHES[1], 6, 3, False, -1.0, 2, False)


def test_aggregate_mixed():
    assert outcome(["A-1", "A-2", "B-1"]) == Result(MATCHES[1], 3, 6, False, 1 / 3, 3, False)
    assert outcome(["B-1", "B-1", "A-2"]) == Result(MATCHES[1], 6, 3, False, -1.0, 3, False)


@pytest.mark.parametrize("votes, clearly", [
    (["A-1", "A-2"], True), (["B-1", "B-2"], True), (["A-1", "A-1", "A-2", "A-2"], True),
    (["A-1", "A-2", "A-2"], False), (["B-1", "B-2", "B-2"], False), (["A-1"], True), (["A-2"], False)])
def test_clearly_threshold_is_inclusive_at_1_5(votes, clearly):
    assert outcome(votes).clearly is clearly


def test_tie_is_broken_by_one_draw_of_the_given_rng():
    first = outcome(["A-2", "B-2"], seed=7)
    assert first.tie_broken and not first.clearly and first.mean == 0.0 and first.n_votes == 2
    assert {first.winner, first.loser} == {3, 6}
    assert all(outcome(["A-1", "B-1"], seed=7) == first for _ in range(3))
    rng, ref = np.random.default_rng(11), np.random.default_rng(11)
    aggregate([vote(1, "x", "A-2"), vote(1, "y", "B-2")], rng)
    ref.integers(0, 2)
    assert rng.random() == ref.random()  # exactly one draw consumed
    rng, ref = np.random.default_rng(11), np.random.default_rng(11)
    aggregate([vote(1, "x", "A-2")], rng)
    assert rng.random() == ref.random()  # no draw without a tie


def test_tie_break_favours_neither_side():
    wins_a = sum(outcome(["A-1", "B-1"], seed=s).winner == 3 for s in range(400))
    assert 150 < wins_a < 250


def test_aggregate_rejects_mixed_matches_and_double_votes():
    with pytest.raises(ValueError, match="aggregate one match at a time"):
        aggregate([vote(1, "x"), vote(2, "y")], np.random.default_rng(0))
    swapped = Vote(RUN, 1, 2, 1, 6, 3, "y", "A-1")
    with pytest.raises(ValueError, match="aggregate one match at a time"):
        aggregate([vote(1, "x"), swapped], np.random.default_rng(0))
    with pytest.raises(ValueError, match="has two votes on match 1"):
        aggregate([vote(1, "x"), vote(1, "x", "B-1")], np.random.default_rng(0))
    with pytest.raises(ValueError, match="no votes"):
        aggregate([], np.random.default_rng(0))


@settings(max_examples=200, deadline=None)
@given(votes=st.lists(st.sampled_from(VOTES), min_size=1, max_size=12),
       seed=st.integers(0, 2**32 - 1))
def test_winner_is_a_iff_mean_positive_or_tie_broken_for_a(votes, seed):
    got = outcome(votes, seed)
    mean = sum(VOTE_SCORE[v] for v in votes) / len(votes)
    tie_for_a = np.random.default_rng(seed).integers(0, 2) == 0
    assert (got.winner == 3) == (mean > 0 or (mean == 0 and tie_for_a))
    assert {got.winner, got.loser} == {3, 6}
    assert got.mean == pytest.approx(mean) and got.n_votes == len(votes)
    assert got.tie_broken == (mean == 0)
    assert got.clearly == (abs(mean) >= 1.5)


# ---------------------------------------------------------------------------------------------
# Merging


def test_merge_adds_new_votes_at_the_end():
    existing = [vote(1, "ann"), vote(2, "ann")]
    new = [vote(1, "bo", "B-1"), vote(1, "ann"), vote(2, "bo", "A-1")]
    merged, added, unchanged = merge_votes(existing, new)
    assert (added, unchanged) == (2, 1)
    assert merged == existing + [new[0], new[2]]
    assert merged[len(merged) - added:] == [new[0], new[2]]


def test_merge_conflict_names_line_rater_match_and_both_votes():
    existing = [vote(1, "ann", "A-2")]
    new = [vote(2, "ann", "B-2"), vote(1, "ann", "B-1", line=5, source="later.csv")]
    snapshot = (list(existing), list(new))
    with pytest.raises(VoteConflict) as e:
        merge_votes(existing, new)
    assert str(e.value) == ("later.csv:5: rater 'ann' already voted A-2 on generation 2 round 2 match 1, "
                            "this row says B-1")
    assert (e.value.old, e.value.new) == (existing[0], new[1])
    assert (existing, new) == snapshot


def test_merge_replace_supersedes():
    existing = [vote(1, "ann", "A-2"), vote(2, "ann", "B-2")]
    new = [vote(1, "ann", "B-1", comment="changed my mind")]
    merged, added, unchanged = merge_votes(existing, new, replace=True)
    assert (merged, added, unchanged) == ([existing[1], new[0]], 1, 0)
    assert existing == [vote(1, "ann", "A-2"), vote(2, "ann", "B-2")]


def test_merge_same_vote_with_other_comment_is_unchanged():
    existing = [vote(1, "ann", "A-2", comment="first")]
    assert merge_votes(existing, [vote(1, "ann", "a-2".upper(), comment="second")]) == (existing, 0, 1)


def test_merge_keys_include_round():
    existing = [vote(1, "ann", "A-2", round_=1)]
    merged, added, _ = merge_votes(existing, [vote(1, "ann", "B-1", round_=2)])
    assert added == 1 and len(merged) == 2
