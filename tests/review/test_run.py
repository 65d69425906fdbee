"""The review pipeline without GL (`--no-render`): state machine, ballots, raters, crashes, locks."""

import json
import multiprocessing
import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from conftest import CROSSING, fill_ballot, invoke, new_run, play_to_the_end, prefers_higher_id, prefers_lower_id
from gazeiga.cli import cli
from gazeiga.ga.config import IGAConfig
from gazeiga.review.advance import advance
from gazeiga.review.create import RunOptions, create_run
from gazeiga.review.journal import JOURNAL, read_journal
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
            assert "bad.csv:" in result.output and "must be one of A-1, A-2, B-2, B-1, got" in result.output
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
    assert re.search(r"a2\.csv:\d+: rater 'ann' already voted [AB]-\d on generation 1 round 1 "
                     r"match \d, this row says [AB]-\d; ingest with `--replace` to let the new vote replace the old "
                     r"one, or fix the row\n$", result.output), result.output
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
    run_dir = new_run(tmp_path, "--quorum", 2)   # two raters answer every match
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
    recorded = [e["file"] for e in read_journal(run_dir) if e["event"] == "votes"]
    assert sorted(recorded) == ["a.csv", "b.csv"]  # each file recorded once


def derived_files(run_dir):
    skip = {"run.lock"}
    return {p.relative_to(run_dir).as_posix(): p.read_bytes() for p in sorted(run_dir.rglob("*"))
            if p.is_file() and p.name not in skip and not p.name.endswith(".csv") or p.parent.name == "ballots"}


@pytest.mark.parametrize("torn", [False, True])
@pytest.mark.parametrize("engine", ["paper", "assisted"])
def test_a_crash_between_any_two_journal_writes_of_advance_resumes_exactly(tmp_path, torn, engine):
    """A kill -9 during `advance` leaves the journal as a prefix of the uninterrupted one (each event
    is one fsynced append), maybe with a torn last line. Every such state must resume identically:
    the assisted engine refits its model from the journal alone and breeds the same generation."""
    run_dir = new_run(tmp_path, "--generations", 2, "--engine", engine)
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
        ("new", run_dir, "--scene", CROSSING),
    ]
    for args in cases:
        result = invoke(*args, ok=False)
        assert result.exit_code == 1, (args, result.output)
        assert result.output.startswith("Error: ") and result.output.count("\n") == 1, result.output


def test_a_pair_is_named_by_what_it_shows_so_a_rolled_back_journal_does_not_reuse_it(tmp_path):
    run_dir = new_run(tmp_path)
    kept = journal(run_dir)                                   # generation 0, round 1 open, no votes
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
    invoke("advance", run_dir, "--no-render")
    first = json.loads(invoke("status", run_dir, "--json").output)["matches"]
    assert all(re.fullmatch(r"pairs/g000-r2-m\d-[0-9a-f]{8}\.mp4", m["video"]) for m in first)
    for m in first:                                           # as if `render` had made them
        (run_dir / m["video"]).parent.mkdir(exist_ok=True)
        (run_dir / m["video"]).write_bytes(b"pair")
    (run_dir / JOURNAL).write_bytes(kept)                     # rolled back at a line boundary
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_lower_id, tmp_path / "w.csv"))
    invoke("advance", run_dir, "--no-render")
    again = json.loads(invoke("status", run_dir, "--json").output)["matches"]
    for old, new in zip(first, again):
        assert (old["a"], old["b"]) != (new["a"], new["b"])   # other individuals meet now
        assert new["video"] != old["video"] and not new["video_ready"]


def test_population_json_has_the_fitness_of_every_rated_generation(tmp_path):
    run_dir = new_run(tmp_path, "--generations", 2)
    play_to_the_end(run_dir, tmp_path)
    run = Run(run_dir)
    for gen in run.state.generations:
        people = json.loads((run_dir / f"gen-{gen.number:03d}" / "population.json").read_text())
        assert {p["id"]: p["fitness"] for p in people} == run.fitness(gen.number)


def snapshot(run_dir):
    """Every file with its bytes and inode: an atomic rewrite changes the inode even with equal bytes."""
    return {p.relative_to(run_dir).as_posix(): (p.read_bytes(), p.stat().st_ino)
            for p in sorted(run_dir.rglob("*")) if p.is_file()}


def test_advance_on_a_finished_run_says_so_and_writes_nothing(tmp_path):
    run_dir = new_run(tmp_path, "--generations", 1)
    play_to_the_end(run_dir, tmp_path)
    best = next((run_dir / "export").glob("best-*.json"))
    best.write_text(best.read_text().replace('"eye": 1.0', '"eye": 0.9'))   # README: best.json is editable
    before = snapshot(run_dir)
    out = invoke("advance", run_dir).output
    assert "the run is finished" in out
    assert snapshot(run_dir) == before


def _partial_of_a_dead_writer(path):
    """A temp file made by a process that has exited since (a writer killed mid-write)."""
    code = f"from gazeiga.fsio import partial_path; p = partial_path({str(path)!r}); p.write_bytes(b'x'); print(p)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return Path(out.strip())


def test_every_mutating_command_sweeps_the_temp_files_of_dead_writers(tmp_path):
    run_dir = new_run(tmp_path, "--generations", 1)
    play_to_the_end(run_dir, tmp_path)
    (run_dir / "pairs").mkdir()
    left = [_partial_of_a_dead_writer(run_dir / f) for f in ("pairs/g000-r3-m1.mp4", "gen-000/population.json",
                                                             "export/history.csv", "journal.torn-9.jsonl")]
    assert all(p.exists() for p in left)
    invoke("advance", run_dir)          # a finished run: nothing to do, but the leftovers go at once
    assert not any(p.exists() for p in left)


def test_run_toml_is_a_read_only_snapshot_that_changes_nothing(tmp_path):
    run_dir = new_run(tmp_path)
    toml = run_dir / "run.toml"
    assert not os.access(toml, os.W_OK) or os.geteuid() == 0
    assert stat.S_IMODE(toml.stat().st_mode) == 0o444
    assert toml.read_text().startswith("# gazeiga run settings: a read-only snapshot")
    toml.chmod(0o644)
    toml.write_text(toml.read_text().replace("quorum = 1", "quorum = 5"))
    assert Run(run_dir).config.quorum == 1


def test_an_assisted_run_answers_with_the_model_and_says_how_sure_it_is(tmp_path):
    run_dir = new_run(tmp_path, "--generations", 2, "--engine", "assisted")
    assert 'engine = "assisted"' in (run_dir / "run.toml").read_text()
    out = play_to_the_end(run_dir, tmp_path, prefers_lower_id)
    assert "the model's best of all generations is individual 0" in out  # ann always prefers the lowest id
    run = Run(run_dir)
    assert run.state.finished.best == 0 and run.best() == (1, 0)
    info = json.loads(invoke("status", run_dir, "--json").output)
    assert info["engine"] == "assisted" and info["best_so_far"]["id"] == 0
    assert info["best_so_far"]["estimate"] > 0 and info["best_so_far"]["sd"] > 0
    text = invoke("status", run_dir).output
    assert "best so far: individual 0, the model's best after generation 2: +" in text
    assert "over the average clip of generation 1" in text
    paper = json.loads(invoke("status", new_run(tmp_path, name="paper"), "--json").output)
    assert paper["engine"] == "paper" and paper["best_so_far"] is None


def test_an_assisted_run_whose_answer_is_not_the_last_champion_finishes_and_reads_back(tmp_path):
    """The assisted engine's answer is any individual shown; its `finished` event must read back even
    when that is not the last generation's champion (it once failed the journal's own check)."""
    run_dir = new_run(tmp_path, "--generations", 2, "--engine", "assisted")
    for rule in (prefers_lower_id, prefers_higher_id):  # generation 2 crowns what generation 1 voted down
        generation = Run(run_dir).state.current.number
        while not Run(run_dir).state.finished and Run(run_dir).state.current.number == generation:
            invoke("ingest", run_dir, fill_ballot(run_dir, "ann", rule, tmp_path / "v.csv"))
            out = invoke("advance", run_dir, "--no-render").output
    run = Run(run_dir)
    champion = run.state.current.champion
    assert run.state.finished and run.state.finished.best != champion
    assert f"the model's best of all generations is individual {run.state.finished.best}" in out
    assert f"exported the model's best after generation 2: individual {run.state.finished.best}" in out
    manifest = json.loads((run_dir / "export" / "export.json").read_text())
    assert manifest["answer"] == f"individual {run.state.finished.best}, the model's best after generation 2"
    assert run.best() == (1, run.state.finished.best)
    assert json.loads(invoke("status", run_dir, "--json").output)["best_so_far"]["id"] == run.best()[1]


@pytest.mark.parametrize("engine", ["paper", "assisted"])
@pytest.mark.parametrize("population", [2, 16])
def test_a_population_other_than_8_runs_to_the_end(tmp_path, population, engine):
    """`--population` takes any power of two: the paper's constants are adapted (elites, and a champion
    fitness that keeps a 4-round bracket's fitness positive), not refused with advice nobody can follow."""
    run_dir = new_run(tmp_path, "--population", population, "--generations", 3, "--engine", engine)
    play_to_the_end(run_dir, tmp_path)
    run = Run(run_dir)
    assert [len(g.individuals) for g in run.state.generations] == [population] * 3
    assert all(min(run.fitness(g).values()) > 0 for g in range(3))
    assert run.ga_config.elites == (1 if population == 2 else 2)
    for bad in (1, 6, 2048):
        result = invoke("new", tmp_path / f"bad{bad}", "--scene", CROSSING, "--population", bad, "--no-render", ok=False)
        assert result.exit_code == 2 and "is not a power of two from 2 to 1024" in result.output


def test_export_removes_what_a_killed_export_left_beside_its_folder(tmp_path):
    run_dir = new_run(tmp_path, "--generations", 1)
    play_to_the_end(run_dir, tmp_path)
    left = _partial_of_a_dead_writer(run_dir / "export")       # a killed export's temp folder (a file will do)
    assert left.exists() and left.parent == run_dir
    invoke("export", run_dir, "--no-render")
    assert not left.exists()


def test_a_library_caller_of_advance_gets_the_export_the_command_writes(tmp_path):
    """The export policy is the run's, not the command's: the advance that finishes writes the export,
    a later one leaves it alone, and one after an export that went missing writes it again."""
    run = create_run(tmp_path / "run", CROSSING, RunOptions(seed=3, ga=IGAConfig.for_population(2, generations=1)))
    run.desk.record_vote("ann", 1, "A-1")
    done = advance(run, render_missing=False)
    assert done.steps[-1].startswith("finished: the champion of generation 1 is individual ")
    assert done.exported["dir"] == run.layout.export and (run.layout.export / "export.json").is_file()
    again = advance(run, render_missing=False)
    assert again.exported is None and again.steps == [
        f"the run is finished: nothing to do (its export is in {run.layout.export})"]
    shutil.rmtree(run.layout.export)
    rewritten = advance(run, render_missing=False)
    assert rewritten.steps == ["the run is finished, but its export is missing: writing it"]
    assert rewritten.exported["files"] == done.exported["files"]
