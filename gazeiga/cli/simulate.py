"""`gazeiga simulate`: a whole IGA run played by the simulated rater, for benchmarks and demos."""

from __future__ import annotations

import click

from gazeiga.cli.common import cli, engine_option, generations_option, seed_option, shifts_option, user_errors


@cli.command()
@click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False), help="Scene TOML.")
@click.option("--ideal", "ideal_path", required=True, type=click.Path(dir_okay=False),
              help="The hidden ideal genome JSON the simulated rater prefers.")
@seed_option("Seed of every random draw (the engine's and the rater's).")
@generations_option("Generations to play.")
@click.option("--error-rate", type=click.FloatRange(0.0, 0.49), default=0.2, show_default=True,
              help="Chance of preferring the worse clip when the clips differ by 5 degrees RMS.")
@engine_option("The engine that breeds and answers (see `gazeiga new --help`).")
@click.option("--raters", default="1", show_default=True,
              help="Votes a match, from raters of the same taste with noise of their own, merged as a "
                   "run with that quorum merges its raters' votes; auto: as `new --quorum auto`, another "
                   "vote only where the answers so far are narrow or split (prints the votes used).")
@click.option("--max-votes", type=int, default=None, help="With --raters auto: the most votes a match takes "
                                                          "[default: 3].")
@shifts_option("Gaze shifts a clip holds; the ideal must hold as many [default: as many as it has].", default=None)
@click.option("-o", "--out", type=click.Path(dir_okay=False), help="Write the final answer's genome JSON.")
@user_errors
def simulate(scene_path, ideal_path, seed, generations, error_rate, engine, raters, max_votes, shifts, out):
    """Play a whole IGA run with a simulated rater (no rendering): how close does it get?

    \b
    Example:
      gazeiga simulate --scene scenes/crossing.toml --ideal scenes/demo-genome.json --seed 1
      gazeiga simulate --scene scenes/crossing.toml --ideal scenes/demo-genome.json --engine assisted
      gazeiga simulate --scene scenes/crossing.toml --ideal scenes/demo-genome.json --raters 3
      gazeiga simulate --scene scenes/crossing.toml --ideal scenes/demo-genome.json --raters auto
      gazeiga simulate --scene scenes/crossing.toml --ideal scenes/demo-sequence.json --shifts 2
    """
    from gazeiga.anim.placed import place
    from gazeiga.formats.genome_json import load_genome
    from gazeiga.formats.scene_toml import load_scene
    from gazeiga.fsio import atomic_write_text
    from gazeiga.ga.config import IGAConfig
    from gazeiga.ga.evolution import engine_for
    from gazeiga.ga.rater import SimulatedRater
    from gazeiga.ga.simulate import simulate as play
    from gazeiga.ga.space import GenomeSpace
    from gazeiga.review.create import RunOptions, quorum_policy

    quorum = quorum_policy(RunOptions(quorum=raters, max_votes=max_votes), "raters")
    if quorum.cap > 25:
        raise click.BadParameter(f"{quorum.cap} votes a match: at most 25", param_hint="--raters")
    scene = place(load_scene(scene_path))
    ideal = load_genome(ideal_path, GenomeSpace.from_scene(scene), shifts=shifts)
    rater = SimulatedRater(scene, ideal, error_rate=error_rate)
    space = GenomeSpace.from_scene(scene, shifts=ideal.n_shifts)
    result = play(scene, rater, IGAConfig(generations=generations), seed, engine=engine_for(engine, scene, space),
                  raters=quorum)
    click.echo("generation  answer loss (deg)  best shown so far (deg)  answer target")
    for rec, best in zip(result.records, result.best_true_loss_deg):
        answer = result.genome(rec.answer.id)
        click.echo(f"{rec.generation + 1:10d}  {rec.answer_loss_deg:17.2f}  {best:23.2f}  {' then '.join(answer.targets)}")
    if quorum.auto:
        click.echo(f"votes: {result.votes}")
    if out:
        atomic_write_text(out, result.genome(result.records[-1].answer.id).to_json() + "\n")
        click.echo(f"wrote {out}")
