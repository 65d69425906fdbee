"""What the operator's page says of the panel (gazeiga/serve/panel.py), from votes and timings made here:
agreement with the others' mean (ties and lone votes not counted), the share of A answers, the open
round's progress, the median seconds a vote, a torn timings line skipped, raters who voted by CSV listed."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from gazeiga.ga.votes import Vote
from gazeiga.serve.panel import agreement, raters_table, read_timings


def vote(match, rater, answer, generation=0, rnd=1):
    return Vote("run", generation, rnd, match, 0, 1, rater, answer)


VOTES = [vote(1, "ann", "A-1"), vote(1, "bob", "A-2"), vote(1, "cy", "B-1"),    # others' mean: ann -0.5, bob 0, cy +1.5
         vote(2, "ann", "B-2"), vote(2, "bob", "B-1"),                          # both on B
         vote(3, "ann", "A-2")]                                                 # alone: not comparable


def test_agreement_counts_votes_on_the_side_of_the_others_mean():
    assert agreement(VOTES) == {"ann": (1, 2),      # match 1 against bob and cy's -0.5; match 2 with bob
                                "bob": (1, 1),      # match 1: ann and cy tie (+2 - 2 = 0): not counted
                                "cy": (0, 1)}       # match 1 against the others' +1.5


def test_the_table_lists_served_raters_first_then_anyone_who_voted(tmp_path):
    open_round = SimpleNamespace(votes=[v for v in VOTES if v.match != 3])
    state = SimpleNamespace(generations=[SimpleNamespace(rounds=[SimpleNamespace(votes=VOTES)])],
                            open_round=open_round)
    rows = {r["rater"]: r for r in raters_table(state, ["bob", "dee"], {"bob": [4.0, 9.0, 5.0]})}
    assert [r["rater"] for r in raters_table(state, ["bob", "dee"], {})] == ["bob", "dee", "ann", "cy"]
    assert rows["bob"] == {"rater": "bob", "votes": 2, "served": True, "open_round": 2, "agreement": 1.0,
                           "share_a": 0.5, "median_s": 5.0}
    assert rows["dee"] == {"rater": "dee", "votes": 0, "served": True, "open_round": 0, "agreement": None,
                           "share_a": None, "median_s": None}
    assert rows["ann"]["votes"] == 3 and rows["ann"]["open_round"] == 2 and not rows["ann"]["served"]
    assert rows["ann"]["share_a"] == pytest.approx(2 / 3) and rows["ann"]["agreement"] == 0.5
    assert rows["cy"]["agreement"] == 0.0


def test_timings_skip_a_torn_or_bad_line_and_a_missing_file_is_none(tmp_path):
    path = tmp_path / "timings.jsonl"
    lines = [json.dumps({"rater": "ann", "seconds": 3.5}), "not json", json.dumps({"rater": "ann"}),
             json.dumps({"rater": "bob", "seconds": 7}), '{"rater": "ann", "sec']
    path.write_text("\n".join(lines), encoding="utf-8")
    assert read_timings(path) == {"ann": [3.5], "bob": [7.0]}
    assert read_timings(tmp_path / "none.jsonl") == {}
