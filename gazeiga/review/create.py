"""`gazeiga new`: make a run directory with generation 0 and round 1 open (no rendering).

The run is built in a hidden sibling folder and renamed into place, so a killed `new` leaves no
half-made run. Its settings (seed, quorum, render settings, GA constants) go into the journal's first
event, the source of truth; `run.toml` is a read-only snapshot for people.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from gazeiga.anim.genome import MAX_SHIFTS
from gazeiga.anim.placed import place
from gazeiga.errors import FileError, Need, Option, RunError
from gazeiga.formats.registry import input_format
from gazeiga.formats.scene_toml import load_scene
from gazeiga.fsio import (
    atomic_write_bytes,
    atomic_write_text,
    make_folder,
    os_error_message,
    partial_path,
    read_input,
    sweep_partials,
)
from gazeiga.ga import evolution, sequences
from gazeiga.ga.config import IGAConfig
from gazeiga.ga.quorum import MAX_VOTES, Quorum
from gazeiga.ga.space import GenomeSpace
from gazeiga.render.settings import RenderSettings
from gazeiga.review import events
from gazeiga.review.advance import write_derived
from gazeiga.review.events import RunConfig
from gazeiga.review.journal import append_event
from gazeiga.review.layout import RunLayout
from gazeiga.review.run import Run
from gazeiga.values import is_whole

RUN_TOML_HEADER = ("# gazeiga run settings: a read-only snapshot for people. The run reads its settings from\n"
                   "# journal.jsonl (the first event), never from this file: editing it changes nothing.\n")

SHIFTS = Option("shifts")


@dataclass(frozen=True)
class RunOptions:
    """How `gazeiga new` sets up a run."""

    seed: int = 0
    quorum: int | str = 1    # votes a match, or "auto" (at most `max_votes`, default 3)
    max_votes: int | None = None
    engine: str = "paper"
    shifts: int = 1          # gaze shifts a clip holds (1: the paper's chromosome)
    render: RenderSettings = field(default_factory=RenderSettings)
    ga: IGAConfig = field(default_factory=IGAConfig)


def run_toml(config: RunConfig) -> str:
    """`run.toml`: the config as TOML (scalars first, then one table per group)."""
    config = config.encode()
    value = lambda v: json.dumps(v) if isinstance(v, str) else str(v).lower() if isinstance(v, bool) else repr(v)  # noqa: E731
    lines = [RUN_TOML_HEADER] + [f"{k} = {value(v)}\n" for k, v in config.items() if not isinstance(v, dict)]
    for table, values in ((k, v) for k, v in config.items() if isinstance(v, dict)):
        lines += [f"\n[{table}]\n"] + [f"{k} = {value(v)}\n" for k, v in values.items()]
    return "".join(lines)


def create_run(run_dir: str | Path, scene_path: str | Path, options: RunOptions, seed_genomes: tuple = ()) -> Run:
    """Make the run directory with generation 0 and round 1 open (no rendering). On any failure nothing
    is left behind (the run is built in a hidden sibling folder and renamed into place)."""
    run_dir = Path(run_dir)
    target = _run_path(run_dir)
    scene = place(load_scene(scene_path))
    _check_options(options, seed_genomes)
    policy = quorum_policy(options)
    _check_sequences(scene_path, scene, options.shifts)
    if (why := scene.too_short(options.render.fps)) is not None:
        raise RunError(f"{scene_path}: ", *why)
    for key, name, _, _ in _character_files(scene):
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise RunError(f"{scene_path}: {key} = {name!r}: a run keeps a copy of the file beside its scene, so "
                           f"it must be in the scene's folder or below it (e.g. motions/walk.bvh)")
    rule = None if not policy.auto else {"max_votes": policy.max_votes, "boundary": policy.boundary,
                                         "exponent": policy.exponent}
    config = RunConfig(target.name, secrets.token_hex(4), str(scene_path), scene.digest, options.seed, policy.encode(),
                       options.engine, options.render, options.ga, options.shifts, rule)
    make_folder(target.parent, run_dir)
    sweep_partials(target.parent)  # what killed `new`s left
    tmp = partial_path(target)
    try:
        tmp.mkdir()
        _build(tmp, read_input(scene_path, "scene"), config, scene, seed_genomes)
        if target.exists():
            target.rmdir()
        tmp.rename(target)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise FileError(os_error_message(run_dir, e)) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    run = Run(run_dir)
    write_derived(run)
    return run


def _run_path(run_dir: Path) -> Path:
    """The absolute path the run will have; RunError if it cannot be a new run's folder."""
    target = run_dir.resolve()
    here = Path.cwd().resolve()
    if not target.name or target == here or target in here.parents:
        need = Need("new-folder", "e.g. renders/trial")
        raise RunError(f"{run_dir}: is {'the current folder' if target == here else 'above the current folder'}; "
                       "name a new folder for the run, ", need)
    if target.exists() and not target.is_dir():
        raise RunError(f"{run_dir}: already exists and is not a folder; choose a new run directory")
    if target.exists() and any(target.iterdir()):
        raise RunError(f"{run_dir}: already exists and is not empty; choose a new run directory")
    return target


def _check_options(options: RunOptions, seed_genomes: tuple) -> None:
    seed = options.seed
    if not is_whole(seed, minimum=0) or seed >= 2**63:
        raise RunError(f"seed {seed!r}: must be a whole number in 0..2**63-1")
    try:
        options.ga.validate()
    except ValueError as e:
        raise RunError(f"invalid run settings: {e}") from None
    quorum_policy(options)
    if options.engine not in evolution.ENGINES:
        raise RunError(f"unknown engine {options.engine!r}; choose one of {', '.join(evolution.ENGINES)}")
    if len(seed_genomes) > options.ga.population:
        raise RunError(f"{len(seed_genomes)} seed genomes but the population is {options.ga.population}")
    if not is_whole(options.shifts, minimum=1) or options.shifts > MAX_SHIFTS:
        raise RunError(SHIFTS, f" {options.shifts!r}: a clip holds 1 to {MAX_SHIFTS} gaze shifts")
    for k, genome in enumerate(seed_genomes):
        if genome.n_shifts != options.shifts:
            raise RunError(f"seed genome {k + 1} has {genome.n_shifts} gaze shift(s) but the run has ", SHIFTS,
                           f" {options.shifts}; give ", SHIFTS, f" {genome.n_shifts} or a genome of {options.shifts}")


def quorum_policy(options: RunOptions, option: str = "quorum") -> Quorum:
    """The run's quorum from `options.quorum` (a number, or "auto") and `options.max_votes` (auto's cap);
    RunError says what to give instead (`option`: the name of the setting that gave the quorum)."""
    quorum, cap = Option(option), Option("max-votes")
    try:
        policy = Quorum.parse(options.quorum)
    except ValueError:
        raise RunError(quorum, f" {options.quorum}: give a whole number of votes a match (1 or more), or auto "
                       "(another vote only where the answers so far are narrow or split)") from None
    if options.max_votes is None:
        return policy
    if not policy.auto:
        raise RunError(cap, f" {options.max_votes}: a cap applies to ", quorum, " auto only; with ", quorum,
                       f" {policy.votes} every match takes {policy.votes} votes (leave out ", cap, ")")
    if not is_whole(options.max_votes, minimum=1):
        raise RunError(cap, f" {options.max_votes}: an auto quorum closes a match after 1 to ", cap,
                       f" votes, so the cap must be 1 or more (default {MAX_VOTES})")
    return Quorum.parse(options.quorum, options.max_votes)


def _check_sequences(scene_path, scene, shifts: int) -> None:
    """A sequence needs a second target to look at next, unless the scene lets a shift repeat one."""
    if len(sequences.combinations(len(scene.targets), shifts, scene.repeat_targets)) == 0:
        raise RunError(f"{scene_path}: ", SHIFTS, f" {shifts} needs two targets to look at one after the other, and "
                       f"the scene has one ({scene.target_names[0]}); add a target, or set repeat_targets = true")


def _character_files(scene) -> list:
    """[(scene key, file name as the scene gives it, where it was read, kind)] of the character's motion and
    mesh files, and of the set's."""
    own = [("set.file", scene.set.file_name, scene.set.path, "set")] if scene.set is not None else []
    return list(scene.character.files()) + own


def _build(folder: Path, scene_bytes: bytes, config: RunConfig, scene, seed_genomes: tuple) -> None:
    """Fill `folder` with a new run: scene copy, run.toml, and the journal up to round 1 opened."""
    layout = RunLayout(folder)
    atomic_write_bytes(layout.scene_copy, scene_bytes)
    for _, name, path, kind in _character_files(scene):   # beside the scene copy, where its key finds them
        reader = input_format(path, kind)
        for source in reader.companions(path):
            copy = folder / Path(name).parent / Path(source).relative_to(Path(path).parent)
            copy.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(copy, read_input(source, kind, max_bytes=reader.max_bytes))
    atomic_write_text(layout.run_toml, run_toml(config))
    os.chmod(layout.run_toml, 0o444)
    layout.journal.touch()
    append_event(folder, events.CREATED, events.encode_created(config), 1)
    members = evolution.generation_zero(GenomeSpace.from_scene(scene, shifts=config.shifts), config.iga.population,
                                        config.seed, seed_genomes)
    append_event(folder, events.GENERATION, events.encode_generation(0, members), 2)
    first = evolution.first_matches(config.seed, 0, members)
    append_event(folder, events.ROUND_OPENED, events.encode_round_opened(0, 1, first), 3)
