"""End to end with real OSMesa rendering at a tiny size: new -> render -> ballots -> ingest -> advance
through two generations -> export; and a real `kill -9` in the middle of `render`."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import CROSSING, fill_ballot, invoke, prefers_higher_id, prefers_lower_id
from gazeiga.render import video
from gazeiga.review.journal import read_journal
from gazeiga.review.run import Run

pytestmark = pytest.mark.gl
TINY = ("--size", "96x72", "--fps", "10")


def files_of(run_dir, folder):
    """Finished files by name (hidden `.partial-` temp files of killed writers are not files of the run)."""
    return {p.name: p.read_bytes() for p in sorted((run_dir / folder).glob("*.mp4")) if not p.name.startswith(".")}


def test_two_raters_two_generations_rendered_and_exported(tmp_path):
    run_dir = tmp_path / "run"
    out = invoke("new", run_dir, "--scene", CROSSING, "--seed", 3, "--generations", 2, "--quorum", 2,
                 "--workers", 2, "--silent", *TINY).output
    assert "rendered 8 clips and 4 pairs" in out
    import imageio.v3 as iio

    sheet = iio.imread(run_dir / "gen-000" / "contact.png")  # 8 labelled tiles, 4 x 2
    assert sheet.shape[:2] == (2 * 72 + 2, 4 * 96 + 3 * 2)
    rounds = 0
    while not Run(run_dir).state.finished:
        run = Run(run_dir)
        status = json.loads(invoke("status", run_dir, "--json").output)
        assert all(m["video_ready"] for m in status["matches"])
        for m in status["matches"]:  # every pair decodes to A | B under a header, 60 frames
            info = video.probe(run_dir / m["video"])
            assert (info.n_frames, info.width) == (60, 192)
        tag = f"{status['generation']}-{status['round']}"
        ann = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / f"ann-{tag}.csv")
        bob = fill_ballot(run_dir, "bob", prefers_lower_id if rounds == 0 else prefers_higher_id,
                          tmp_path / f"bob-{tag}.csv")
        if rounds == 2:
            lines = bob.read_text().splitlines(keepends=True)
            lines[1] = "other" + lines[1][len(run.config["run"]):]  # a row of another run: line 2
            bad = tmp_path / "bad.csv"
            bad.write_text("".join(lines))
            result = invoke("ingest", run_dir, ann, bad, ok=False)
            assert result.exit_code == 1 and "bad.csv:2:" in result.output
        invoke("ingest", run_dir, ann, bob)
        invoke("advance", run_dir, "--workers", 2, "--silent")
        rounds += 1
    assert rounds == 6
    run = Run(run_dir)
    # Elites reuse their clips: 8 + 6 children = 14 distinct clips at most.
    assert len(files_of(run_dir, "clips")) <= 14
    export = run_dir / "export"
    for name in ("best.json", "best.mp4", "best.bvh", "best-curves.csv", "history.csv", "fitness.png", "best-sheet.png"):
        assert (export / name).stat().st_size > 0, name
    generation, champion = run.best()
    assert json.loads((export / "best.json").read_text()) == run.genome(champion).to_dict()
    assert video.probe(export / "best.mp4").n_frames == 60
    history = (export / "history.csv").read_text().splitlines()
    assert len(history) == 1 + 16 and history[0].startswith("generation,id,source,parents,target,fitness")


def events_without_name(run_dir):
    events = read_journal(run_dir)
    events[0]["config"].pop("run")
    return events


def _render_in_background(run_dir):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "gazeiga", "render", str(run_dir), "--workers", "2", "--silent"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)


def test_kill_9_during_render_then_render_again_equals_an_uninterrupted_run(tmp_path):
    reference, crashed = tmp_path / "reference", tmp_path / "crashed"
    for run_dir in (reference, crashed):
        invoke("new", run_dir, "--scene", CROSSING, "--seed", 4, "--no-render", *TINY)
    invoke("render", reference, "--workers", 2, "--silent")
    for delay in (1.5, 3.0):  # kill the whole process group (workers and encoders too) mid-render
        proc = _render_in_background(crashed)
        time.sleep(delay)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    for name in files_of(crashed, "clips"):  # whatever has a final name is complete
        assert video.probe(crashed / "clips" / name).n_frames == 60
    invoke("render", crashed, "--workers", 2, "--silent")
    assert files_of(crashed, "clips") == files_of(reference, "clips")
    assert files_of(crashed, "pairs") == files_of(reference, "pairs")
    assert events_without_name(crashed) == events_without_name(reference)


def test_jobs_lines_run_by_a_shell_loop_complete_a_round(tmp_path):
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 5, "--no-render", *TINY)
    lines = invoke("jobs", run_dir).output.splitlines()
    assert len(lines) == 8 and all(" render-clip " in line for line in lines)
    env = {**os.environ, "PATH": f"{os.path.dirname(sys.executable)}:{os.environ['PATH']}"}
    subprocess.run(["bash", "-c", 'while read -r line; do eval "$line" >/dev/null || exit 1; done'],
                   input="\n".join(lines) + "\n", text=True, env=env, check=True)
    assert invoke("jobs", run_dir).output == ""
    out = invoke("render", run_dir, "--silent").output
    assert "rendered 0 clips and 4 pairs" in out
    frames = video.read_frames(run_dir / "pairs" / "g000-r1-m1.mp4")
    assert frames.shape[0] == 60 and np.ptp(frames) > 0
