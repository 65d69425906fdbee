"""gazeiga.ga.quorum: when a match is decided, and which matches a rater votes on next."""

import pytest

from gazeiga.ga.quorum import Belief, Quorum, to_vote
from gazeiga.ga.votes import VOTE_SCORE, Vote

AUTO = Quorum(None)


def scores(*codes):
    return [VOTE_SCORE[c] for c in codes]


@pytest.mark.parametrize("codes, decided", [
    ((), False),
    (("A-2",), False), (("B-2",), False),          # a narrow first vote asks for a second
    (("A-1",), True), (("B-1",), True),            # a clear one does not
    (("A-2", "A-2"), True), (("B-2", "B-1"), True),  # two that agree decide
    (("A-2", "B-2"), False), (("A-1", "B-2"), False),  # two that disagree ask for a third
    (("A-2", "B-2", "B-2"), True),                 # the cap of 3 holds, whatever they say
    (("A-1", "B-2", "B-2"), True),
])
def test_the_auto_rule(codes, decided):
    assert AUTO.decided(scores(*codes)) is decided


def test_the_cap_holds_for_any_cap_and_a_cap_of_one_is_one_vote():
    for cap in (1, 2, 4):
        q = Quorum(None, max_votes=cap)
        split = ["A-2", "B-2"] * cap
        assert not any(q.decided(scores(*split[:k])) for k in range(cap))
        assert q.decided(scores(*split[:cap]))
    assert Quorum(None, max_votes=1).decided(scores("A-2"))


def test_a_fixed_quorum_counts_votes_only():
    q = Quorum(2)
    assert not q.decided(scores("A-1")) and q.decided(scores("A-2", "B-2"))


def test_the_mean_test_and_a_model_prior():
    mean_test = Quorum(None, boundary=1.5, exponent=0.5)
    assert mean_test.decided(scores("A-1")) and not mean_test.decided(scores("A-2", "A-2"))
    assert mean_test.decided(scores("A-1", "A-2"))
    model = Quorum(None, model_weight=1.0)
    assert model.decided(scores("A-2"), prior=1.2)      # the model agrees with a narrow vote: enough
    assert not model.decided(scores("A-2"), prior=-1.0)  # it disagrees: ask again
    assert not AUTO.decided(scores("A-2"), prior=5.0)    # the default rule counts votes alone


def test_a_belief_s_doubt_is_the_chance_its_order_is_wrong_after_the_votes():
    unsure = Belief(0.0, 2.0)
    assert unsure.doubt([]) == pytest.approx(0.5)                       # no belief, no votes: a coin
    assert unsure.doubt(scores("A-1")) < unsure.doubt(scores("A-2")) < 0.5    # a clear vote says more
    assert unsure.doubt(scores("A-2", "A-2")) < unsure.doubt(scores("A-2"))   # agreeing votes add up
    assert unsure.doubt(scores("A-2", "B-2")) == pytest.approx(0.5)           # a split says nothing
    sure = Belief(3.0, 0.5)
    assert sure.doubt(scores("B-2")) < 0.01                             # the model is sure: a vote against
    assert Belief(0.3, 0.5).doubt(scores("B-2")) > Belief(0.3, 0.5).doubt(scores("A-2"))  # the lean counts


def test_the_value_of_information_rule():
    rule = Quorum(None, doubt=0.1)
    unsure, sure = Belief(0.0, 2.0), Belief(3.0, 0.5)
    assert not rule.decided([], sure)                                   # at least one vote, always
    assert not rule.decided(scores("A-2"), unsure)                      # a narrow vote on an open question
    assert rule.decided(scores("A-2"), sure)                            # the model agrees and is sure
    assert rule.decided(scores("A-2"), Belief(0.0, 2.0, stakes=0.01))    # a pair that cannot be the best
    assert rule.decided(scores("A-2", "B-2", "A-2"), unsure)            # the cap holds
    assert not Quorum(None, doubt=0.1, stakes=0).decided(scores("A-2"), Belief(0.0, 2.0, stakes=0.01))
    assert rule.decided(scores("A-1")) and not rule.decided(scores("A-2"))  # no belief: the boundary rule
    assert rule.uses_belief and not Quorum(None).uses_belief and not Quorum(2, doubt=0.1).uses_belief
    assert rule.evidence(scores("A-2"), sure) > rule.evidence(scores("A-2"), unsure)   # surer: larger
    assert not AUTO.decided(scores("A-2"), sure)                        # the default rule counts votes alone


@pytest.mark.parametrize("bad", [dict(votes=0), dict(votes=None, max_votes=0), dict(votes=None, boundary=-1)])
def test_bad_quorums_are_refused(bad):
    with pytest.raises(ValueError):
        Quorum(**bad)


def test_parse():
    assert Quorum.parse("auto", 4) == Quorum(None, 4) and Quorum.parse("2") == Quorum(2) and Quorum.parse(3) == Quorum(3)
    for bad in ("0", "two", "", True, 1.5, -1):
        with pytest.raises(ValueError, match="whole number of votes >= 1, or auto"):
            Quorum.parse(bad)


def test_why_says_what_a_match_waits_for():
    assert AUTO.why([]) == "waits for a first vote"
    assert AUTO.why(["A-2"]) == "waits for a second vote: the first was narrow (A-2)"
    assert AUTO.why(["A-2", "B-2"]) == "waits for vote 3 of at most 3: the 2 votes are split (A-2, B-2)"
    assert AUTO.why(["A-1"]) == "decided (A-1)"
    assert Quorum(2).why(["A-1"]) == "waits for 1 more vote (quorum 2) (A-1)"


def vote(match, rater, code):
    return Vote("run#1", 0, 1, match, 2 * match, 2 * match + 1, rater, code)


def test_to_vote_lists_what_a_rater_still_needs_most_needed_first():
    by_match = {1: [vote(1, "ann", "A-2")],                         # narrow: needs a second
                2: [vote(2, "ann", "A-1")],                         # decided
                3: [],                                              # no vote yet: needed first
                4: [vote(4, "ann", "A-2"), vote(4, "bob", "B-2")],  # split: needs a third
                5: [vote(5, "bob", "B-2")]}                         # narrow, bob's
    assert to_vote(by_match, "cat", AUTO) == [3, 1, 5, 4]
    assert to_vote(by_match, "ann", AUTO) == [3, 5]                # never one ann answered
    assert to_vote(by_match, "bob", AUTO) == [3, 1]
    assert to_vote(by_match, "cat", Quorum(1)) == [3]
    assert to_vote(by_match, "cat", Quorum(3)) == [3, 1, 5, 2, 4]
