"""`gazeiga simulate`."""

import pytest

from conftest import CROSSING, DEMO_GENOME, invoke


@pytest.mark.parametrize("engine", ["paper", "assisted"])
def test_simulate_reports_every_generation_and_writes_the_answer(tmp_path, engine):
    out = tmp_path / "answer.json"
    result = invoke("simulate", "--scene", CROSSING, "--ideal", DEMO_GENOME, "--generations", 2, "--engine", engine,
                 "-o", out)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].startswith("generation") and lines[1].split()[0] == "1" and lines[2].split()[0] == "2"
    invoke("preview", "--scene", CROSSING, "--genome", out, "--curves", tmp_path / "c.csv")


def test_simulate_with_a_panel_of_raters_replays_and_differs_from_one_rater():
    args = ("simulate", "--scene", CROSSING, "--ideal", DEMO_GENOME, "--generations", 3, "--engine", "assisted")
    panel = [invoke(*args, "--raters", 3).output for _ in range(2)]
    assert panel[0] == panel[1] and panel[0] != invoke(*args).output
    refused = invoke(*args, "--raters", 0, ok=False)
    assert refused.exit_code == 1 and "--raters 0: give a whole number of votes" in refused.output


@pytest.mark.parametrize("engine", ["paper", "assisted"])
def test_simulate_with_an_auto_quorum_prints_its_votes_and_replays(engine):
    args = ("simulate", "--scene", CROSSING, "--ideal", DEMO_GENOME, "--generations", 3, "--engine", engine,
            "--raters", "auto")
    runs = [invoke(*args).output for _ in range(2)]
    assert runs[0] == runs[1]  # bit for bit: every draw from the run's seeded streams
    votes = int(runs[0].split("votes: ")[1].split()[0])
    assert 3 * 7 <= votes <= 3 * 7 * 3  # at least one vote a match, at most the cap of 3
    capped = invoke(*args, "--max-votes", 1).output
    assert "votes: 21" in capped  # a cap of 1: one vote a match
    assert invoke(*args[:-2], "--raters", 1).output.splitlines()[:4] == capped.splitlines()[:4]


@pytest.mark.parametrize("bad, message", [
    (("--raters", "auto", "--max-votes", 0), "--max-votes 0: an auto quorum closes a match after 1 to --max-votes"),
    (("--raters", 2, "--max-votes", 3), "--max-votes 3: a cap applies to --raters auto only"),
    (("--raters", "some"), "--raters some: give a whole number of votes a match (1 or more), or auto")])
def test_simulate_refuses_a_bad_quorum_with_what_to_give(bad, message):
    result = invoke("simulate", "--scene", CROSSING, "--ideal", DEMO_GENOME, "--generations", 1, *bad, ok=False)
    assert result.exit_code == 1 and message in result.output
