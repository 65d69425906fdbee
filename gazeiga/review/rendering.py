"""Rendering what a run's open round needs: the clips of the current generation (through the render
farm), the pairs of the open matches, and the generation's contact sheet.

Final file names appear only after a verified atomic rename, so an existing clip is a finished one:
a later round (whose clips all exist) goes straight to composing pairs, without decoding 8 clips.
Pairs are named by what they show (`gazeiga.review.layout.pair_name`) and the contact sheet carries
it as PNG text, so neither is reused after the journal was rolled back to another history.
"""

from __future__ import annotations

import concurrent.futures as cf
import threading
from pathlib import Path

from gazeiga import farm
from gazeiga.errors import ClipMismatch
from gazeiga.farm.pool import cpu_count
from gazeiga.fsio import claim, sweep_tree
from gazeiga.render import compose, video
from gazeiga.review.layout import match_name

SHEET_KEY = "gazeiga-shows"   # PNG text of a contact sheet: what it shows, so a stale one is redrawn


def clip_jobs(run, idents) -> list:
    """One render job per individual, into the run's clips folder, with the run's render settings."""
    return [farm.ClipJob.create(run.scene, run.genome(i), run.settings, run.clip_path(i)) for i in idents]


def render_clips(run, idents, on: farm.Farm = farm.Farm()) -> list:
    """Render the clips of `idents` that are missing on the farm `on`; its outcomes, one per id."""
    return farm.render_jobs(clip_jobs(run, idents), on)


def render_round(run, on: farm.Farm = farm.Farm()) -> dict:
    """Render what the open round lacks: clips of the current generation, then its pairs and the
    generation's contact sheet. A pair is composed as soon as both its clips exist, in a thread of
    its own beside the clips still rendering (clips are rendered in match order, so the first pairs
    are ready first). Idempotent, and safe beside another render of the same run: each clip, pair and
    sheet is claimed (`gazeiga.fsio.claim`) by the process making it, the others wait and find it
    done. Clips render on the farm `on`. Returns {"clips": rendered, "pairs": composed} by this process."""
    sweep_tree(run.dir)  # what killed writers left, whether or not there is anything to render
    rnd = run.state.open_round
    if rnd is None:
        return {"clips": 0, "pairs": 0}
    in_match_order = [i for _, match in sorted(rnd.matches.items()) for i in (match.a, match.b)]
    everyone = dict.fromkeys([*in_match_order, *run.state.current.individuals])
    missing = [i for i in everyone if not run.clip_path(i).exists()]
    with _Pairs(run, rnd) as pairs:
        pairs.start_ready()
        outcomes = render_clips(run, missing, on.reporting(pairs.settled(on.progress))) if missing else []
        pairs.start_ready()
    for match, out, match_id, error in pairs.mismatched:   # a clip of other settings: rendered again, once
        _compose_again(run, match, out, match_id, error, on.reporting(None))
    sheet = run.layout.contact_sheet(run.state.current.number)
    with claim(sheet):
        if compose.sheet_text(sheet).get(SHEET_KEY) != sheet_content(run):
            write_contact_sheet(run)
    return {"clips": sum(o.rendered for o in outcomes), "pairs": pairs.composed + len(pairs.mismatched)}


class _Pairs:
    """The open round's pairs, each composed in a thread (ffmpeg does the work; a thread only waits
    for it) once both its clips exist; at most one a core at a time. On exit, waits for all of them
    and raises the first error; pairs whose clip was not of the run's settings are left in `mismatched`."""

    def __init__(self, run, rnd):
        self.run, self.generation, self.round = run, rnd.generation, rnd.number
        self.waiting = dict(sorted(rnd.matches.items()))
        s = run.settings
        self.clips = video.VideoInfo(run.scene.n_frames(s.fps), s.width, s.height, s.fps)
        self.pool = cf.ThreadPoolExecutor(max_workers=min(cpu_count(), max(1, len(self.waiting))))
        self.futures, self.mismatched, self.composed = [], [], 0
        self.lock = threading.Lock()

    def settled(self, progress):
        """A farm progress callback that also starts the pairs whose clips have just appeared."""
        def report(done: int, total: int) -> None:
            self.start_ready()
            if progress is not None:
                progress(done, total)
        return report

    def start_ready(self) -> None:
        for m, match in list(self.waiting.items()):
            if self.run.clip_path(match.a).exists() and self.run.clip_path(match.b).exists():
                del self.waiting[m]
                self.futures.append(self.pool.submit(self._compose, match, match_name(self.generation, self.round, m)))

    def _compose(self, match, match_id: str) -> None:
        out = self.run.pair_path(self.generation, match)
        with claim(out):
            if out.exists():
                return
            try:
                _compose(self.run, match, out, self.clips, match_id)
            except ClipMismatch as e:
                with self.lock:
                    self.mismatched.append((match, out, match_id, e))
                return
        with self.lock:
            self.composed += 1

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.pool.shutdown(wait=True, cancel_futures=exc[0] is not None)
        if exc[0] is None:
            for future in self.futures:
                future.result()          # the first pair that failed raises here


def _compose(run, match, out, clips, match_id) -> None:
    compose.compose_pair(run.clip_path(match.a), run.clip_path(match.b), out, fps=run.settings.fps,
                         clips=clips, match_id=match_id)


def _compose_again(run, match, out, match_id, error: ClipMismatch, on: farm.Farm) -> None:
    """The pair whose clip `error` names is not of the run's settings (a farm job line run with other
    options wrote it): that clip is rendered again, once, and the pair composed from the new one."""
    paths = {run.clip_path(i): i for i in (match.a, match.b)}
    if Path(error.clip) not in paths:
        raise error
    render_clips(run, [paths[Path(error.clip)]], on)
    s = run.settings
    with claim(out):
        if not out.exists():
            _compose(run, match, out, video.VideoInfo(run.scene.n_frames(s.fps), s.width, s.height, s.fps), match_id)


def sheet_content(run) -> str:
    """What the current generation's contact sheet shows: its ids and their clips, in order."""
    return " ".join(f"{i}:{run.clip_path(i).name}" for i in run.state.current.individuals)


def write_contact_sheet(run) -> Path:
    """gen-NNN/contact.png: each individual at the middle of its (first shift's) keeping phase,
    labelled with its targets in order, for an operator who would rather look than read
    population.json."""
    fps = run.settings.fps
    last_frame = run.scene.n_frames(fps) - 1
    frames, labels = [], []
    for ident in run.state.current.individuals:
        genome = run.genome(ident)
        first = genome.shifts[0]
        wanted = min(int(0.5 * (first.t_in + first.t_out) * fps), last_frame)
        frame = next(f for k, f in enumerate(video.iter_frames(run.clip_path(ident))) if k == wanted)
        frames.append(frame.copy())
        labels.append(f"#{ident} {'>'.join(genome.targets)} t={wanted / fps:.1f}s")
    return compose.contact_sheet(frames, run.layout.contact_sheet(run.state.current.number), labels=labels,
                                 text={SHEET_KEY: sheet_content(run)})


def pending_commands(run, exe: str = farm.commands.CLI_NAME) -> list:
    """Shell lines that render the open round's missing clips (for OpenCue, Deadline, SLURM...)."""
    if run.state.open_round is None:
        return []
    return farm.pending_commands(clip_jobs(run, list(run.state.current.individuals)), exe=exe)
