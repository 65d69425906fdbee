"""The operator's page of a served review: where the study stands (generation and round, what the
advance worker does), each open match's votes against its quorum, each rater's progress and what the
panel tells about them (`gazeiga.serve.panel`), the fitness plot so far, and the export once it exists.
Written here as plain HTML that reloads itself every few seconds; `report` is the same as JSON."""

from __future__ import annotations

import html
import io
import json

from gazeiga.review.export import MANIFEST
from gazeiga.review.fitness_plot import fitness_figure
from gazeiga.review.status import summary
from gazeiga.serve.panel import raters_table, read_timings
from gazeiga.serve.study import TIMINGS

REFRESH_S = 3


def report(study, links) -> dict:
    """What the operator's page shows, as data."""
    raters = list(links.raters) if links is not None else []
    with study.lock:
        run = study.fresh()
        phase = study._phase()
        state, rnd = run.state, run.state.open_round
        by_match = run.votes_by_match()
        matches = [{"match": n, "a": m.a, "b": m.b, "votes": len({v.rater for v in by_match[n]}),
                    "raters": sorted({v.rater for v in by_match[n]})} for n, m in sorted(rnd.matches.items())] \
            if rnd is not None else []
        table = raters_table(state, raters, read_timings(study.dir / "serve" / TIMINGS))
        rated = sum(gen.complete for gen in state.generations)
        clip_s = run.scene.n_frames(run.settings.fps) / run.settings.fps
    try:
        export = json.loads((run.layout.export / MANIFEST).read_text(encoding="utf-8")).get("files", [])
    except (OSError, ValueError, AttributeError):
        export = []
    return {"run": run.config.run, "summary": summary(state), "phase": phase["phase"], "message": phase["message"],
            "generation": state.current.number, "round": rnd.number if rnd else None, "quorum": run.config.policy.label,
            "matches": matches, "raters": table, "removed": list(links.removed) if links is not None else [],
            "worker": "running" if study.busy else "idle", "worker_error": study.worker_error,
            "stopped": [{"part": part, "why": why} for part, why in study.health()],
            "recorder_error": study.recorder_error,
            "rated_generations": rated, "clip_seconds": clip_s,
            "export": [n for n in export if isinstance(n, str)]}


_PLOTS = {}   # (run dir, rated generations) -> fitness.png bytes: drawn once a generation


def fitness_png(study) -> bytes:
    """fitness.png of the run so far. Drawn from a Run of its own, outside the study's lock (votes never
    wait for matplotlib), and only when another generation has been rated."""
    from gazeiga.review.run import Run

    with study.lock:
        key = (str(study.dir), sum(gen.complete for gen in study.fresh().state.generations))
    if key not in _PLOTS:
        out = io.BytesIO()
        fitness_figure(Run(study.dir)).savefig(out, format="png")
        _PLOTS.clear()
        _PLOTS[key] = out.getvalue()
    return _PLOTS[key]


def _cell(value, digits: str = "") -> str:
    if value is None:
        return "&ndash;"
    return html.escape(format(value, digits) if digits else str(value))


def html_page(info: dict) -> str:
    e = html.escape
    matches = "".join(f"<tr><td>{m['match']}</td><td>{m['a']}</td><td>{m['b']}</td><td>{m['votes']} of "
                      f"{info['quorum']}</td><td>{e(', '.join(m['raters']))}</td></tr>" for m in info["matches"])
    n_open = len(info["matches"])
    raters = "".join(
        f"<tr><td>{e(r['rater'])}{'' if r['served'] else ' (files or terminal)'}</td><td>{r['open_round']} of {n_open}"
        f"</td><td>{r['votes']}</td><td>{_cell(r['agreement'], '.0%')}</td><td>{_cell(r['share_a'], '.0%')}</td>"
        f"<td>{_cell(r['median_s'], '.1f')}{' (faster than the clip)' if r['median_s'] is not None and r['median_s'] < info['clip_seconds'] else ''}"
        f"</td></tr>" for r in info["raters"])
    export = "".join(f'<li><a href="export/{k}">{e(name)}</a></li>' for k, name in enumerate(info["export"]))
    worker = e(info["worker"]) + (f' &mdash; last failure: {e(info["worker_error"])}' if info["worker_error"] else "")
    alarms = "".join(f'<p class="alarm">The {e(s["part"])} stopped: {e(s["why"])}. Votes are refused (503) until '
                     'the server is restarted.</p>' for s in info["stopped"])
    if info["recorder_error"]:
        alarms += f'<p class="alarm">A batch of votes failed to record (each rater was told): {e(info["recorder_error"])}</p>'
    alarms = f'<div id="alarms">{alarms}</div>' if alarms else ""
    plot = '<img src="fitness.png" alt="fitness per generation" width="640" height="400">' \
        if info["rated_generations"] else "<p>No generation is rated yet.</p>"
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><meta http-equiv="refresh" content="{REFRESH_S}">
<title>gazeiga serve: {e(info['run'])}</title>
<style>body {{ font-family: system-ui, sans-serif; margin: 1em auto; max-width: 960px; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #bbb; padding: 2px 8px; text-align: left; }}
.alarm {{ color: #8c1d18; font-weight: 600; }}</style>
</head><body>
<h1>{e(info['run'])}</h1>{alarms}
<p id="summary">{e(info['summary'])}</p>
<p id="phase">{e(info['phase'])}{': ' + e(info['message']) if info['message'] else ''} &middot; advance worker: {worker}</p>
<h2>Open matches</h2>
<table id="matches"><tr><th>match</th><th>A</th><th>B</th><th>votes</th><th>raters</th></tr>{matches}</table>
<h2>Raters</h2>
<table id="raters"><tr><th>rater</th><th>open round</th><th>votes</th><th>agrees with the others</th>
<th>A answers</th><th>median s a vote (clip {info['clip_seconds']:.1f} s)</th></tr>{raters}</table>
<h2>Fitness</h2>{plot}
<h2>Export</h2>{'<ul id="export">' + export + '</ul>' if export else '<p>Not yet: the export is written when the run finishes.</p>'}
</body></html>
"""


def page_text(study, links) -> str:
    """The operator's page, now."""
    return html_page(report(study, links))
