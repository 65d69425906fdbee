import csv
import dataclasses
import errno
import io
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import settings

from gazeiga.anim.placed import place
from gazeiga.cli import cli
from gazeiga.formats.genome_json import load_genome
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace
from gazeiga.review.run import Run

# Property tests draw their examples from a fixed seed: a failure replays, CI never flakes on luck.
settings.register_profile("gazeiga", derandomize=True, print_blob=True)
settings.load_profile("gazeiga")

ROOT = Path(__file__).resolve().parent.parent
CROSSING = ROOT / "scenes" / "crossing.toml"
DEMO_GENOME = ROOT / "scenes" / "demo-genome.json"
TINY = ("--size", "96x72", "--fps", "5")  # render settings that keep real renders fast


@pytest.fixture(scope="session")
def scene():
    return place(load_scene(CROSSING))


@pytest.fixture(scope="session")
def space(scene):
    return GenomeSpace.from_scene(scene)


@pytest.fixture(scope="session")
def demo_genome(space):
    return load_genome(DEMO_GENOME, space)


def with_genes(genome, shift=0, **changes):
    """A copy of `genome` with some fields replaced: blend/threshold/max (as dicts by joint group), and
    target/offset/times of shift `shift` (the first by default)."""
    groups = ("eye", "head", "chest")
    for key in ("blend", "threshold", "max"):
        if isinstance(changes.get(key), dict):
            base = dict(zip(groups, getattr(genome, key)))
            base.update(changes[key])
            changes[key] = tuple(base[g] for g in groups)
    where = {k: changes.pop(k) for k in ("target", "offset", "t_start", "t_in", "t_out", "t_end") if k in changes}
    shifts = list(genome.shifts)
    shifts[shift] = dataclasses.replace(shifts[shift], **where)
    return dataclasses.replace(genome, shifts=tuple(shifts), **changes)


# ------------------------------------------------------------------ the CLI, as a user drives it

def invoke(*args, input=None, ok=True):
    result = CliRunner().invoke(cli, [str(a) for a in args], input=input, catch_exceptions=False)
    if ok:
        assert result.exit_code == 0, result.output
    return result


def new_run(tmp_path, *extra, name="run"):
    run_dir = tmp_path / name
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 11, "--no-render", *extra)
    return run_dir


@pytest.fixture(scope="session")
def rendered_round(tmp_path_factory):
    """A tiny run (seed 11, 96x72 at 5 fps) with round 1 rendered for real, made once per session.
    Tests copy it (`copy_run`) before changing it."""
    run_dir = tmp_path_factory.mktemp("rendered") / "run"
    invoke("new", run_dir, "--scene", CROSSING, "--seed", 11, "--workers", 2, "--silent", *TINY)
    return run_dir


def copy_run(run_dir, dest):
    """A copy of a run directory (a run's files are all relative to it)."""
    return Path(shutil.copytree(run_dir, dest, symlinks=True))


def fill_ballot(run_dir, rater, choose, path):
    """A scripted rater: fills a fresh ballot with choose(a, b) -> vote."""
    text = invoke("ballot", run_dir, "--rater", rater).output
    rows = list(csv.reader(io.StringIO(text)))
    for row in rows[1:]:
        row[8] = choose(int(row[4]), int(row[5]))
    with open(path, "w", newline="", encoding="utf-8") as f:
        csv.writer(f).writerows(rows)
    return path


def prefers_higher_id(a, b):
    return "A-1" if a > b else "B-2"


def prefers_lower_id(a, b):
    return "A-2" if a < b else "B-1"


def play_to_the_end(run_dir, tmp_path, choose=prefers_higher_id) -> str:
    """One scripted rater votes every round (`choose`) and `advance --no-render` closes it, until the
    run is finished; the last advance's output."""
    out = ""
    while not Run(run_dir).state.finished:
        invoke("ingest", run_dir, fill_ballot(run_dir, "ann", choose, tmp_path / "v.csv"))
        out = invoke("advance", run_dir, "--no-render").output
    return out


# ------------------------------------------------------------------ a real Chromium for pages

CHROMIUM = Path("/usr/bin/chromium")
# Debian's chromium, run as root on a machine with no network: no sandbox, no GPU, nothing phoning home.
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.fail(f"{CHROMIUM} is missing: `make test` installs Debian's chromium (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS)  # a fresh profile each launch
        yield browser
        browser.close()


@pytest.fixture
def open_page(browser):
    """open_page(url, viewport) -> a page in a fresh browser context (its own localStorage); script
    errors and dialogs (an injected alert) are collected in page.problems."""
    contexts = []

    def open_(url, viewport=(1280, 720)):
        context = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]}, accept_downloads=True)
        contexts.append(context)
        page = context.new_page()
        page.problems = []
        page.on("pageerror", lambda e: page.problems.append(f"script error: {e}"))
        page.on("dialog", lambda d: (page.problems.append(f"dialog: {d.message}"), d.dismiss()))
        page.goto(url)
        return page

    yield open_
    for context in contexts:
        context.close()


# ------------------------------------------------------------------ synthetic video frames

def synth(n: int, w: int, h: int, phase: int = 0) -> np.ndarray:
    """(n, h, w, 3) uint8: smooth gradients, a slowly changing blue, a moving red square."""
    yy, xx = np.mgrid[0:h, 0:w]
    out = np.empty((n, h, w, 3), np.uint8)
    for i in range(n):
        out[i] = np.stack([xx * 200 // w + 20, yy * 200 // h + 20,
                           np.full_like(xx, (60 + 10 * i + phase) % 200)], -1)
        s = max(4, h // 6)
        x = (3 * i + phase) % (w - s)
        out[i, h // 3:h // 3 + s, x:x + s] = (230, 60, 40)
    return out


def mad(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute difference of two uint8 images or stacks."""
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


def files_in(folder: Path) -> list[Path]:
    return sorted(folder.iterdir())  # includes dot files (the .partial- temp names)


# ------------------------------------------------------------------ a small disk of our own

@pytest.fixture
def small_disk(tmp_path):
    """A 2 MB tmpfs mounted for this test only (needs root; skipped otherwise), unmounted afterwards.
    For disk-full and read-only tests that must never touch a real disk."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs for a disk-full test needs root")
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True, text=True)
    if done.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=True)


def fill_disk(mount):
    """Fill the disk at `mount` to the last byte with one file; returns it (delete it to free the disk)."""
    filler = mount / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        for size in (1 << 16, 4096, 1):
            try:
                while True:
                    os.write(fd, b"\0" * size)
            except OSError as e:
                assert e.errno == errno.ENOSPC
    finally:
        os.close(fd)
    return filler


def remount_read_only(mount):
    subprocess.run(["mount", "-o", "remount,ro", str(mount)], check=True)
