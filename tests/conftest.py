import dataclasses
from pathlib import Path

import pytest
from hypothesis import settings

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
