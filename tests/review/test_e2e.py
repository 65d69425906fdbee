"""End to end with real OSMesa rendering at a tiny size: new -> render -> ballots -> ingest -> advance
through two generations -> export; and a real `kill -9` in the middle of `render`."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import CROSSING, fill_ballot, invoke, prefers_higher_id, prefers_lower_id
from gazeiga.render import compose, video
from gazeiga.render.settings import RenderSettings
from gazeiga.review.journal import read_journal
from gazeiga.review.layout import clip_name
from gazeiga.review.run import Run

pytestmark = [pytest.mark.gl, pytest.mark.timeout(900)]  # whole runs rendered: slow by design
TINY = ("--size", "96x72", "--fps", "5")   # 30 frames a clip


def files_of(run_dir, folder):
    """Finished files by name (hidden `.partial-` temp files of killed writers are not files of the run)."""
    return {p.name: p.read_bytes() for p in sorted((run_dir / folder).glob("*.mp4")) if not p.name.startswith(".")}


def test_two_raters_two_generations_rendered_and_exported(tmp_path):
    run_dir = tmp_path / "run"
    out = invoke("new", run_dir, "--scene", CROSSING, "--seed", 3, "--generations", 2, "--quorum", 2,
                 "--population", 4, "--workers", 2, "--silent", *TINY).output
    assert "rendered 4 clips and 2 pairs" in out
    import imageio.v3 as iio

    sheet = iio.imread(run_dir / "gen-000" / "contact.png")  # 4 labelled tiles in a row
    assert sheet.shape[:2] == (72, 4 * 96 + 3 * 2)
    rounds = 0
    while not Run(run_dir).state.finished:
        run = Run(run_dir)
        status = json.loads(invoke("status", run_dir, "--json").output)
        assert all(m["video_ready"] for m in status["matches"])
        for m in status["matches"]:  # every pair decodes to A | divider | B under a header, 30 frames
            info = video.probe(run_dir / m["video"])
            assert (info.n_frames, info.width) == (30, compose.pair_size(96, 72)[0])
        tag = f"{status['generation']}-{status['round']}"
        ann = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / f"ann-{tag}.csv")
        bob = fill_ballot(run_dir, "bob", prefers_lower_id if rounds == 0 else prefers_higher_id,
                          tmp_path / f"bob-{tag}.csv")
        if rounds == 2:
            lines = bob.read_text().splitlines(keepends=True)
            lines[1] = "other" + lines[1][len(run.config.run):]  # a row of another run: line 2
            bad = tmp_path / "bad.csv"
            bad.write_text("".join(lines))
            result = invoke("ingest", run_dir, ann, bad, ok=False)
            assert result.exit_code == 1 and "bad.csv:2:" in result.output
        if rounds == 3:   # before the last votes: an export shows generation 1's champion
            early = Run(run_dir).best()
            assert f"individual {early[1]} to " in invoke("export", run_dir).output
        invoke("ingest", run_dir, ann, bob)
        invoke("advance", run_dir, "--workers", 2, "--silent")
        rounds += 1
    assert rounds == 4
    run = Run(run_dir)
    # Elites reuse their clips: 4 + 2 children = 6 distinct clips at most.
    assert len(files_of(run_dir, "clips")) <= 6
    export = run_dir / "export"
    generation, champion = run.best()
    assert (generation, champion) != early
    stem = f"best-g{generation:03d}-id{champion}"    # the final advance replaced the whole folder
    assert sorted(p.name for p in export.iterdir()) == sorted(
        [f"{stem}{end}" for end in (".json", ".mp4", ".bvh", "-curves.csv", "-sheet.png")]
        + ["export.json", "fitness.png", "history.csv"])
    assert all(p.stat().st_size > 0 for p in export.iterdir())
    assert json.loads((export / f"{stem}.json").read_text()) == run.genome(champion).to_dict()
    assert json.loads((export / "export.json").read_text())["id"] == champion
    assert video.read_frames(export / f"{stem}.mp4").tobytes() == video.read_frames(run.clip_path(champion)).tobytes()
    history = (export / "history.csv").read_text().splitlines()
    assert len(history) == 1 + 8 and history[0].startswith("generation,id,source,parents,target,fitness")


def events_without_name(run_dir):
    events = read_journal(run_dir)
    for key in ("run", "run_id"):
        events[0]["config"].pop(key)
    return events


def _render_in_background(run_dir):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "gazeiga", "render", str(run_dir), "--workers", "2", "--silent"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)


def _wait_for(predicate, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def test_kill_9_during_render_then_render_again_equals_an_uninterrupted_run(tmp_path):
    reference, crashed = tmp_path / "reference", tmp_path / "crashed"
    for run_dir in (reference, crashed):
        invoke("new", run_dir, "--scene", CROSSING, "--seed", 4, "--population", 4, "--no-render", *TINY)
    invoke("render", reference, "--workers", 2, "--silent")
    proc = _render_in_background(crashed)
    _wait_for(lambda: files_of(crashed, "clips"))       # the first clip is finished: kill mid-render
    os.killpg(proc.pid, signal.SIGKILL)                 # the whole group: workers and encoders too
    proc.wait()
    finished = files_of(crashed, "clips")
    assert 1 <= len(finished) < 4 and not files_of(crashed, "pairs")   # the kill landed mid-render
    for name in finished:                                # whatever has a final name is complete
        assert video.probe(crashed / "clips" / name).n_frames == 30
    out = invoke("render", crashed, "--workers", 2, "--silent").output
    assert f"rendered {4 - len(finished)} clip" in out
    assert files_of(crashed, "clips") == files_of(reference, "clips")
    assert files_of(crashed, "pairs") == files_of(reference, "pairs")
    assert events_without_name(crashed) == events_without_name(reference)


def test_jobs_lines_run_by_a_shell_without_gazeiga_on_its_path(tmp_path):
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 5, "--population", 4, "--no-render", *TINY)
    gazeiga = Path(sys.executable).with_name("gazeiga")        # as the README says: .venv/bin/gazeiga
    lines = subprocess.run([str(gazeiga), "jobs", str(run_dir)], capture_output=True, text=True,
                           check=True).stdout.splitlines()
    assert len(lines) == 4 and all(line.startswith(f"{gazeiga} render-clip --scene /") for line in lines)
    env = {**os.environ, "PATH": "/usr/bin:/bin"}              # no gazeiga, no venv on the PATH
    subprocess.run(["bash", "-c", 'while read -r line; do eval "$line" >/dev/null || exit 1; done'],
                   input="\n".join(lines[:2]) + "\n", text=True, env=env, check=True, cwd=tmp_path)
    assert len(invoke("jobs", run_dir, "--exe", "gazeiga").output.splitlines()) == 2
    out = invoke("render", run_dir, "--silent").output
    assert "rendered 2 clips and 2 pairs" in out                # the two farm clips were taken as done
    frames = video.read_frames(next((run_dir / "pairs").glob("g000-r1-m1-*.mp4")))
    assert frames.shape[0] == 30 and np.ptp(frames) > 0


def test_a_run_made_with_egl_renders_its_clips_with_egl(tmp_path):
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 6, "--population", 4, "--no-render", "--gl", "egl",
           "--size", "64x48", "--fps", "5")
    status = json.loads(invoke("status", run_dir, "--json").output)
    assert status["render"] == {"width": 64, "height": 48, "fps": 5, "inset": True, "gl": "egl", "overlay": "none"}
    assert "rendered 4 clips and 2 pairs" in invoke("render", run_dir, "--workers", 2, "--silent").output
    run = Run(run_dir)
    ident = next(iter(run.state.current.individuals))
    clip = run.clip_path(ident)
    assert clip.exists() and clip.name == clip_name(run.scene, run.genome(ident), RenderSettings(64, 48, 5, True, "egl"))
    genome = tmp_path / "g.json"
    genome.write_text(run.genome(ident).to_json())
    osmesa = tmp_path / "osmesa.mp4"
    subprocess.run([sys.executable, "-m", "gazeiga", "preview", "--scene", str(run.layout.scene_copy), "--genome",
                    str(genome), "-o", str(osmesa), "--size", "64x48", "--fps", "5", "--gl", "osmesa"], check=True,
                   capture_output=True)
    egl, ref = video.read_frames(clip).astype(int), video.read_frames(osmesa).astype(int)
    assert egl.shape == ref.shape
    assert 0 < np.abs(egl - ref).mean() < 8      # the same picture, antialiased differently: EGL's 4x MSAA


def test_a_clip_of_other_settings_is_rendered_again_not_a_dead_end(tmp_path):
    """A job line run with another --size leaves a clip that exists but is not the run's: `render` used
    to fail on its pair every time ("render both with the same settings") and never replace it."""
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 2, "--population", 2, "--no-render", *TINY)
    run = Run(run_dir)
    ident = next(iter(run.state.current.individuals))
    genome = tmp_path / "g.json"
    genome.write_text(run.genome(ident).to_json())
    invoke("render-clip", "--scene", run_dir / "scene.toml", "--genome", genome, "-o", run.clip_path(ident),
           "--size", "128x96", "--fps", "5")
    assert video.probe(run.clip_path(ident)).width == 128
    out = invoke("render", run_dir, "--workers", 1, "--silent").output
    assert "and 1 pair" in out
    assert (video.probe(run.clip_path(ident)).width, video.probe(run.clip_path(ident)).height) == (96, 72)
    pair = next((run_dir / "pairs").glob("*.mp4"))
    assert video.probe(pair).width == compose.pair_size(96, 72)[0]


def test_a_pair_is_composed_as_soon_as_its_clips_exist_while_the_others_render(tmp_path):
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 8, "--population", 4, "--no-render", *TINY)
    out = invoke("render", run_dir, "--workers", 1, "--silent").output
    assert re.search(r"rendered 4 clips and 2 pairs in \d+\.\d s", out)    # and says how long it took
    run = Run(run_dir)
    first = run.state.open_round.matches[1]
    pair = run.pair_path(0, first).stat().st_mtime_ns
    later = [run.clip_path(i).stat().st_mtime_ns for i in run.state.current.individuals if i not in (first.a, first.b)]
    assert max(run.clip_path(i).stat().st_mtime_ns for i in (first.a, first.b)) < pair < max(later)


def test_the_left_half_of_every_pair_is_match_a_and_the_right_half_match_b(tmp_path):
    """What a vote credits: A-1 credits match.a, so the pair a rater sees must show a's clip on the left.
    Each rendered pair is decoded and its halves compared with the two clips decoded."""
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 5, "--population", 4, "--workers", 1, "--silent", *TINY)
    run = Run(run_dir)
    w, h = 96, 72
    top, right = compose.header_height(h), w + compose.divider_width(w)
    matches = json.loads(invoke("status", run_dir, "--json").output)["matches"]
    assert len(matches) == 2
    for m in matches:
        pair = video.read_frames(run_dir / m["video"]).astype(float)
        a, b = (video.read_frames(run.clip_path(m[side])).astype(float) for side in ("a", "b"))
        assert np.abs(a - b).mean() > 0.05, "the test needs two clips that differ"
        left, right_half = pair[:, top:top + h, :w], pair[:, top:top + h, right:right + w]
        for half, own, other in ((left, a, b), (right_half, b, a)):
            near, far = np.abs(half - own).mean(), np.abs(half - other).mean()
            assert near < 0.7 * far, (m, near, far)   # swapped halves: near ~1.9x far (the close-up turns
            # with 0.6 of his head's turn, so the two clips' close-ups differ less than when it stood still)
