"""Render processes that are killed leave nothing behind, and two renders of one run share the work."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import CROSSING, invoke

pytestmark = pytest.mark.gl
HARNESS = Path(__file__).with_name("orphan_harness.py")
TINY = ("--size", "96x72", "--fps", "10")


def test_kill_9_of_render_mid_clip_leaves_no_process_alive_5_s_later(tmp_path):
    """The harness is a subreaper: whatever the killed render leaves (pool workers, multiprocessing's
    resource_tracker, ffmpeg encoders) becomes its child, so nothing can escape the count."""
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 2, "--no-render", *TINY)
    done = subprocess.run([sys.executable, str(HARNESS), str(run_dir), "5"], capture_output=True, text=True,
                          timeout=180)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == []


def _render(run_dir):
    return subprocess.Popen([sys.executable, "-m", "gazeiga", "render", str(run_dir), "--workers", "1", "--silent"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_two_renders_at_once_render_each_clip_and_pair_once(tmp_path):
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 2, "--population", 4, "--no-render", "--size", "64x48",
           "--fps", "5")
    first, second = _render(run_dir), _render(run_dir)
    outputs = [p.communicate(timeout=300)[0] for p in (first, second)]
    assert first.returncode == second.returncode == 0, outputs
    counts = [re.search(r"rendered (\d+) clips? and (\d+) pairs?", out) for out in outputs]
    clips = sum(int(m.group(1)) for m in counts if m)
    pairs = sum(int(m.group(2)) for m in counts if m)
    assert (clips, pairs) == (4, 2), outputs
    assert "nothing to render" in invoke("render", run_dir, "--silent").output
