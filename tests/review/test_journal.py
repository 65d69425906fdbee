import multiprocessing
import time

import pytest

from conftest import CROSSING
from gazeiga.errors import RunError
from gazeiga.ga.config import IGAConfig
from gazeiga.review.create import RunOptions, create_run
from gazeiga.review.journal import JOURNAL, encode_event, load_state, locked, read_journal


@pytest.fixture
def run(tmp_path):
    return create_run(tmp_path / "run", CROSSING, RunOptions(seed=5, ga=IGAConfig(generations=2)))


def test_created_run_replays_to_generation_zero_with_round_one_open(run):
    state = load_state(run.dir)
    assert [e["event"] for e in read_journal(run.dir)] == ["created", "generation", "round_opened"]
    assert len(state.current.individuals) == 8 and state.open_round.number == 1
    assert sorted(i.target for i in state.current.individuals.values()).count(0) in (2, 3)  # equal shares of 3
    assert (run.dir / "gen-000" / "population.json").exists() and (run.dir / "ballots" / "g000-r1.csv").exists()
    assert (run.dir / "scene.toml").read_bytes() == CROSSING.read_bytes()


def test_the_same_seed_gives_the_same_journal(tmp_path):
    a = create_run(tmp_path / "a", CROSSING, RunOptions(seed=9))
    b = create_run(tmp_path / "b", CROSSING, RunOptions(seed=9))
    c = create_run(tmp_path / "c", CROSSING, RunOptions(seed=10))
    def events(run):
        out = read_journal(run.dir)
        out[0]["config"].pop("run")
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
