"""How the runs in this folder were made: with gazeiga from before gaze sequences (main at da5a5f8),
checked out at OLD (`git archive da5a5f8 | tar -x -C OLD`), then `python make_runs.py OUT OLD`;
journal.jsonl, scene.toml, run.toml and export/ (history.csv, export.json, the genome) were kept.
tests/review/test_sequence_run.py replays them with today's code."""
import csv
import io
import sys
from pathlib import Path

OLD = sys.argv[2]
sys.path.insert(0, OLD)
from click.testing import CliRunner

from gazeiga.cli import cli
from gazeiga.review.run import Run


def invoke(*args):
    r = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return r.output


def choose(a, b, rnd):  # a deterministic scripted rater with every answer kind
    return ("A-1", "A-2", "B-2", "B-1")[(3 * a + 5 * b + rnd) % 4]


out = Path(sys.argv[1])
for engine, gens in (("paper", 4), ("assisted", 4)):
    run_dir = out / engine
    invoke("new", run_dir, "--scene", f"{OLD}/scenes/crossing.toml", "--seed", 23, "--engine", engine,
           "--generations", gens, "--quorum", 2, "--no-render")
    k = 0
    while not Run(run_dir).state.finished:
        for rater in ("ann", "bob"):
            text = invoke("ballot", run_dir, "--rater", rater)
            rows = list(csv.reader(io.StringIO(text)))
            for row in rows[1:]:
                row[8] = choose(int(row[4]), int(row[5]), k + (rater == "bob"))
            with open(out / "v.csv", "w", newline="") as f:
                csv.writer(f).writerows(rows)
            invoke("ingest", run_dir, out / "v.csv")
        invoke("advance", run_dir, "--no-render")
        k += 1
    (out / "v.csv").unlink()
