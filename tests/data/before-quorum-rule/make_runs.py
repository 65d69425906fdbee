"""How the runs in this folder were made: with gazeiga from before a run's quorum rule left out
model_weight (main at 071be11), checked out at OLD (`git archive 071be11 | tar -x -C OLD`), then
`python make_runs.py OUT OLD`; journal.jsonl, scene.toml and run.toml were kept. Their `created` event's
quorum_rule holds model_weight 0.0; tests/review/test_sequence_run.py replays them with today's code."""
import csv
import io
import shutil
import sys
from pathlib import Path

OLD = sys.argv[2]
sys.path.insert(0, OLD)
from click.testing import CliRunner

from gazeiga.cli import cli
from gazeiga.review.run import Run


def invoke(*args, ok=True):
    r = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert r.exit_code == 0 or not ok, r.output
    return r


def choose(a, b, k):  # a deterministic scripted rater with every answer kind
    return ("A-1", "A-2", "B-2", "B-1")[(3 * a + 5 * b + k) % 4]


out = Path(sys.argv[1])
for engine in ("paper", "assisted"):
    run_dir = out / engine
    invoke("new", run_dir, "--scene", f"{OLD}/scenes/crossing.toml", "--seed", 29, "--engine", engine,
           "--generations", 3, "--quorum", "auto", "--no-render")
    k = 0
    while not Run(run_dir).state.finished:
        for rater in ("ann", "bob", "cy"):
            r = invoke("ballot", run_dir, "--rater", rater, ok=False)
            if r.exit_code != 0:
                continue
            rows = list(csv.reader(io.StringIO(r.output)))
            for row in rows[1:]:
                row[8] = choose(int(row[4]), int(row[5]), k + len(rater))
            with open(out / "v.csv", "w", newline="") as f:
                csv.writer(f).writerows(rows)
            invoke("ingest", run_dir, out / "v.csv")
        if invoke("advance", run_dir, "--no-render", ok=False).exit_code == 0:
            k += 1
    for p in run_dir.iterdir():
        if p.name not in ("journal.jsonl", "scene.toml", "run.toml"):
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    (out / "v.csv").unlink()
