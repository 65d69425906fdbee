"""The one field checker every reader asks (scene TOML, genome JSON, ballot CSV, journal events): what each
check accepts, that it never takes a bool for a number or a name, and that each reader words its refusal
the same way with where it is in front."""

from __future__ import annotations

import math

import pytest

from gazeiga.errors import GenomeError, SceneError
from gazeiga.formats import fields
from gazeiga.formats.genome_json import genome_from_dict
from gazeiga.formats.scene_toml import parse_scene
from gazeiga.review.events import BadEvent, decode_votes


@pytest.mark.parametrize("check, good, bad", [
    (fields.number, [0, -2.5, 10**6], [True, "1", math.inf, math.nan, None, [1]]),
    (fields.whole, [0, 7], [True, False, -1, 1.0, "3"]),
    (fields.text, ["", "ann"], [3, None, b"x"]),
    (fields.flag, [True, False], [0, 1, "true"]),
    (fields.table, [{}, {"a": 1}], [[], "a", None]),
    (fields.items, [[], [1]], [(), {}, "ab"]),
    (fields.vector, [[0, 1, 2.5], (1, 2, 3)], [[1, 2], [1, 2, "3"], [1, 2, True], "abc"]),
    (fields.whole_text, ["0", "42"], ["", "-1", "3.0", " 1", "9" * 19]),
])
def test_each_check_returns_what_it_accepts_and_refuses_the_rest(check, good, bad):
    for value in good:
        assert check(value) is value or check(value) == int(value)
    for value in bad:
        with pytest.raises(fields.Bad, match=r"^must be .*, got "):
            check(value)


def test_choice_folds_when_asked_and_shows_the_value_as_written():
    assert fields.choice("a-1", ("A-1", "B-1"), fold=str.upper) == "A-1"
    for value in (True, ["A-1"], {"x": 1}, "C-1"):
        with pytest.raises(fields.Bad, match=r"^must be one of A-1, B-1, got "):
            fields.choice(value, ("A-1", "B-1"))
    with pytest.raises(fields.Bad, match=r"got 'a-3'$"):
        fields.choice("a-3", ("A-1", "B-1"), fold=str.upper)
    assert str(_bad(fields.whole, -1, 1)) == "must be a whole number >= 1, got -1"
    assert str(_bad(fields.text, "", empty=False)) == "must be text (not empty), got ''"


def _bad(check, *args, **kwargs) -> fields.Bad:
    with pytest.raises(fields.Bad) as e:
        check(*args, **kwargs)
    return e.value


def test_every_reader_words_a_bool_number_with_the_same_check():
    """A `true` where a number or a vote belongs, in a scene, a genome and a journal event: one wording,
    each reader's where in front (the ballot's: tests/formats/test_ballot_csv.py)."""
    said = "must be a number, got True"
    with pytest.raises(SceneError, match=rf"scene\.toml: duration_s: {said}$"):
        parse_scene({"duration_s": True}, "scene.toml")
    genome = {"target": "car", "offset": [0, 1, 0], "t_start": True, "t_in": 1, "t_out": 2, "t_end": 3,
              "blend": {"eye": 1, "head": 1, "chest": 1}, "threshold": {"eye": 1, "head": 1, "chest": 1},
              "max": {"eye": 1, "head": 1, "chest": 1}}
    with pytest.raises(GenomeError, match=rf"^g\.json: t_start {said}$"):
        genome_from_dict(genome, space=None, where="g.json")
    with pytest.raises(BadEvent, match=r"^field votes\[0\]\.vote: must be one of A-1, A-2, B-2, B-1, got True$"):
        decode_votes({"generation": 0, "round": 1, "votes": [{"match": 1, "rater": "ann", "vote": True}]},
                     "r#1", {1: None})
