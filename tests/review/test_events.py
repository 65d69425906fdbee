"""Each journal event kind decodes to what it was encoded from (the field checks on edited events are
in test_journal.py)."""

import dataclasses

import pytest

from gazeiga.ga.config import IGAConfig
from gazeiga.ga.evolution import Individual
from gazeiga.ga.tournament import Match, Result
from gazeiga.ga.votes import Vote
from gazeiga.render.settings import RenderSettings
from gazeiga.review import events

CONFIG = events.RunConfig("trial", "5e0f2a91", "scenes/crossing.toml", "ab" * 32, 7, 2, "assisted",
                          RenderSettings(width=96, height=72, fps=5), IGAConfig(population=4, generations=3))


def test_the_run_config_round_trips_and_is_frozen():
    assert events.decode_created(events.encode_created(CONFIG)) == CONFIG
    assert CONFIG.label == "trial#5e0f2a91"
    with pytest.raises(dataclasses.FrozenInstanceError):
        CONFIG.seed = 8


def test_a_config_without_an_engine_or_a_run_id_is_refused():
    for key in ("engine", "run_id"):
        config = CONFIG.encode()
        del config[key]
        with pytest.raises(events.BadEvent, match=f"field config.{key}: missing"):
            events.RunConfig.decode(config)


def test_individuals_round_trip_with_their_provenance():
    members = [Individual(12, (2,), (0.25,) * 16, None, (3, 4, 5)), Individual(3, (1,), (0.5,) * 16, 3, None)]
    assert events.decode_generation(events.encode_generation(4, members)) == (4, members)


def test_a_round_round_trips_votes_outcomes_and_the_end():
    matches = [Match(2, 1, 4, 6), Match(2, 2, 1, 3)]
    opened = events.encode_round_opened(0, 2, matches)
    assert events.decode_round_opened(opened, {1, 3, 4, 6, 9}, [4, 6, 1, 3]) == matches
    by_number = {m.number: m for m in matches}
    votes = [Vote("trial#5e0f2a91", 0, 2, 2, 1, 3, "ann", "B-1", "his eyes"), Vote("trial#5e0f2a91", 0, 2, 1, 4, 6,
                                                                                 "bob", "A-2")]
    cast = events.encode_votes(0, 2, votes, "ann.csv", "cd" * 32)
    assert events.decode_votes(cast, CONFIG.label, by_number) == ("ann.csv", "file", votes)
    served = events.encode_votes(0, 2, votes[:1], source="page")
    assert events.decode_votes(served, CONFIG.label, by_number) == ("", "page", votes[:1])
    assert events.decode_votes(events.encode_votes(0, 2, votes), CONFIG.label, by_number)[1] == "terminal"
    outcomes = {1: Result(by_number[1], 4, 6, False, 1.0, 1, False), 2: Result(by_number[2], 3, 1, True, -2.0, 1, False)}
    assert events.decode_round_closed(events.encode_round_closed(0, 2, outcomes), by_number) == outcomes
    end = events.Finished(2, 9)
    assert events.decode_finished(events.encode_finished(end)) == end


def test_a_vote_event_written_before_sources_replays_with_the_source_its_file_tells():
    """Journals written before votes carried their source: a named file is "file", none the terminal."""
    matches = {1: Match(1, 1, 4, 6)}
    vote = Vote(CONFIG.label, 0, 1, 1, 4, 6, "ann", "A-2")
    for file, source in (("ann.csv", "file"), ("", "terminal")):
        old = events.encode_votes(0, 1, [vote], file)
        del old["source"]
        assert events.decode_votes(old, CONFIG.label, matches) == (file, source, [vote])
    bad = {**events.encode_votes(0, 1, [vote]), "source": "fax"}
    with pytest.raises(events.BadEvent, match="field source: must be one of file, terminal, page"):
        events.decode_votes(bad, CONFIG.label, matches)
