"""The served review's vote recorder in this process, on a real run (no GL: `--no-render`): it answers every
vote, survives what a batch raises, says when it is gone, records the same answer once, and a vote is
acknowledged only after its journal line is on disk (fsync after the bytes, before the answer)."""

import os
import threading
from pathlib import Path

import pytest

from conftest import new_run
from gazeiga.ga.tournament import Match
from gazeiga.review.desk import GivenVote
from gazeiga.review.journal import JOURNAL
from gazeiga.review.run import Run
from gazeiga.serve.operator_page import report
from gazeiga.serve.requests import Refused, VoteRequest, parse_vote
from gazeiga.serve.study import Study
from gazeiga.serve.tokens import Links


@pytest.fixture
def study(tmp_path):
    s = Study(new_run(tmp_path, "--quorum", 3))
    yield s
    s.stop()


def request(study, rater, number=1, answer="A-2", comment=""):
    rnd = study.run.state.open_round
    return VoteRequest(GivenVote(rater, rnd.generation, rnd.matches[number], answer, comment), 1.0)


def test_a_batch_that_raises_answers_each_vote_and_the_recorder_goes_on(study):
    class Broken:   # what no parsed request can be: a bug of ours reaching the recorder
        @property
        def given(self):
            raise RuntimeError("a bug")

    bad = study.vote(Broken())
    with pytest.raises(Refused) as e:
        bad.result(5)
    assert e.value.status == 500 and "the operator's page says why" in e.value.reason
    assert study.vote(request(study, "ann")).result(5) == {"recorded": "A-2", "match": 1}
    assert study.health() == [] and "RuntimeError: a bug" in study.recorder_error
    assert [(v.rater, v.vote) for v in Run(study.dir).state.open_round.votes] == [("ann", "A-2")]


def test_one_vote_that_breaks_a_batch_costs_the_others_nothing(study):
    class Broken:
        @property
        def given(self):
            raise RuntimeError("a bug")

    with study.lock:   # the recorder waits: the three arrive together, in one batch
        futures = [study.vote(request(study, "ann")), study.vote(Broken()), study.vote(request(study, "bob", 2))]
    assert futures[0].result(5)["recorded"] == "A-2" and futures[2].result(5)["match"] == 2
    with pytest.raises(Refused):
        futures[1].result(5)
    assert sorted(v.rater for v in Run(study.dir).state.open_round.votes) == ["ann", "bob"]


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")   # its death, on purpose
def test_a_dead_recorder_is_reported_and_new_votes_are_refused_503_at_once(study):
    class Fatal(BaseException):
        pass

    class Killer:
        @property
        def given(self):
            raise Fatal()

    study.vote(Killer())
    study._recorder_thread.join(5)
    assert not study._recorder_thread.is_alive()
    with pytest.raises(Refused) as e:
        study.vote(request(study, "ann"))
    assert e.value.status == 503 and "vote recorder stopped" in e.value.reason
    info = report(study, Links("op", {"ann": "t"}))
    assert info["stopped"][0]["part"] == "vote recorder"


def test_a_stale_vote_gets_a_typed_refusal_worded_409(study):
    rnd = study.run.state.open_round
    m = rnd.matches[1]
    stale = VoteRequest(GivenVote("ann", rnd.generation, Match(m.round, 1, m.b, m.a), "A-1"), 1.0)
    with pytest.raises(Refused) as e:
        study.vote(stale).result(5)
    assert e.value.status == 409 and e.value.reason.startswith("match 1 of generation 1 round 1 is closed")


def test_the_same_answer_sent_again_is_one_vote_and_one_journal_line(study):
    journal = study.dir / JOURNAL
    assert study.vote(request(study, "ann", comment="ok")).result(5)["recorded"] == "A-2"
    once = journal.read_bytes()
    assert study.vote(request(study, "ann", comment="ok")).result(5)["recorded"] == "A-2"
    assert journal.read_bytes() == once
    assert study.vote(request(study, "ann", answer="B-1")).result(5)["recorded"] == "B-1"   # a change is recorded
    assert journal.read_bytes() != once


def test_a_vote_is_acknowledged_only_after_its_journal_line_is_fsynced(study, monkeypatch):
    journal = (study.dir / JOURNAL).resolve()
    size_before = journal.stat().st_size
    order = []
    real_fsync = os.fsync

    def spy(fd):
        target = Path(os.readlink(f"/proc/self/fd/{fd}")) if isinstance(fd, int) else None
        if target == journal:
            order.append(("fsync", os.fstat(fd).st_size))
        return real_fsync(fd)

    answered = threading.Event()

    def acknowledged(f):
        order.append(("answered", journal.stat().st_size))
        answered.set()

    monkeypatch.setattr(os, "fsync", spy)
    with study.lock:   # the recorder waits for it: the callback is in place before the vote can be answered
        future = study.vote(request(study, "ann"))
        future.add_done_callback(acknowledged)
    assert answered.wait(5) and future.result(5)["recorded"] == "A-2"
    assert [what for what, _ in order] == ["fsync", "answered"]
    assert order[0][1] > size_before and order[0][1] == order[1][1]   # its bytes were written before the fsync


@pytest.mark.parametrize("changes, field", [
    ({"match": 0}, "field match"), ({"round": 0}, "field round"), ({"b": "A"}, "field b"),
    ({"a": 3, "b": 3}, "fields a and b"), ({"generation": -1}, "field generation"), ({"match": 10**7}, "field match"),
    ({"comment": "\ud800"}, "field comment"), ({"comment": "a\x00b"}, "field comment"), ({"vote": ["A-1"]}, "field vote"),
    ({"seconds": float("nan")}, "field seconds"), ({"rater": 7}, "field rater"), ({"match": True}, "field match"),
])
def test_a_crafted_vote_is_refused_400_naming_its_field(changes, field):
    body = {"generation": 0, "round": 1, "match": 1, "a": 3, "b": 5, "vote": "A-2", "comment": "", "seconds": 2.0}
    assert parse_vote(body, "ann").given.match == Match(1, 1, 3, 5)
    with pytest.raises(Refused) as e:
        parse_vote({**body, **changes}, "ann")
    assert e.value.status == 400 and e.value.reason.startswith(field), e.value.reason
