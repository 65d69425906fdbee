"""The workflow every front end runs once votes are in: take the steps that are due (close the round,
open the next, breed, or finish and export), then render what the new open round lacks. The `advance`
command and the served review (`gazeiga.serve`) both call `advance_and_render`; they only word it."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from gazeiga.farm import Farm
from gazeiga.review.advance import Advanced, advance
from gazeiga.review.rendering import render_round


@dataclass(frozen=True)
class Progressed:
    """What one `advance_and_render` did: the advance (its steps and any export it wrote), and the
    clips and pairs it rendered for the new open round ({"clips", "pairs"}; None when it rendered
    nothing: rendering was off, the run finished, or no round is open) in `render_s` seconds."""

    advanced: Advanced
    rendered: dict | None = None
    render_s: float = 0.0


def advance_and_render(run, *, render: bool = True, farm: Farm = Farm(),
                       advanced: Callable[[Advanced], None] | None = None) -> Progressed:
    """Advance `run` (`gazeiga.review.advance.advance`; with `render` False the answer's clip is not rendered for the
    export either), then render the open round's missing clips and pairs on `farm` (its local
    processes or Dask scheduler, reporting to its progress as clips settle). `advanced(Advanced)` is
    called between the two, so a front end can say what was done before the render starts. Safe to
    re-run after a crash: both halves are resumable."""
    done = advance(run, render_missing=render)
    if advanced is not None:
        advanced(done)
    if not render or done.exported or run.state.finished or run.state.open_round is None:
        return Progressed(done)
    start = time.perf_counter()
    rendered = render_round(run, farm)
    return Progressed(done, rendered, time.perf_counter() - start)
