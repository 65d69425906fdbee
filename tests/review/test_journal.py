import json
import multiprocessing
import shutil
import time

import pytest

from conftest import CROSSING, fill_ballot, invoke, new_run, prefers_higher_id
from gazeiga.errors import RunError
from gazeiga.ga.config import IGAConfig
from gazeiga.review.create import RunOptions, create_run
from gazeiga.review.journal import JOURNAL, encode_event, load_state, locked, read_journal
from gazeiga.review.run import Run


@pytest.fixture
def run(tmp_path):
    return create_run(tmp_path / "run", CROSSING, RunOptions(seed=5, ga=IGAConfig(generations=2)))


def test_created_run_replays_to_generation_zero_with_round_one_open(run):
    state = load_state(run.dir)
    assert [e["event"] for e in read_journal(run.dir)] == ["created", "generation", "round_opened"]
    assert len(state.current.individuals) == 8 and state.open_round.number == 1
    assert sorted(i.targets[0] for i in state.current.individuals.values()).count(0) in (2, 3)  # equal shares of 3
    assert (run.dir / "gen-000" / "population.json").exists() and (run.dir / "ballots" / "g000-r1.csv").exists()
    assert (run.dir / "scene.toml").read_bytes() == CROSSING.read_bytes()


def test_the_same_seed_gives_the_same_journal(tmp_path):
    a = create_run(tmp_path / "a", CROSSING, RunOptions(seed=9))
    b = create_run(tmp_path / "b", CROSSING, RunOptions(seed=9))
    c = create_run(tmp_path / "c", CROSSING, RunOptions(seed=10))

    def events(run):
        out = read_journal(run.dir)
        for key in ("run", "run_id"):   # the name, and the id drawn for this run
            out[0]["config"].pop(key)
        return out

    assert events(a) == events(b) != events(c)


def test_an_existing_run_directory_is_refused(run):
    with pytest.raises(RunError, match="already exists and is not empty"):
        create_run(run.dir, CROSSING, RunOptions())


def test_a_corrupted_line_is_reported_with_its_line_number(run):
    path = run.dir / JOURNAL
    lines = path.read_text().splitlines(keepends=True)
    lines[1] = lines[1].replace('"generation":0', '"generation":1', 1)  # still valid JSON
    path.write_text("".join(lines))
    with pytest.raises(RunError, match=r"journal.jsonl:2: journal line fails its checksum"):
        load_state(run.dir)


def test_a_truncated_middle_line_is_reported(run):
    path = run.dir / JOURNAL
    lines = path.read_text().splitlines(keepends=True)
    lines[1] = lines[1][:40] + "\n"
    path.write_text("".join(lines))
    with pytest.raises(RunError, match=r"journal.jsonl:2: corrupted journal line"):
        load_state(run.dir)


def test_a_torn_last_line_is_reported_then_set_aside_by_the_next_mutation(run):
    path = run.dir / JOURNAL
    good = path.read_bytes()
    path.write_bytes(good + encode_event(4, "votes", {"x": 1}).encode()[:25])
    with pytest.raises(RunError, match=r"journal.jsonl:4: the last journal line is incomplete"):
        load_state(run.dir)
    warnings = []
    assert load_state(run.dir, warnings).n_events == 3 and "ignored" in warnings[0]
    with locked(run.dir) as notices:
        assert notices and "set aside an interrupted journal write" in notices[0]
    assert path.read_bytes() == good
    assert (run.dir / "journal.torn-4.jsonl").exists()
    load_state(run.dir)


def test_events_out_of_order_are_refused(run):
    path = run.dir / JOURNAL
    extra = encode_event(4, "round_opened", {"generation": 0, "round": 2, "matches": []})
    path.write_text(path.read_text() + extra + "\n")
    with pytest.raises(RunError, match=r"journal.jsonl:4: event 'round_opened' does not fit"):
        load_state(run.dir)


def test_sequence_gaps_are_refused(run):
    path = run.dir / JOURNAL
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + lines[2])
    with pytest.raises(RunError, match=r"journal.jsonl:2: journal sequence number 3"):
        load_state(run.dir)


def _hold_lock(run_dir, seconds, started):
    with locked(run_dir):
        started.set()
        time.sleep(seconds)


def test_the_lock_serialises_and_times_out_with_a_message(run):
    started = multiprocessing.Event()
    holder = multiprocessing.Process(target=_hold_lock, args=(run.dir, 1.5, started))
    holder.start()
    started.wait(10)
    with pytest.raises(RunError, match="held the run's lock"):
        with locked(run.dir, timeout_s=0.2):
            pass
    t0 = time.monotonic()
    with locked(run.dir, timeout_s=10):
        assert time.monotonic() - t0 > 0.3  # it waited for the holder
    holder.join()


def test_not_a_run(tmp_path):
    with pytest.raises(RunError, match="not a gazeiga run"):
        load_state(tmp_path)


def test_a_last_line_without_its_newline_but_a_valid_crc_is_kept(run):
    path = run.dir / JOURNAL
    good = path.read_bytes()
    path.write_bytes(good[:-1])                   # complete, only its "\n" was not written
    assert load_state(run.dir).n_events == 3       # no error, no warning: the event counts
    with locked(run.dir) as notices:
        assert notices == []
    assert path.read_bytes() == good and not list(run.dir.glob("journal.torn-*"))


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """A run with every kind of event: created, generation, round_opened, votes, round_closed, round_opened."""
    tmp_path = tmp_path_factory.mktemp("played")
    run_dir = new_run(tmp_path)
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
    invoke("advance", run_dir, "--no-render")
    return run_dir


def _edit(run_dir, line, change):
    """Edit event `line` (from 1) and give it a correct CRC again, as a determined person could."""
    path = run_dir / JOURNAL
    lines = path.read_text().splitlines()
    event = json.loads(lines[line - 1])
    del event["crc"]
    seq, kind = event.pop("seq"), event.pop("event")
    change(event)
    lines[line - 1] = encode_event(seq, kind, event)
    path.write_text("\n".join(lines) + "\n")


EDITS = [
    (1, lambda e: e["config"].pop("quorum"), "config.quorum: missing"),
    (1, lambda e: e["config"].pop("render"), "config.render: missing"),
    (1, lambda e: e["config"].update(engine="fancy"), "config.engine: must be one of paper, assisted"),
    (1, lambda e: e["config"]["iga"].update(population="8"), "config.iga: population must be a power of two"),
    (1, lambda e: e["config"]["render"].update(width=481), "config.render: render width 481"),
    (1, lambda e: e.update(config=5), "config: must be an object"),
    (2, lambda e: e["individuals"][0].pop("u"), "individuals[0].u: missing"),
    (2, lambda e: e["individuals"][0].update(u=[0.5]), "individuals[0].u: must be a list of 16 numbers in [0, 1]"),
    (2, lambda e: e["individuals"][1].update(id="x"), "individuals[1].id: must be a whole number"),
    (2, lambda e: e["individuals"][1].update(target=9), "individuals[1].target: must be a target index"),
    (3, lambda e: e.pop("matches"), "matches: missing"),
    (3, lambda e: e.update(matches="x"), "matches: must be a list"),
    (3, lambda e: e["matches"][0].update(a="zz"), "matches[0].a: must be a whole number"),
    (3, lambda e: e["matches"][0].update(a=99), "matches[0].a: individual 99 is not in generation 0"),
    (3, lambda e: e.update(round="1"), "round: must be a whole number"),
    (4, lambda e: e["votes"][0].update(vote="X"), "votes[0].vote: must be one of A-1, A-2, B-2, B-1"),
    (4, lambda e: e["votes"][0].update(match=9), "votes[0].match: no match 9 is open"),
    (4, lambda e: e["votes"][0].update(rater=5), "votes[0].rater: must be text"),
    (5, lambda e: e["outcomes"][0].update(winner=99), "outcomes[0].winner: must be one of the match's two individuals"),
    (5, lambda e: e["outcomes"].pop(), "outcomes: must give every match of the round once"),
    (6, lambda e: e.update(generation=True), "generation: must be a whole number"),
]


@pytest.mark.parametrize("line, change, message", EDITS, ids=[m for _, _, m in EDITS])
def test_an_edited_event_with_a_recomputed_crc_is_a_one_line_error_naming_line_and_field(played, tmp_path, line, change,
                                                                                          message):
    run_dir = tmp_path / "run"
    shutil.copytree(played, run_dir)
    _edit(run_dir, line, change)
    with pytest.raises(RunError) as error:
        Run(run_dir)
    text = str(error.value)
    assert text.startswith(f"{run_dir / JOURNAL}:{line}: ") and "\n" not in text, text
    assert message in text and "restore the run from a backup" in text, text
    assert "Error" not in text.split(":", 2)[2], text        # no Python exception names
    result = invoke("status", run_dir, ok=False)
    assert result.exit_code == 1 and result.output.count("\n") == 1


def test_a_journal_line_with_a_5000_digit_number_is_a_corrupted_line(run):
    path = run.dir / JOURNAL
    path.write_text(path.read_text().replace('"generation":0', '"generation":' + "9" * 5000, 1))
    with pytest.raises(RunError, match=r"journal.jsonl:2: corrupted journal line"):
        load_state(run.dir)
