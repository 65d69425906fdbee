"""Export without GL (no MP4): one champion per folder, swapped in whole; history.csv checked cell by cell."""

import csv
import multiprocessing
import time

import pytest

from conftest import fill_ballot, invoke, new_run, prefers_higher_id, prefers_lower_id
from gazeiga.errors import RunError
from gazeiga.review.export import export_run
from gazeiga.review.journal import locked
from gazeiga.review.run import Run


def play(run_dir, tmp_path, rounds=None, choose=prefers_higher_id):
    """Vote and advance (no rendering) until the run is finished, or for `rounds` rounds."""
    done = 0
    while not Run(run_dir).state.finished and (rounds is None or done < rounds):
        invoke("ingest", run_dir, fill_ballot(run_dir, "ann", choose, tmp_path / "v.csv"))
        invoke("advance", run_dir, "--no-render")
        done += 1


def names(folder):
    return sorted(p.name for p in folder.iterdir())


def champion_files(generation, ident):
    stem = f"best-g{generation:03d}-id{ident}"
    return [f"{stem}-curves.csv", f"{stem}.bvh", f"{stem}.json"]


def test_an_export_folder_holds_one_champion_named_in_every_file_and_is_replaced_whole(tmp_path):
    run_dir = new_run(tmp_path, "--generations", 2)
    play(run_dir, tmp_path, rounds=5, choose=prefers_lower_id)    # generation 0 rated, generation 1 at its final
    out = tmp_path / "out"
    export_run(Run(run_dir), out, render_missing=False)
    early = Run(run_dir).best()
    assert early[0] == 0
    assert names(out) == sorted(["export.json", "fitness.png", "history.csv", *champion_files(*early)])
    play(run_dir, tmp_path)                                       # the final; advance exports by itself
    final = Run(run_dir).best()
    assert final[0] == 1 and final != early
    printed = invoke("export", run_dir, "-o", out, "--no-render").output
    assert f"champion of generation 2: individual {final[1]}" in printed
    assert names(out) == sorted(["export.json", "fitness.png", "history.csv", *champion_files(*final)])
    assert names(run_dir / "export") == names(out)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]   # no temp folder left


def test_export_never_replaces_a_folder_that_is_not_an_export(tmp_path):
    run_dir = new_run(tmp_path, "--generations", 1)
    play(run_dir, tmp_path)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    with pytest.raises(RunError, match="mine: is not an export folder"):
        export_run(Run(run_dir), mine, render_missing=False)
    assert names(mine) == ["thesis.tex"]
    (tmp_path / "empty").mkdir()
    export_run(Run(run_dir), tmp_path / "empty", render_missing=False)   # an empty folder is fine
    assert "export.json" in names(tmp_path / "empty")


def _advance_holding_the_lock(run_dir, started):
    """What `advance` does, slowly: take the lock, then close the final and finish the run."""
    from gazeiga.review.advance import RoundMachine

    run = Run(run_dir)
    machine = RoundMachine(run)
    with locked(run_dir):
        started.set()
        time.sleep(0.5)
        run.reload()
        while machine._next_step() is not None:
            pass


def test_export_reads_the_run_under_its_lock(tmp_path):
    """An export started while an advance holds the lock shows what the advance decided."""
    run_dir = new_run(tmp_path, "--generations", 2)
    play(run_dir, tmp_path, rounds=5)
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
    before = Run(run_dir)
    assert before.best()[0] == 0 and not before.missing_quorum()
    started = multiprocessing.Event()
    holder = multiprocessing.Process(target=_advance_holding_the_lock, args=(run_dir, started))
    holder.start()
    started.wait(10)
    done = export_run(before, tmp_path / "out", render_missing=False)
    holder.join()
    assert done["generation"] == 1 and (done["generation"], done["id"]) == Run(run_dir).best()


def test_history_csv_lists_every_individual_sorted_with_the_runs_genes_and_fitness(tmp_path):
    run_dir = new_run(tmp_path, "--generations", 2)
    play(run_dir, tmp_path)
    run = Run(run_dir)
    with open(run_dir / "export" / "history.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    keys = [(int(r["generation"]), int(r["id"])) for r in rows]
    assert keys == sorted(keys) and len(rows) == 16
    for r in rows:
        generation, ident = int(r["generation"]), int(r["id"])
        ind, genome = run.state.generations[generation].individuals[ident], run.genome(ident)
        assert ident in run.state.generations[generation].individuals
        assert r["target"] == " ".join(genome.targets)
        assert float(r["fitness"]) == run.fitness(generation)[ident]
        assert int(r["champion"]) == (ident == run.state.generations[generation].champion)
        assert r["source"] == ("" if ind.source is None else str(ind.source))
        assert r["parents"] == " ".join(map(str, ind.parents or ()))
        genes = [float(r[name]) for name in list(r)[7:]]
        assert genes == pytest.approx(genome.reals, rel=1e-5, abs=1e-9)
