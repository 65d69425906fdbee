import csv
import dataclasses
import io
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import settings

from gazeiga.cli import cli
from gazeiga.formats.genome_json import load_genome
from gazeiga.formats.scene_toml import load_scene
from gazeiga.ga.space import GenomeSpace

# Property tests draw their examples from a fixed seed: a failure replays, CI never flakes on luck.
settings.register_profile("gazeiga", derandomize=True, print_blob=True)
settings.load_profile("gazeiga")

ROOT = Path(__file__).resolve().parent.parent
CROSSING = ROOT / "scenes" / "crossing.toml"
DEMO_GENOME = ROOT / "scenes" / "demo-genome.json"


@pytest.fixture(scope="session")
def scene():
    return load_scene(CROSSING)


@pytest.fixture(scope="session")
def space(scene):
    return GenomeSpace.from_scene(scene)


@pytest.fixture(scope="session")
def demo_genome(space):
    return load_genome(DEMO_GENOME, space)


def with_genes(genome, **changes):
    """A copy of `genome` with some fields replaced (blend/threshold/max as dicts by joint group)."""
    groups = ("eye", "head", "chest")
    for key in ("blend", "threshold", "max"):
        if isinstance(changes.get(key), dict):
            base = dict(zip(groups, getattr(genome, key)))
            base.update(changes[key])
            changes[key] = tuple(base[g] for g in groups)
    return dataclasses.replace(genome, **changes)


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
