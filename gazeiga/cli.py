"""The `gazeiga` command: parse options, call the library, print. Domain errors become one line + exit 1."""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import click

from gazeiga.errors import GazeigaError


def user_errors(fn):
    """Turn every GazeigaError into click's one-line 'Error: ...' with exit status 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except GazeigaError as e:
            raise click.ClickException(str(e)) from None

    return wrapper


def parse_size(ctx, param, value: str):
    try:
        w, h = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"{value!r} is not WIDTHxHEIGHT, e.g. 480x360") from None
    return w, h


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="gazeiga")
def cli():
    """gazeiga: tune character gaze behaviour by comparing clips side by side (an interactive GA).

    \b
    Quick start:
      gazeiga preview --scene scenes/crossing.toml --genome scenes/demo-genome.json -o renders/demo.mp4
    """


def scene_genome_options(fn):
    fn = click.option("--genome", "genome_path", required=True, type=click.Path(dir_okay=False),
                      help="Genome JSON (DESIGN section 4).")(fn)
    fn = click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False),
                      help="Scene TOML, e.g. scenes/crossing.toml.")(fn)
    return fn


def render_options(fn):
    fn = click.option("--gl", type=click.Choice(["osmesa", "egl"]), default="osmesa", show_default=True,
                      help="OpenGL backend for headless rendering.")(fn)
    fn = click.option("--no-inset", is_flag=True, help="Leave out the face close-up inset.")(fn)
    fn = click.option("--fps", type=click.IntRange(1, 120), default=30, show_default=True)(fn)
    fn = click.option("--size", default="480x360", show_default=True, callback=parse_size,
                      help="Clip size WIDTHxHEIGHT (even numbers).")(fn)
    return fn


def _clip(scene_path, genome_path, out, curves, size, fps, no_inset, gl):
    from gazeiga import api

    if out is None and curves is None:
        raise click.UsageError("nothing to do: give -o OUT.mp4, --curves CURVES.csv, or both")
    written = api.preview(scene_path, genome_path, out=out, curves=curves, size=size, fps=fps,
                          inset=not no_inset, gl=gl)
    for path in written:
        click.echo(f"wrote {path}")


@cli.command()
@scene_genome_options
@click.option("-o", "--out", type=click.Path(dir_okay=False), help="MP4 to write.")
@click.option("--curves", type=click.Path(dir_okay=False), help="Per-frame gaze curves CSV (no GL needed).")
@render_options
@user_errors
def preview(scene_path, genome_path, out, curves, size, fps, no_inset, gl):
    """Render one hand-set genome (the paper's HAND condition).

    \b
    Example:
      gazeiga preview --scene scenes/crossing.toml --genome scenes/demo-genome.json \\
          -o renders/demo.mp4 --curves renders/demo.csv
    """
    _clip(scene_path, genome_path, out, curves, size, fps, no_inset, gl)


@cli.command("render-clip")
@scene_genome_options
@click.option("-o", "--out", required=True, type=click.Path(dir_okay=False), help="MP4 to write (atomically).")
@click.option("--curves", type=click.Path(dir_okay=False), help="Also write the per-frame gaze curves CSV.")
@render_options
@user_errors
def render_clip(scene_path, genome_path, out, curves, size, fps, no_inset, gl):
    """Render one clip: a single render-farm job (the file appears only when complete).

    \b
    Example:
      gazeiga render-clip --scene scenes/crossing.toml --genome g.json -o clips/abc.mp4
    """
    _clip(scene_path, genome_path, out, curves, size, fps, no_inset, gl)


# ---------------------------------------------------------------------------------------------
# The review pipeline


class _Progress:
    """A click progress bar created on the first report (the total is known only then)."""

    def __init__(self, label: str, silent: bool):
        self.label, self.silent, self.bar, self.done = label, silent, None, 0

    def __call__(self, done: int, total: int) -> None:
        if self.silent or total == 0:
            return
        if self.bar is None:
            self.bar = click.progressbar(length=total, label=self.label, file=sys.stderr)
            self.bar.__enter__()
        self.bar.update(done - self.done)
        self.done = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


def farm_options(fn):
    fn = click.option("--silent", is_flag=True, help="No progress bar.")(fn)
    fn = click.option("--dask", envvar="GAZEIGA_DASK", metavar="tcp://HOST:8786",
                      help="Send render jobs to a Dask scheduler (env GAZEIGA_DASK).")(fn)
    fn = click.option("--workers", type=click.IntRange(1, 256), help="Local render processes [default: CPU count].")(fn)
    return fn


def run_argument(fn):
    return click.argument("run_dir", metavar="RUN", type=click.Path(file_okay=False))(fn)


def _open_run(run_dir):
    from gazeiga.pipeline import Run

    run = Run(run_dir)
    for warning in run.warnings:
        click.echo(f"warning: {warning}", err=True)
    return run


def _render(run, workers, dask, silent) -> None:
    progress = _Progress("rendering clips", silent)
    try:
        done = run.render(workers=workers, dask=dask, progress=progress)
    finally:
        progress.close()
    click.echo(f"rendered {done['clips']} clip(s) and {done['pairs']} pair(s)")


def _next_steps(run) -> None:
    rnd = run.state.open_round
    if rnd is None:
        click.echo(f"done: see {run.dir / 'export'}" if run.state.finished else f"next: gazeiga advance {run.dir}")
        return
    click.echo(f"open: generation {rnd.generation} round {rnd.number}, {len(rnd.matches)} match(es); next:\n"
               f"  gazeiga vote {run.dir} --rater NAME        # rate in this terminal, or\n"
               f"  gazeiga ballot {run.dir} -o votes.csv      # hand a CSV to raters, then\n"
               f"  gazeiga ingest {run.dir} votes.csv\n"
               f"  gazeiga advance {run.dir}")


@cli.command()
@run_argument
@click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False), help="Scene TOML.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of every random draw of the run.")
@click.option("--population", type=int, default=8, show_default=True, help="Individuals per generation (power of two).")
@click.option("--generations", type=click.IntRange(1, 100), default=10, show_default=True)
@click.option("--quorum", type=click.IntRange(1, 1000), default=1, show_default=True, help="Votes that close a match.")
@click.option("--size", default="480x360", show_default=True, callback=parse_size, help="Clip size WIDTHxHEIGHT.")
@click.option("--fps", type=click.IntRange(1, 120), default=30, show_default=True)
@click.option("--no-inset", is_flag=True, help="Leave out the face close-up inset.")
@click.option("--seed-genome", "seed_genomes", multiple=True, type=click.Path(dir_okay=False),
              help="A hand-made genome JSON for generation 0 (repeatable).")
@click.option("--no-render", is_flag=True, help="Only create the run; render later with `gazeiga render`.")
@farm_options
@user_errors
def new(run_dir, scene_path, seed, population, generations, quorum, size, fps, no_inset, seed_genomes, no_render,
        workers, dask, silent):
    """Create a run: generation 0 (equal shares of each target) with round 1 open.

    \b
    Example:
      gazeiga new renders/demo --scene scenes/crossing.toml --seed 7
    """
    from gazeiga.genome import GenomeSpace, load_genome
    from gazeiga.iga import IGAConfig
    from gazeiga.pipeline import Run, RunOptions
    from gazeiga.scene import load_scene

    space = GenomeSpace.from_scene(load_scene(scene_path))
    genomes = tuple(load_genome(g, space) for g in seed_genomes)
    options = RunOptions(seed=seed, quorum=quorum, width=size[0], height=size[1], fps=fps, inset=not no_inset,
                         engine=IGAConfig(population=population, generations=generations))
    run = Run.create(run_dir, scene_path, options, genomes)
    click.echo(f"created {run.dir}: {population} individuals, seed {seed}")
    if not no_render:
        _render(run, workers, dask, silent)
    _next_steps(run)


@cli.command()
@run_argument
@farm_options
@user_errors
def render(run_dir, workers, dask, silent):
    """Render the open round's missing clips and pairs (idempotent: safe to re-run, safe to kill).

    \b
    Example:
      gazeiga render renders/demo --workers 2
    """
    run = _open_run(run_dir)
    _render(run, workers, dask, silent)


@cli.command()
@run_argument
@user_errors
def jobs(run_dir):
    """Print one `gazeiga render-clip ...` line per missing clip, for any farm manager.

    \b
    Example (then `gazeiga render RUN` composes the pairs):
      gazeiga jobs renders/demo | parallel -j 8
    """
    for line in _open_run(run_dir).pending_commands():
        click.echo(line)


@cli.command()
@run_argument
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@user_errors
def status(run_dir, as_json):
    """Generation, round, matches, votes vs quorum, and the best individual so far."""
    import json

    info = _open_run(run_dir).status()
    if as_json:
        click.echo(json.dumps(info, indent=1))
        return
    click.echo(f"{info['run']}: {info['summary']} (generation {info['generation'] + 1} of {info['generations']})")
    for m in info["matches"]:
        ready = "ready" if m["video_ready"] else "not rendered"
        click.echo(f"  match {m['match']}: A={m['a']} B={m['b']}  {m['votes']}/{info['quorum']} votes  "
                   f"{m['video']} ({ready})")
    for ind in info["individuals"]:
        fit = "" if ind["fitness"] is None else f"  fitness {ind['fitness']}"
        click.echo(f"  individual {ind['id']}: looks at {ind['target']}{fit}")
    if info["best_so_far"]:
        b = info["best_so_far"]
        click.echo(f"  best so far: individual {b['id']} (champion of generation {b['generation']})")


@cli.command("ballot")
@run_argument
@click.option("-o", "--out", type=click.Path(dir_okay=False), help="CSV to write [default: standard output].")
@click.option("--rater", default="", help="Prefill the rater column.")
@user_errors
def ballot_command(run_dir, out, rater):
    """Write the open round as a ballot CSV with an empty vote column.

    \b
    Raters fill `vote` with A-1 (A clearly better), A-2, B-2 or B-1 (B clearly better).
    Example:
      gazeiga ballot renders/demo -o ann.csv --rater ann
    """
    from gazeiga import ballot

    open_round = _open_run(run_dir).open_round()
    if out:
        ballot.write_ballot(out, open_round, rater)
        click.echo(f"wrote {out}: {len(open_round.matches)} match(es)")
    else:
        click.echo(ballot.ballot_text(open_round, rater), nl=False)


@cli.command()
@run_argument
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--replace", is_flag=True, help="Let a rater's new answer replace an earlier different one.")
@click.option("--rater", default=None, help="Rater for rows whose rater column is empty.")
@user_errors
def ingest(run_dir, files, replace, rater):
    """Validate whole ballot CSVs, then record their votes (a bad file records nothing).

    \b
    Example:
      gazeiga ingest renders/demo ann.csv bob.csv
    """
    run = _open_run(run_dir)
    done = run.ingest(list(files), replace=replace, default_rater=rater)
    for notice in done["notices"]:
        click.echo(f"note: {notice}", err=True)
    click.echo(f"recorded {done['added']} vote(s); {done['unchanged']} already recorded")
    missing = run.missing_quorum()
    click.echo(f"matches still short of the quorum: {', '.join(map(str, missing))}" if missing
               else f"every match has its quorum: gazeiga advance {run_dir}")


def _play(path) -> None:
    import os
    import shlex
    import shutil
    import subprocess

    player = os.environ.get("GAZEIGA_PLAYER") or shutil.which("xdg-open")
    if not player:
        click.echo("  (no player: set GAZEIGA_PLAYER, e.g. 'mpv --loop', or open the file yourself)")
        return
    subprocess.Popen([*shlex.split(player), str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


@cli.command()
@run_argument
@click.option("--rater", required=True, help="Your name (one vote per rater per match).")
@click.option("--play", is_flag=True, help="Open each pair with $GAZEIGA_PLAYER or xdg-open.")
@user_errors
def vote(run_dir, rater, play):
    """Rate the open round in this terminal: keys 1-4, s to skip, q to quit.

    \b
    1 = A-1 (A clearly better)   2 = A-2 (A better)
    3 = B-2 (B better)           4 = B-1 (B clearly better)
    """
    from gazeiga.pipeline import VOTE_KEYS

    run = _open_run(run_dir)
    open_round = run.open_round()
    mine = {v.match for votes in run.votes_by_match().values() for v in votes if v.rater == rater}
    todo = [m for m in sorted(open_round.matches) if m not in mine]
    click.echo(f"generation {open_round.generation} round {open_round.round}: {len(todo)} match(es) to rate")
    for n, m in enumerate(todo, start=1):
        ref = open_round.matches[m]
        click.echo(f"\nmatch {m} ({n}/{len(todo)}): A = individual {ref.a}, B = individual {ref.b}\n  {run.dir / ref.video}")
        if play:
            _play(run.dir / ref.video)
        key = click.prompt("  1 A clearly / 2 A / 3 B / 4 B clearly / s skip / q quit",
                           type=click.Choice([*VOTE_KEYS, "s", "q"]), show_choices=False)
        if key == "q":
            break
        if key != "s":
            run.record_vote(rater, m, VOTE_KEYS[key])
            click.echo(f"  recorded {VOTE_KEYS[key]}")
    missing = run.missing_quorum()
    click.echo(f"\nstill short of the quorum: matches {', '.join(map(str, missing))}" if missing
               else f"\nevery match has its quorum: gazeiga advance {run_dir}")


@cli.command()
@run_argument
@click.option("--no-render", is_flag=True, help="Do not render the next round's clips and pairs now.")
@farm_options
@user_errors
def advance(run_dir, no_render, workers, dask, silent):
    """Close the round once every match has its quorum; open the next round, breed the next
    generation, or (after the last) finish and export. Safe to re-run after a crash.

    \b
    Example:
      gazeiga advance renders/demo
    """
    run = _open_run(run_dir)
    for step in run.advance():
        click.echo(step)
    if run.state.finished:
        from gazeiga.export import export_run

        export_run(run, run.dir / "export", render_missing=not no_render)
        click.echo(f"exported to {run.dir / 'export'}")
    elif not no_render and run.state.open_round is not None:
        _render(run, workers, dask, silent)
    _next_steps(run)


@cli.command()
@run_argument
@click.option("-o", "--out", type=click.Path(file_okay=False), help="Folder [default: RUN/export].")
@user_errors
def export(run_dir, out):
    """Write the best genome (JSON), its MP4, BVH and curves, history.csv and fitness.png."""
    from gazeiga.export import export_run

    run = _open_run(run_dir)
    for path in export_run(run, out or run.dir / "export"):
        click.echo(f"wrote {path}")


@cli.command()
@click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False), help="Scene TOML.")
@click.option("--ideal", "ideal_path", required=True, type=click.Path(dir_okay=False),
              help="The hidden ideal genome JSON the simulated rater prefers.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--generations", type=click.IntRange(1, 100), default=10, show_default=True)
@click.option("--error-rate", type=click.FloatRange(0.0, 0.49), default=0.2, show_default=True,
              help="Chance of preferring the worse clip when the clips differ by 5 degrees RMS.")
@click.option("-o", "--out", type=click.Path(dir_okay=False), help="Write the final champion's genome JSON.")
@user_errors
def simulate(scene_path, ideal_path, seed, generations, error_rate, out):
    """Play a whole IGA run with a simulated rater (no rendering): how close does it get?

    \b
    Example:
      gazeiga simulate --scene scenes/crossing.toml --ideal scenes/demo-genome.json --seed 1
    """
    from gazeiga.fsio import atomic_write_text
    from gazeiga.genome import GenomeSpace, load_genome
    from gazeiga.iga import IGAConfig
    from gazeiga.rater import SimulatedRater
    from gazeiga.scene import load_scene
    from gazeiga.simulate import simulate as play

    scene = load_scene(scene_path)
    ideal = load_genome(ideal_path, GenomeSpace.from_scene(scene))
    rater = SimulatedRater(scene, ideal, error_rate=error_rate)
    result = play(scene, rater, IGAConfig(generations=generations), seed)
    click.echo("generation  champion loss (deg)  best shown so far (deg)  champion target")
    for rec, best in zip(result.records, result.best_true_loss_deg):
        champion = rec.genomes[rec.champion]
        click.echo(f"{rec.generation:10d}  {rec.loss_deg[rec.champion]:19.2f}  {best:23.2f}  {champion.target}")
    if out:
        atomic_write_text(out, result.champion.to_json() + "\n")
        click.echo(f"wrote {out}")


def main():
    cli(prog_name="gazeiga")


if __name__ == "__main__":
    sys.exit(main())
