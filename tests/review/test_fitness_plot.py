"""fitness.png: what the figure shows (its artists), and that the written file is that figure."""

import numpy as np
from PIL import Image

from conftest import fill_ballot, invoke, new_run, prefers_higher_id
from gazeiga.review.export import write_fitness_plot
from gazeiga.review.fitness_plot import fitness_figure
from gazeiga.review.run import Run


def rate_generations(run_dir, tmp_path, generations):
    while len([g for g in Run(run_dir).state.generations if g.complete]) < generations:
        invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
        invoke("advance", run_dir, "--no-render")
    return Run(run_dir)


def legend_labels(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_one_generation_has_integer_ticks_from_1_and_a_legend_entry_for_every_mark(tmp_path):
    run = rate_generations(new_run(tmp_path, "--generations", 3), tmp_path, 1)
    fig = fitness_figure(run)
    ax = fig.axes[0]
    fig.canvas.draw()
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks == [1.0]
    assert legend_labels(ax) == ["an individual", "mean", "champion"]
    dots = ax.collections[0].get_offsets()
    fitness = run.fitness(0)
    assert sorted(dots[:, 1].tolist()) == sorted(fitness.values()) and set(dots[:, 0].tolist()) == {1.0}
    assert len(fig.axes) == 1  # the paper engine has no model estimate


def test_an_assisted_run_shows_the_model_estimate_per_generation(tmp_path):
    run = rate_generations(new_run(tmp_path, "--generations", 3, "--engine", "assisted"), tmp_path, 2)
    fig = fitness_figure(run)
    ax, model_ax = fig.axes
    fig.canvas.draw()
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks == [1.0, 2.0]
    assert legend_labels(ax) == ["an individual", "mean", "champion", "model's best: estimate +- sd"]
    line = model_ax.lines[0]
    history = run.history()
    answers = [run.engine.answer(run.ga_config, history[:k]) for k in (1, 2)]
    np.testing.assert_allclose(np.asarray(line.get_xdata(), float), [1, 2])
    np.testing.assert_allclose(np.asarray(line.get_ydata(), float), [a.estimate for a in answers])
    path = write_fitness_plot(run, tmp_path / "fitness.png")
    with Image.open(path) as png:
        assert png.format == "PNG" and png.size == (640, 400)
