"""The library's workflow call (`advance_and_render`): what `advance` and the served review run."""

from conftest import copy_run, fill_ballot, invoke, prefers_higher_id
from gazeiga.farm import Farm
from gazeiga.review.run import Run
from gazeiga.review.workflow import advance_and_render


def test_advance_and_render_closes_the_round_and_renders_the_next_ones_pairs(rendered_round, tmp_path):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "ann.csv"))
    run = Run(run_dir)
    seen = []

    def before_render(advanced):   # called between the advance and the render: no pair of round 2 yet
        rnd = run.state.open_round
        seen.append((advanced.steps, [run.pair_path(rnd.generation, m).exists() for m in rnd.matches.values()]))

    done = advance_and_render(run, farm=Farm(workers=1), advanced=before_render)
    assert seen == [(["closed generation 1 round 1", "opened generation 1 round 2"], [False, False])]
    rnd = run.state.open_round
    assert (rnd.generation, rnd.number) == (0, 2)
    assert all(run.pair_path(0, m).is_file() for m in rnd.matches.values())
    assert done.rendered == {"clips": 0, "pairs": 2} and done.advanced.exported is None
    assert advance_and_render(run, farm=Farm(workers=1)).rendered == {"clips": 0, "pairs": 0}   # nothing due, nothing new


def test_advance_and_render_without_rendering_leaves_the_pairs_to_a_later_render(rendered_round, tmp_path):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "ann.csv"))
    run = Run(run_dir)
    done = advance_and_render(run, render=False)
    rnd = run.state.open_round
    assert done.rendered is None and rnd.number == 2
    assert not any(run.pair_path(0, m).exists() for m in rnd.matches.values())
