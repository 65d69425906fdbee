"""fitness.png of a run: the tournament fitness per generation and, for the assisted engine, the
model's estimate of its answer after each generation. A matplotlib Figure (no pyplot), so tests can
read its marks and legend."""

from __future__ import annotations


def fitness_figure(run):
    """The Figure of `fitness.png`: per rated generation (counted from 1 on the x axis, integer ticks)
    every individual's fitness (dots), their mean and the champion's (lines); with the assisted
    engine, on a second axis, the model's answer after that generation: its utility over the average
    clip of generation 1, +- one sd (vote-noise units). Every kind of mark has a legend entry, below
    the plot."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    rated = [(gen.number + 1, run.fitness(gen.number)) for gen in run.state.generations if gen.complete]
    fig = Figure(figsize=(6.4, 4.0), dpi=100)
    ax = fig.subplots()
    xs = [g for g, _ in rated]
    handles = []
    if rated:
        handles.append(ax.scatter([g for g, f in rated for _ in f], [v for _, f in rated for v in f.values()],
                                  s=14, color="0.55", zorder=2, label="an individual"))
        handles += ax.plot(xs, [sum(f.values()) / len(f) for _, f in rated], "-o", color="tab:blue", label="mean")
        handles += ax.plot(xs, [max(f.values()) for _, f in rated], "-o", color="tab:orange", label="champion")
    if rated and run.engine.estimates:
        history = run.history()
        answers = [run.engine.answer(run.ga_config, history[:k]) for k in range(1, len(history) + 1)]
        model_ax = ax.twinx()
        handles.append(model_ax.errorbar(xs, [a.estimate for a in answers], yerr=[a.sd for a in answers],
                                         fmt="s--", color="tab:green", capsize=3,
                                         label="model's best: estimate +- sd"))
        model_ax.set_ylabel("model: utility over generation 1")
    ax.set(xlabel="generation", ylabel="tournament fitness (eq. 2-3)",
           title=f"{run.config.run}: fitness per generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
    if rated:
        ax.set_xlim(min(xs) - 0.5, max(xs) + 0.5)
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.17), ncol=len(handles),
                  fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
