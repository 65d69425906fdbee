"""The operator's commands over a run directory: new, render, jobs, status, advance, export."""

from __future__ import annotations

import json
import os
import shlex
import sys
import time

import click

from gazeiga.cli.common import (
    cli,
    engine_option,
    farm_options,
    generations_option,
    open_run,
    plural,
    render_options,
    run_argument,
    seed_option,
    shifts_option,
    user_errors,
)


def render_round(run, farm, quiet=False) -> None:
    """Render what the open round lacks on `farm`; say what was rendered (`quiet`: say nothing if nothing was)."""
    from gazeiga.review.rendering import render_round as render

    start = time.perf_counter()
    try:
        done = render(run, farm)
    finally:
        farm.progress.close()
    say_rendered(run, done, time.perf_counter() - start, quiet)


def say_rendered(run, done: dict, seconds: float, quiet: bool = False) -> None:
    if done["clips"] or done["pairs"]:
        click.echo(f"rendered {plural(done['clips'], 'clip')} and {plural(done['pairs'], 'pair')} "
                   f"in {seconds:.1f} s")
    elif not quiet:
        click.echo("nothing to render: the run is finished" if run.state.finished
                   else "nothing to render: every clip and pair of the open round exists")


def next_steps(run) -> None:
    rnd, d = run.state.open_round, shlex.quote(str(run.dir))  # hints a user pastes into a shell
    if rnd is None:
        click.echo(f"done: see {run.layout.export}" if run.state.finished else f"next: gazeiga advance {d}")
        return
    click.echo(f"open: generation {rnd.generation + 1} round {rnd.number}, {plural(len(rnd.matches), 'match')}; "
               f"next:\n"
               f"  gazeiga review {d} --rater NAME      # a browser page per rater, or\n"
               f"  gazeiga vote {d} --rater NAME        # rate in this terminal, or\n"
               f"  gazeiga ballot {d} -o votes.csv      # hand a CSV to raters, then\n"
               f"  gazeiga ingest {d} votes.csv\n"
               f"  gazeiga advance {d}")


def _power_of_two(ctx, param, n: int) -> int:
    if n < 2 or n > 1024 or n & (n - 1):
        raise click.BadParameter(f"{n} is not a power of two from 2 to 1024 (the knockout bracket pairs everyone "
                                 "in every round); try 4, 8 or 16")
    return n


@cli.command()
@run_argument
@click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False), help="Scene TOML.")
@seed_option("Seed of every random draw of the run (a whole number >= 0).")
@click.option("--population", type=int, default=8, show_default=True, callback=_power_of_two,
              help="Individuals per generation: 2, 4, 8 (the paper's), 16, ... (a knockout bracket).")
@generations_option("Generations to rate before the run finishes (the paper's 10).")
@click.option("--quorum", default="1", show_default=True,
              help="Votes that close a match: a number of raters, or auto: another vote only where the answers "
                   "so far are narrow or split (a clear first vote closes it; see README, choosing a quorum).")
@click.option("--max-votes", type=int, default=None,
              help="With --quorum auto: the most votes a match takes [default: 3].")
@engine_option("paper: the paper's IGA exactly. assisted: the same votes and files, but a preference model "
               "fit on every vote of the run picks parents, elites and the answer.")
@shifts_option("Gaze shifts a clip holds, tuned together (1: the paper's one gaze behaviour; 2-4: a sequence, "
               "e.g. the car, then the pedestrian).")
@render_options
@click.option("--seed-genome", "seed_genomes", multiple=True, type=click.Path(dir_okay=False),
              help="A hand-made genome JSON for generation 0 (repeatable).")
@click.option("--no-render", is_flag=True, help="Only create the run; render later with `gazeiga render`.")
@farm_options
@user_errors
def new(run_dir, scene_path, seed, population, generations, quorum, max_votes, engine, shifts, settings,
        seed_genomes, no_render, farm):
    """Create a run: generation 0 (equal shares of each target, or of each target sequence with
    --shifts) with round 1 open.

    The run keeps every render setting given here (--size, --fps, --no-inset, --gl), its engine and
    its number of gaze shifts; `render` and `advance` render with them.

    \b
    Example:
      gazeiga new renders/demo --scene scenes/crossing.toml --seed 7
      gazeiga new renders/trial --scene scenes/crossing.toml --engine assisted
      gazeiga new renders/panel --scene scenes/crossing.toml --quorum auto --max-votes 3
      gazeiga new renders/glances --scene scenes/crossing.toml --shifts 2
    """
    from gazeiga.anim.placed import place
    from gazeiga.formats.genome_json import load_genome
    from gazeiga.formats.scene_toml import load_scene
    from gazeiga.ga.config import IGAConfig
    from gazeiga.ga.space import GenomeSpace
    from gazeiga.review.create import RunOptions, create_run

    space = GenomeSpace.from_scene(place(load_scene(scene_path)), shifts=shifts)   # a bad window: before the genomes
    genomes = tuple(load_genome(g, space, shifts=shifts) for g in seed_genomes)
    options = RunOptions(seed=seed, quorum=quorum, max_votes=max_votes, engine=engine, shifts=shifts, render=settings,
                         ga=IGAConfig.for_population(population, generations=generations))
    run = create_run(run_dir, scene_path, options, genomes)
    sequence = "" if shifts == 1 else f", {shifts} gaze shifts a clip"
    click.echo(f"created {run.dir}: {population} individuals, seed {seed}, {engine} engine{sequence}, clips "
               f"{settings.width}x{settings.height} at {settings.fps:g} fps ({settings.gl})")
    if not no_render:
        render_round(run, farm)
    next_steps(run)


@cli.command()
@run_argument
@farm_options
@user_errors
def render(run_dir, farm):
    """Render the open round's missing clips and pairs with the run's render settings (idempotent:
    safe to re-run, safe to kill).

    \b
    Example:
      gazeiga render renders/demo --workers 2
    """
    render_round(open_run(run_dir), farm)


def invoked_as() -> tuple:
    """The command line that runs this gazeiga, as the user started it (absolute), for job lines."""
    if os.path.basename(sys.argv[0]) == "__main__.py":
        return (sys.executable, "-m", "gazeiga")
    if sys.argv[0] and os.path.sep in sys.argv[0] and os.path.exists(sys.argv[0]):
        return (os.path.abspath(sys.argv[0]),)
    return ("gazeiga",)


@cli.command()
@run_argument
@click.option("--exe", help="The gazeiga command to put in each line [default: the one you ran].")
@user_errors
def jobs(run_dir, exe):
    """Print one `gazeiga render-clip ...` line per missing clip, for any farm manager. Paths are
    absolute; the program is the gazeiga you ran (or --exe).

    \b
    Example (then `gazeiga render RUN` composes the pairs):
      gazeiga jobs renders/demo | parallel -j 8
    """
    import shlex

    from gazeiga.review.rendering import pending_commands

    for line in pending_commands(open_run(run_dir), exe=tuple(shlex.split(exe)) if exe else invoked_as()):
        click.echo(line)


@cli.command()
@run_argument
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@user_errors
def status(run_dir, as_json):
    """Generation, round, matches, their votes and why each waits, and the best individual so far.

    \b
    Example:
      gazeiga status renders/demo
      gazeiga status renders/demo --json | jq .matches
    """
    from gazeiga.review.status import status as run_status

    info = run_status(open_run(run_dir))
    if info["round"] is None and not info["finished"]:  # the library says the round closed; here, what to run
        info["summary"] += ", run `gazeiga advance`"
    if as_json:
        click.echo(json.dumps(info, indent=1))
        return
    click.echo(f"{info['run']}: {info['summary']}")
    for m in info["matches"]:
        ready = "ready" if m["video_ready"] else "not rendered"
        count = f"{m['votes']}/{info['quorum']}" if info["quorum"] != "auto" else f"{m['votes']} of 1-{info['max_votes']}"
        click.echo(f"  match {m['match']}: A={m['a']} B={m['b']}  {count} votes, {m['why']}  {m['video']} ({ready})")
    if info["round"] is not None:
        click.echo(f"  ballots back: {', '.join(_ballot_back(b, len(info['matches'])) for b in info['ballots']) or 'none yet'}")
    for ind in info["individuals"]:
        fit = "" if ind["fitness"] is None else f"  fitness {ind['fitness']}"
        click.echo(f"  individual {ind['id']}: looks at {', then '.join(ind['targets'])}{fit}")
    if info["best_so_far"]:
        click.echo(f"  best so far: {best_line(info['best_so_far'])}")


def best_line(best: dict) -> str:
    """The run's answer for people: the paper engine's champion, or the model's best with its estimate;
    a sequence's shifts in order."""
    shifts = "" if best["genome"].get("shifts") is None else f", {best['shifts']}"
    if best["estimate"] is None:
        return f"individual {best['id']} (champion of generation {best['generation'] + 1}){shifts}"
    return (f"individual {best['id']}, the model's best after generation {best['generation'] + 1}{shifts}: "
            f"{best['estimate']:+.2f} +- {best['sd']:.2f} over the average clip of generation 1 "
            f"(+1 = preferred in 73% of votes)")


def _ballot_back(ballot: dict, n_matches: int) -> str:
    """`ann (4 of 4 matches: ann.csv)`; votes typed in `gazeiga vote` show as `terminal`, votes given on
    the served page (`gazeiga serve`) as `served page`."""
    served = ["served page"] if "page" in ballot.get("sources", []) else []
    files = ", ".join([f or "terminal" for f in ballot["files"]] + served)
    return f"{ballot['rater']} ({len(ballot['matches'])} of {n_matches} matches: {files})"


@cli.command()
@run_argument
@click.option("--no-render", is_flag=True, help="Do not render the next round's clips and pairs now.")
@farm_options
@user_errors
def advance(run_dir, no_render, farm):
    """Close the round once every match is decided by its quorum; open the next round, breed the next
    generation, or (after the last) finish and export. Safe to re-run after a crash.

    \b
    Example:
      gazeiga advance renders/demo
    """
    from gazeiga.review.workflow import advance_and_render

    run = open_run(run_dir)

    def say_steps(done) -> None:  # before the render starts
        for step in done.steps:
            click.echo(step)

    try:
        # advance writes the export before anything is printed: a closed standard output cannot stop it.
        done = advance_and_render(run, render=not no_render, farm=farm, advanced=say_steps)
    finally:
        farm.progress.close()
    if done.advanced.exported:
        say_exported(done.advanced.exported)
    elif run.state.finished:
        return  # nothing was due, and its export shows the answer
    elif done.rendered is not None:
        say_rendered(run, done.rendered, done.render_s, quiet=True)
    next_steps(run)


def say_exported(done: dict) -> None:
    shifts = f" ({done['shifts']})" if done["n_shifts"] > 1 else ""
    click.echo(f"exported {done['answer']}: individual {done['id']}{shifts} to {done['dir']}")
    for path in done["files"]:
        click.echo(f"wrote {path}")
    for note in done.get("notes", []):
        click.echo(f"note: {note}")


@cli.command()
@run_argument
@click.option("-o", "--out", type=click.Path(file_okay=False), help="Folder [default: RUN/export].")
@click.option("--no-render", is_flag=True, help="Do not render the champion's clip if it is missing (no MP4, "
                                                "no contact sheet).")
@user_errors
def export(run_dir, out, no_render):
    """Export the champion so far: its genome (JSON), MP4, BVH, curves and contact sheet, each named
    best-gNNN-idI (generation from 0, individual id), with history.csv, fitness.png and export.json.
    The folder is replaced whole: it always shows one champion.

    \b
    Example:
      gazeiga export renders/demo -o renders/demo-result
    """
    from gazeiga.review.export import export_run

    run = open_run(run_dir)
    say_exported(export_run(run, out or run.layout.export, render_missing=not no_render))
