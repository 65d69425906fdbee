"""`gazeiga new`: make a run directory with generation 0 and round 1 open (no rendering).

The run is built in a hidden sibling folder and renamed into place, so a killed `new` leaves no
half-made run. Its settings (seed, quorum, render settings, GA constants) go into the journal's first
event, the source of truth; `run.toml` is a read-only snapshot for people.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

from gazeiga.errors import RunError
from gazeiga.formats.scene_toml import load_scene
from gazeiga.fsio import atomic_write_text, partial_path
from gazeiga.ga import evolution
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.space import GenomeSpace
from gazeiga.render.settings import RenderSettings
from gazeiga.review.journal import append_event
from gazeiga.review.layout import RunLayout
from gazeiga.review.run import Run, round_event

RUN_TOML_HEADER = ("# gazeiga run settings: a read-only snapshot for people. The run reads its settings from\n"
                   "# journal.jsonl (the first event), never from this file: editing it changes nothing.\n")


@dataclass(frozen=True)
class RunOptions:
    """How `gazeiga new` sets up a run."""

    seed: int = 0
    quorum: int = 1
    render: RenderSettings = field(default_factory=RenderSettings)
    ga: IGAConfig = field(default_factory=IGAConfig)


def run_config(name: str, scene_source: str, scene_digest: str, options: RunOptions) -> dict:
    """The `created` event's config: everything the run will ever need to know about its settings."""
    return {"run": name, "scene_source": scene_source, "scene_digest": scene_digest, "seed": options.seed,
            "quorum": options.quorum, "render": options.render.to_dict(), "iga": asdict(options.ga)}


def run_toml(config: dict) -> str:
    """`run.toml`: the config as TOML (scalars first, then one table per group)."""
    value = lambda v: json.dumps(v) if isinstance(v, str) else str(v).lower() if isinstance(v, bool) else repr(v)  # noqa: E731
    lines = [RUN_TOML_HEADER] + [f"{k} = {value(v)}\n" for k, v in config.items() if not isinstance(v, dict)]
    for table, values in ((k, v) for k, v in config.items() if isinstance(v, dict)):
        lines += [f"\n[{table}]\n"] + [f"{k} = {value(v)}\n" for k, v in values.items()]
    return "".join(lines)


def create_run(run_dir: str | Path, scene_path: str | Path, options: RunOptions, seed_genomes: tuple = ()) -> Run:
    """Make the run directory with generation 0 and round 1 open (no rendering)."""
    run_dir = Path(run_dir)
    if run_dir.exists() and any(run_dir.iterdir()):
        raise RunError(f"{run_dir}: already exists and is not empty; choose a new run directory")
    scene = load_scene(scene_path)
    try:
        options.ga.validate()
    except ValueError as e:
        raise RunError(f"invalid run settings: {e}") from None
    if options.quorum < 1:
        raise RunError("--quorum must be at least 1")
    population = options.ga.population
    if len(seed_genomes) > population:
        raise RunError(f"{len(seed_genomes)} seed genomes but the population is {population}")
    config = run_config(run_dir.name, str(scene_path), scene.digest, options)
    tmp = partial_path(run_dir)
    tmp.mkdir(parents=True)
    layout = RunLayout(tmp)
    shutil.copyfile(scene_path, layout.scene_copy)
    atomic_write_text(layout.run_toml, run_toml(config))
    os.chmod(layout.run_toml, 0o444)
    layout.journal.touch()
    append_event(tmp, "created", {"config": config}, 1)
    members = evolution.generation_zero(GenomeSpace.from_scene(scene), population, options.seed, seed_genomes)
    append_event(tmp, "generation", {"generation": 0, "individuals": [m.to_json() for m in members]}, 2)
    first = evolution.first_matches(options.seed, 0, members)
    append_event(tmp, "round_opened", round_event(0, 1, first), 3)
    if run_dir.exists():
        run_dir.rmdir()
    tmp.rename(run_dir)
    run = Run(run_dir)
    run.write_derived()
    return run
