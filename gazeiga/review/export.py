"""What a finished (or any) run hands back: best genome, its clip, BVH and curves, history, a plot."""

from __future__ import annotations

import csv
import io
import shutil
from pathlib import Path

from gazeiga.anim.gaze import animate
from gazeiga.anim.genome import GENE_NAMES
from gazeiga.errors import RunError
from gazeiga.formats.bvh import motion_to_bvh
from gazeiga.formats.curves_csv import write_curves
from gazeiga.fsio import atomic_output, atomic_write_text
from gazeiga.render import compose, video
from gazeiga.review import rendering

HISTORY_COLUMNS = ("generation", "id", "source", "parents", "target", "fitness", "champion", *GENE_NAMES)


def history_rows(run) -> list:
    """One row per individual per generation: provenance, target, fitness and physical genes."""
    rows = []
    for gen in run.state.generations:
        fitness = run.fitness(gen.number)
        champion = gen.champion
        for ident, ind in sorted(gen.individuals.items()):
            g = run.genome(ident)
            rows.append([gen.number, ident, "" if ind.source is None else ind.source,
                         " ".join(map(str, ind.parents or [])), g.target, fitness.get(ident, ""),
                         int(ident == champion), *(f"{v:.6g}" for v in g.reals)])
    return rows


def write_history(run, path: Path) -> Path:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(HISTORY_COLUMNS)
    writer.writerows(history_rows(run))
    atomic_write_text(path, out.getvalue())
    return path


def write_fitness_plot(run, path: Path) -> Path:
    """Fitness of every individual per generation (dots), with the mean and the best (lines)."""
    from matplotlib.figure import Figure  # no pyplot: the caller's matplotlib backend stays as it is

    rated = [(gen.number, run.fitness(gen.number)) for gen in run.state.generations if gen.complete]
    fig = Figure(figsize=(6.4, 3.6), dpi=100)
    ax = fig.subplots()
    for g, fit in rated:
        ax.scatter([g] * len(fit), list(fit.values()), s=14, color="0.55", zorder=2)
    if rated:
        xs = [g for g, _ in rated]
        ax.plot(xs, [sum(f.values()) / len(f) for _, f in rated], "-o", color="tab:blue", label="mean")
        ax.plot(xs, [max(f.values()) for _, f in rated], "-o", color="tab:orange", label="champion")
        ax.legend(loc="lower right")
    ax.set(xlabel="generation", ylabel="tournament fitness (eq. 2-3)",
           title=f"{run.config['run']}: fitness per generation")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    return path


def export_run(run, out_dir: Path, *, render_missing: bool = True) -> list:
    """Write best.json, best.mp4, best.bvh, best-curves.csv, best-sheet.png, history.csv, fitness.png."""
    best = run.best()
    if best is None:
        raise RunError(f"{run.dir}: no generation has been fully rated yet; vote and `gazeiga advance` first")
    out_dir = Path(out_dir)
    _, ident = best
    genome = run.genome(ident)
    result = animate(run.scene, genome, run.settings.fps)
    written = [write_history(run, out_dir / "history.csv"), write_fitness_plot(run, out_dir / "fitness.png")]
    atomic_write_text(out_dir / "best.json", genome.to_json() + "\n")
    atomic_write_text(out_dir / "best.bvh", motion_to_bvh(result.motion, run.settings.fps))
    written += [out_dir / "best.json", out_dir / "best.bvh", write_curves(out_dir / "best-curves.csv", result)]
    clip = run.clip_path(ident)
    if not clip.exists() and render_missing:
        rendering.render_clips(run, [ident])
    if clip.exists():
        with atomic_output(out_dir / "best.mp4") as tmp:
            shutil.copyfile(clip, tmp)
        indices, frames = video.sample_frames(clip, 8)
        labels = [f"t={result.times[i]:.1f}s" for i in indices]
        written += [out_dir / "best.mp4", compose.contact_sheet(frames, out_dir / "best-sheet.png", labels=labels)]
    return written
