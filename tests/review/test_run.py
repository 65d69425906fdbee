"""The review pipeline without GL (`--no-render`): state machine, ballots, raters, crashes, locks."""

import json
import multiprocessing
import shutil

import pytest
from click.testing import CliRunner

from conftest import CROSSING, fill_ballot, invoke, new_run, prefers_higher_id, prefers_lower_id
from gazeiga.cli import cli
from gazeiga.review.journal import JOURNAL
from gazeiga.review.run import Run


def journal(run_dir):
    return (run_dir / JOURNAL).read_bytes()


def test_two_raters_take_a_run_through_two_generations(tmp_path):
    run_dir = new_run(tmp_path, "--generations", 2, "--quorum", 2)
    rounds = 0
    while not Run(run_dir).state.finished:
        rnd = Run(run_dir).state.open_round
        tag = f"g{rnd.generation}r{rnd.number}"
        ann = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / f"ann-{tag}.csv")
        bob = fill_ballot(run_dir, "bob", prefers_higher_id, tmp_path / f"bob-{tag}.csv")
        if rounds == 1:  # one malformed file: rejected whole, nothing recorded
            bad = tmp_path / "bad.csv"
            bad.write_text(bob.read_text().replace("B-2", "B3", 1).replace("A-1", "A3", 1))
            before = journal(run_dir)
            result = invoke("ingest", run_dir, ann, bad, ok=False)
            assert result.exit_code == 1 and result.output.count("\n") == 1
            assert "bad.csv:" in result.output and "is not one of A-1, A-2, B-2, B-1" in result.output
            assert journal(run_dir) == before
        invoke("ingest", run_dir, ann)
        waiting = invoke("advance", run_dir, "--no-render").output
        assert "waiting for votes" in waiting  # quorum 2: one rater is not enough
        invoke("ingest", run_dir, bob, ann)  # ann again: a no-op
        invoke("advance", run_dir, "--no-render")
        rounds += 1
    assert rounds == 6
    run = Run(run_dir)
    champion = run.best()
    assert champion[0] == 1
    # Both raters always prefer the higher id, so the champion of each generation is its highest id.
    for gen in run.state.generations:
        assert gen.rounds[-1].outcomes[1].winner == max(gen.individuals)
        assert all(len(r.votes) == 2 * len(r.matches) for r in gen.rounds)
    fitness = run.fitness(1)
    assert max(fitness, key=fitness.get) == champion[1] and fitness[champion[1]] == 10
    elites = [i for i in run.state.generations[1].individuals.values() if i.source is not None]
    assert len(elites) == 2 and all(i.id in run.state.generations[0].individuals for i in elites)
    status = json.loads(invoke("status", run_dir, "--json").output)
    assert status["finished"] and status["best_so_far"]["id"] == champion[1]


def test_raters_disagreeing_are_aggregated_and_clearly_needs_a_clear_mean(tmp_path):
    run_dir = new_run(tmp_path, "--quorum", 2)
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "a.csv"),
           fill_ballot(run_dir, "bob", prefers_lower_id, tmp_path / "b.csv"))
    invoke("advance", run_dir, "--no-render")
    rnd = Run(run_dir).state.current.rounds[0]
    for m, match in rnd.matches.items():
        o = rnd.outcomes[m]
        assert not o.clearly  # +2/-2 or +1/-1 ... never a clear mean when they disagree
        if match.a > match.b:  # ann says A-1 (+2), bob says B-1 (-2): a tie, broken by a journalled seeded draw
            assert o.tie_broken and o.mean == 0


def test_same_rater_changing_a_vote_needs_replace(tmp_path):
    run_dir = new_run(tmp_path)
    first = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "a1.csv")
    second = fill_ballot(run_dir, "ann", prefers_lower_id, tmp_path / "a2.csv")
    invoke("ingest", run_dir, first)
    before = journal(run_dir)
    result = invoke("ingest", run_dir, second, ok=False)
    assert result.exit_code == 1 and "--replace" in result.output and journal(run_dir) == before
    invoke("ingest", run_dir, second, "--replace")
    votes = Run(run_dir).state.open_round.votes
    assert len(votes) == 4 and all(v.vote in ("A-2", "B-1") for v in votes)


def test_votes_for_a_closed_round_or_another_run_name_the_line(tmp_path):
    run_dir = new_run(tmp_path)
    old = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "old.csv")
    invoke("ingest", run_dir, old)
    invoke("advance", run_dir, "--no-render")
    result = invoke("ingest", run_dir, old, ok=False)
    assert result.exit_code == 1 and "old.csv:2:" in result.output and "closed" in result.output
    other = new_run(tmp_path, name="other")
    result = invoke("ingest", other, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "x.csv"), ok=False)
    assert "x.csv:2:" in result.output and "ballot is for run" in result.output


def test_interactive_vote(tmp_path):
    run_dir = new_run(tmp_path)
    out = invoke("vote", run_dir, "--rater", "cat", input="1\nx\n3\ns\nq\n").output
    assert "recorded A-1" in out and "recorded B-2" in out and "still short of the quorum" in out
    votes = Run(run_dir).state.open_round.votes
    assert [(v.match, v.vote, v.rater) for v in votes] == [(1, "A-1", "cat"), (2, "B-2", "cat")]
    out = invoke("vote", run_dir, "--rater", "cat", input="4\n2\n").output  # only what is left
    assert "2 matches to rate" in out and "every match has its quorum" in out
    assert "opened generation 1 round 2" in invoke("advance", run_dir, "--no-render").output


def _ingest(run_dir, path):
    CliRunner().invoke(cli, ["ingest", str(run_dir), str(path)], catch_exceptions=False)


def test_two_ingests_at_once_both_land(tmp_path):
    run_dir = new_run(tmp_path)
    a = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "a.csv")
    b = fill_ballot(run_dir, "bob", prefers_lower_id, tmp_path / "b.csv")
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_ingest, args=(run_dir, p)) for p in (a, b) * 3]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    votes = Run(run_dir).state.open_round.votes
    assert sorted(v.rater for v in votes) == ["ann"] * 4 + ["bob"] * 4
    assert len(Run(run_dir).state.sources) == 2  # each file recorded once


def derived_files(run_dir):
    skip = {"run.lock"}
    return {p.relative_to(run_dir).as_posix(): p.read_bytes() for p in sorted(run_dir.rglob("*"))
            if p.is_file() and p.name not in skip and not p.name.endswith(".csv") or p.parent.name == "ballots"}


@pytest.mark.parametrize("torn", [False, True])
def test_a_crash_between_any_two_journal_writes_of_advance_resumes_exactly(tmp_path, torn):
    """A kill -9 during `advance` leaves the journal as a prefix of the uninterrupted one (each event
    is one fsynced append), maybe with a torn last line. Every such state must resume identically."""
    run_dir = new_run(tmp_path, "--generations", 2)
    for _ in range(2):  # through round 1 and 2 of generation 0
        invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
        invoke("advance", run_dir, "--no-render")
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
    start = journal(run_dir).splitlines(keepends=True)
    reference = tmp_path / "reference"
    shutil.copytree(run_dir, reference)
    invoke("advance", reference, "--no-render")  # closes the final, breeds generation 1, opens round 1
    full = journal(reference).splitlines(keepends=True)
    assert len(full) == len(start) + 3
    for k in range(len(start), len(full)):
        crashed = tmp_path / f"crash-{k}"
        shutil.copytree(run_dir, crashed)
        tail = full[k][: len(full[k]) // 2] if torn else b""
        (crashed / JOURNAL).write_bytes(b"".join(full[:k]) + tail)
        invoke("advance", crashed, "--no-render")
        assert journal(crashed) == journal(reference)
        assert derived_files(crashed).keys() >= {"gen-001/population.json", "ballots/g001-r1.csv"}
        ours, theirs = derived_files(crashed), derived_files(reference)
        assert {k2: v for k2, v in ours.items() if "torn" not in k2} == theirs


def test_bad_inputs_give_one_line_errors(tmp_path):
    run_dir = new_run(tmp_path)
    cases = [
        ("status", tmp_path / "nope"),
        ("ingest", run_dir, tmp_path / "missing.csv"),
        ("new", tmp_path / "x", "--scene", tmp_path / "none.toml"),
        ("new", tmp_path / "y", "--scene", CROSSING, "--population", 6),
        ("new", run_dir, "--scene", CROSSING),
    ]
    for args in cases:
        result = invoke(*args, ok=False)
        assert result.exit_code == 1, (args, result.output)
        assert result.output.startswith("Error: ") and result.output.count("\n") == 1, result.output
