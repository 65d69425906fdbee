"""What a finished (or any) run hands back: its champion's genome, clip, BVH, curves and contact sheet,
every file named by the champion's generation and id, plus the run's history and a fitness plot."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import stat
from pathlib import Path

from gazeiga.anim.gaze import animate
from gazeiga.anim.genome import GENE_NAMES, gene_names
from gazeiga.errors import Need, RunError
from gazeiga.formats.curves_csv import write_curves
from gazeiga.formats.registry import result_formats
from gazeiga.fsio import (
    atomic_output,
    atomic_write_bytes,
    atomic_write_text,
    make_folder,
    partial_path,
    replace_folder,
    sweep_partials,
)
from gazeiga.render import compose, video
from gazeiga.review import rendering
from gazeiga.review.journal import locked

MANIFEST = "export.json"   # which champion the folder shows; marks the folder as an export

HISTORY_COLUMNS = ("generation", "id", "source", "parents", "target", "fitness", "champion", *GENE_NAMES)


def history_columns(n_shifts: int) -> tuple:
    """history.csv's header: HISTORY_COLUMNS, with each shift's genes numbered for a sequence."""
    return (*HISTORY_COLUMNS[:7], *gene_names(n_shifts))


def history_rows(run) -> list:
    """One row per individual per generation: provenance, target (the shifts' targets in order, space
    separated, for a sequence), fitness and physical genes."""
    rows = []
    for gen in run.state.generations:
        fitness = run.fitness(gen.number)
        champion = gen.champion
        for ident, ind in sorted(gen.individuals.items()):
            g = run.genome(ident)
            rows.append([gen.number, ident, "" if ind.source is None else ind.source,
                         " ".join(map(str, ind.parents or [])), " ".join(g.targets), fitness.get(ident, ""),
                         int(ident == champion), *(f"{v:.6g}" for v in g.reals)])
    return rows


def write_history(run, path: Path) -> Path:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(history_columns(run.space.n_shifts))
    writer.writerows(history_rows(run))
    atomic_write_text(path, out.getvalue())
    return path


def write_fitness_plot(run, path: Path) -> Path:
    """fitness.png (`gazeiga.review.fitness_plot.fitness_figure`): fitness per generation, and the
    model's estimate of its answer for an assisted run."""
    from gazeiga.review.fitness_plot import fitness_figure

    with atomic_output(path) as tmp:
        fitness_figure(run).savefig(tmp, format="png")
    return path


def champion_stem(generation: int, ident: int) -> str:
    """`best-gNNN-idI`: the start of the name of every export file of one champion."""
    return f"best-g{generation:03d}-id{ident}"


def export_run(run, out_dir: Path, *, render_missing: bool = True) -> dict:
    """Export the run's answer (the paper engine's champion of the latest fully rated generation, or the
    assisted model's best of every generation shown) to `out_dir`:
    best-gNNN-idI.json, .mp4, .bvh (and .glb for a character with a mesh), -curves.csv, -sheet.png, and history.csv, fitness.png, export.json.

    The folder always shows one champion: it is built whole under a temp name from the run's state read
    under the run lock, then swapped in (`gazeiga.fsio.replace_folder`), so an advance or another export
    running meanwhile can never mix two champions' files. A folder that is neither empty nor an export
    is never replaced. Returns {"generation", "id", "answer" (what it is, in words), "shifts" (its gaze
    shifts in order, in words), "n_shifts", "dir", "files", "notes" (what the BVH could not hold, e.g. the
    eyes of a skeleton without eye joints)}."""
    out_dir = Path(out_dir)
    target = _export_target(run, out_dir)
    sweep_partials(target.parent)  # the temp folder of a killed export beside it
    while True:
        best = run.best()
        if best is not None and render_missing and not run.clip_path(best[1]).exists():
            rendering.render_clips(run, [best[1]])  # outside the lock: a clip is a pure function of its name
        with locked(run.dir, write=False):
            run.reload()
            best = run.best()
            if best is None:
                need = Need("vote-and-advance", "vote and close the round first", str(run.dir))
                raise RunError(f"{run.dir}: no generation has been fully rated yet; ", need)
            if render_missing and not run.clip_path(best[1]).exists():
                continue  # a new champion came meanwhile: render its clip first
            tmp = partial_path(target)
            try:
                make_folder(tmp, out_dir)
                names = _write_folder(run, tmp, *best)
                replace_folder(tmp, target)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
        return {"generation": best[0], "id": best[1], "answer": run.answer_text(best[0]), "dir": out_dir,
                "shifts": run.genome(best[1]).describe(), "n_shifts": run.space.n_shifts,
                "files": [out_dir / n for n in names], "notes": _manifest(target).get("notes", [])}


def shows_the_answer(run, out_dir: Path) -> bool:
    """Whether `out_dir` is an export of this run's current answer (a killed final `advance` can leave a
    finished run without one)."""
    manifest, best = _manifest(out_dir), run.best()
    return (best is not None and manifest.get("run") == run.config.label
            and (manifest.get("generation"), manifest.get("id")) == best)


def _export_target(run, out_dir: Path) -> Path:
    """The folder to replace; RunError if it holds anything but an export (or is the run's own export/)."""
    try:
        st = os.stat(out_dir)
    except FileNotFoundError:
        return out_dir
    if not stat.S_ISDIR(st.st_mode):
        raise RunError(f"{out_dir}: not a folder; export into a new or empty folder")
    target = Path(os.path.realpath(out_dir))
    if target == Path(os.path.realpath(run.layout.export)) or not any(target.iterdir()):
        return target
    if not (target / MANIFEST).exists():
        raise RunError(f"{out_dir}: is not an export folder (it has no {MANIFEST}) and is not empty; export into a "
                       "new or empty folder: an export replaces the whole folder")
    other = _manifest(target).get("run")
    if other != run.config.label:
        raise RunError(f"{out_dir}: is the export of another run ({other!r}); export into a new or empty folder "
                       "(an export replaces the whole folder)")
    return target


def _manifest(folder: Path) -> dict:
    """An export folder's export.json, {} if it cannot be read."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _write_folder(run, folder: Path, generation: int, ident: int) -> list:
    """Every export file of champion `ident` of `generation` into `folder`; their names."""
    genome, stem = run.genome(ident), champion_stem(generation, ident)
    result = animate(run.scene, genome, run.settings.fps)
    write_history(run, folder / "history.csv")
    write_fitness_plot(run, folder / "fitness.png")
    atomic_write_text(folder / f"{stem}.json", genome.to_json() + "\n")
    notes = []
    for fmt in result_formats(run.scene):   # the BVH, and the character's own glTF when it has a mesh
        data, said = fmt.result(run.scene, genome, run.settings.fps)
        (atomic_write_text if isinstance(data, str) else atomic_write_bytes)(folder / f"{stem}{fmt.suffix}", data)
        notes += said
    write_curves(folder / f"{stem}-curves.csv", result)
    clip = run.clip_path(ident)
    if clip.exists():
        with atomic_output(folder / f"{stem}.mp4") as tmp:
            shutil.copyfile(clip, tmp)
        indices, frames = video.sample_frames(clip, 8)
        labels = [f"#{ident} t={result.times[i]:.1f}s" for i in indices]
        compose.contact_sheet(frames, folder / f"{stem}-sheet.png", labels=labels)
    names = sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))
    manifest = {"run": run.config.label, "generation": generation, "id": ident, "journal_events": run.state.n_events,
                "answer": f"individual {ident}, {run.answer_text(generation)}", "shifts": genome.describe(),
                "files": names, **({"notes": notes} if notes else {})}
    atomic_write_text(folder / MANIFEST, json.dumps(manifest, indent=1) + "\n")
    return sorted([*names, MANIFEST])
