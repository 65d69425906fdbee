"""The study as the server runs it: one `Run` kept current (re-read when the journal grows, whoever
wrote to it: this server, `gazeiga vote`, `ingest`), the phase a rater's page shows, votes recorded at
once, and the advance worker: when every match of the open round has its quorum (or the round's pairs
are missing, after a crash), one worker process runs the library's `advance_and_render`, which closes
the round, breeds, exports after the last generation and renders the next round on the farm. A vote
never waits for it: the worker holds the run's lock only while it journals a step, never while it
renders.

The worker is a process of its own group that kills its group (its render processes too) when the
server is gone, so a killed server leaves nothing running; killed anywhere, the next worker finishes
the same step the same way (`gazeiga.review.advance` and the renders are resumable, files appear by rename)."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

from gazeiga.errors import GazeigaError
from gazeiga.review.desk import Refusal
from gazeiga.review.layout import match_name
from gazeiga.review.run import Run
from gazeiga.serve.requests import Refused, VoteRequest

CHECK_EVERY_S = 0.3        # how often the steward looks whether a step is due
RETRY_AFTER_S = 5.0        # after a worker that failed
STOPPED = "votes cannot be recorded now: the server's {} stopped ({}); the operator must restart the server"
TIMINGS = "timings.jsonl"  # RUN/serve/: seconds each served vote took the rater (the panel's, not the journal's)


class Study:
    """The served run. Every use of `run` holds `lock` (request threads and the steward share it)."""

    def __init__(self, run_dir: str | Path, workers: int | None = None):
        self.run = Run(run_dir)
        self.dir = self.run.dir
        self.workers = workers
        self.lock = threading.Lock()
        self.worker: subprocess.Popen | None = None
        self.worker_error = ""          # the last failed worker's last line, for the operator
        self.recorder_error = ""        # the last batch of votes the recorder failed on, for the operator
        self._retry_at = 0.0
        self._pairs: tuple | None = None  # (n_events, {match: pair path}) of the open round
        self._stop = threading.Event()
        self._votes = queue.Queue()
        self._steward_thread: threading.Thread | None = None
        self._recorder_thread = threading.Thread(target=self._recorder, name="gazeiga-votes", daemon=True)
        self._recorder_thread.start()

    # ------------------------------------------------------------------ keeping current
    def fresh(self) -> Run:
        """The run, re-read if its journal changed since (the caller holds `lock`)."""
        self.run.refresh()
        return self.run

    def health(self) -> list:
        """What of the server's own machinery is gone, for people (empty when the recorder and the steward,
        if started, are alive): the supervisor's view, read by `vote` and the operator's page."""
        gone = []
        if not self._recorder_thread.is_alive():
            gone.append(("vote recorder", self.recorder_error or "its thread ended"))
        if self._steward_thread is not None and not self._steward_thread.is_alive() and not self._stop.is_set():
            gone.append(("steward", self.worker_error or "its thread ended"))
        return gone

    def pairs(self) -> dict:
        """Match number -> pair path of the open round ({} when none is open); caller holds `lock`."""
        run = self.fresh()
        rnd = run.state.open_round
        if self._pairs is None or self._pairs[0] != run.state.n_events:
            paths = {} if rnd is None else {n: run.pair_path(rnd.generation, m) for n, m in rnd.matches.items()}
            self._pairs = (run.state.n_events, paths)
        return self._pairs[1]

    # ------------------------------------------------------------------ what the page shows
    def phase(self) -> dict:
        """{"phase": open | rendering | advancing | finished, "message": for people, and counts}."""
        with self.lock:
            return self._phase()

    def _phase(self) -> dict:
        run, pairs = self.fresh(), self.pairs()
        state, rnd = run.state, run.state.open_round
        total = state.config.iga.generations
        if state.finished:
            return {"phase": "finished", "message": "The study is finished: thank you for your votes!"}
        if rnd is None:
            return {"phase": "advancing", "message": f"Generation {state.current.number + 1} of {total}: the "
                                                     "round is closed; the next one is being prepared."}
        ready = sum(p.exists() for p in pairs.values())
        if ready == len(pairs):
            return {"phase": "open", "message": "", "generation": rnd.generation, "round": rnd.number}
        members = list(state.current.individuals)
        clips = sum(run.clip_path(i).exists() for i in members)
        what = (f"{clips} of {len(members)} clips" if clips < len(members) else
                f"{ready} of {len(pairs)} pairs")
        return {"phase": "rendering", "generation": rnd.generation, "round": rnd.number,
                "clips": [clips, len(members)], "pairs": [ready, len(pairs)],
                "message": f"Round {rnd.number} of generation {rnd.generation + 1} is being rendered: {what}."}

    def pair_file(self, name: str) -> Path:
        """The open round's pair video named `gNNN-rR-mM.mp4` (by id, never a path from the request)."""
        with self.lock:
            run, pairs = self.fresh(), self.pairs()
            rnd = run.state.open_round
            for number, path in pairs.items():
                if name == f"{match_name(rnd.generation, rnd.number, number)}.mp4":
                    if not path.is_file():
                        raise Refused(404, f"{name} is not rendered yet")
                    return path
        raise Refused(404, f"{name}: no such video in the open round")

    # ------------------------------------------------------------------ votes
    def vote(self, request: VoteRequest) -> cf.Future:
        """Record one checked vote (a changed answer replaces the rater's earlier one). The future gives
        {"recorded", "match"} once the vote is a durable journal line, or raises Refused: 409 when that
        match is no longer open or is decided (nothing recorded), 503/500 when it could not be recorded.
        Votes that arrive together are journalled together, in one event (one append and fsync for all:
        `VoteDesk.record_votes`). Refused 503 at once when the recorder or the steward is gone."""
        gone = self.health()
        if gone:
            raise Refused(503, STOPPED.format(*gone[0]))
        future = cf.Future()
        self._votes.put((request, future))
        return future

    def _recorder(self) -> None:
        """Record batches until stopped. Whatever a batch raises, its votes are answered and the loop goes on."""
        while not self._stop.is_set():
            item = self._votes.get()
            if item is None:
                break
            batch = [item]
            while True:
                try:
                    batch.append(self._votes.get_nowait())
                except queue.Empty:
                    break
            batch = [(r, f) for r, f in (b for b in batch if b is not None) if f.set_running_or_notify_cancel()]
            try:
                self._record(batch)
            except Exception as e:   # a bug of ours: say so on every vote of it and on the operator's page
                self._fail(batch, 500, e)
        for request, future in self._drain():
            _settle(future, error=Refused(503, "the server is stopping: your vote was not recorded; try again"))

    def _drain(self) -> list:
        left = []
        while True:
            try:
                item = self._votes.get_nowait()
            except queue.Empty:
                return left
            if item is not None and item[1].set_running_or_notify_cancel():
                left.append(item)

    def _record(self, batch: list) -> None:
        try:
            with self.lock:
                outcome = self.run.desk.record_votes([r.given for r, _ in batch], source="page")
        except GazeigaError as e:   # the lock timed out, the disk is full: none of the batch was recorded
            self._fail(batch, 503, e)
            return
        except Exception:
            if len(batch) == 1:
                raise
            for one in batch:       # one vote that breaks the batch must not cost the others theirs
                try:
                    self._record([one])
                except Exception as e:
                    self._fail([one], 500, e)
            return
        for (request, future), refusal in zip(batch, outcome):
            if refusal is None:
                self._log_timing(request)
                _settle(future, {"recorded": request.given.answer, "match": request.given.match.number})
            else:
                _settle(future, error=Refused(409, self._closed(request, refusal)))

    def _fail(self, batch: list, status: int, e: Exception) -> None:
        what = f"{type(e).__name__}: {e}"[:300]
        why = what[:120] if isinstance(e, GazeigaError) else "the server failed on it; the operator's page says why"
        if not isinstance(e, GazeigaError):   # a bug of ours: the operator sees it, the rater is told only that
            self.recorder_error = f"{time.strftime('%H:%M:%S')} {what}"
            traceback.print_exception(e, file=sys.stderr)
        for _, future in batch:
            _settle(future, error=Refused(status, f"your vote was not recorded ({why}); try again"))

    @staticmethod
    def _closed(request: VoteRequest, refusal: Refusal) -> str:
        g = request.given
        return (f"match {g.match.number} of generation {g.generation + 1} round {g.match.round} {refusal.value}: "
                "your answer was not recorded; the page shows what needs your vote next")

    def _log_timing(self, request: VoteRequest) -> None:
        g = request.given
        line = json.dumps({"rater": g.rater, "generation": g.generation, "round": g.match.round,
                           "match": g.match.number, "seconds": request.seconds})
        try:
            with open(self.dir / "serve" / TIMINGS, "a", encoding="utf-8") as f:
                f.write(line + "\n")
        except OSError:
            pass   # the timings are the panel's estimate, never a vote: losing one is harmless

    def rater_parts(self, rater: str) -> tuple:
        """(phase, the open round as ballots show it or None, `rater`'s answers on it: match number as
        text -> (vote, comment)), read together under the lock."""
        with self.lock:
            phase = self._phase()
            if phase["phase"] != "open":
                return phase, None, {}
            run = self.fresh()
            mine = {str(v.match): (v.vote, v.comment) for v in run.state.open_round.votes if v.rater == rater}
            # the matches the run wants from this rater (an auto quorum leaves out the decided), and
            # those they answered already, to change an answer
            numbers = {*run.matches_to_vote(rater), *map(int, mine)}
            return phase, run.open_round(numbers), mine

    # ------------------------------------------------------------------ the steward
    def start(self) -> None:
        self._steward_thread = threading.Thread(target=self._steward, name="gazeiga-steward", daemon=True)
        self._steward_thread.start()

    def stop(self) -> None:
        """Stop the steward, the recorder (votes still queued are answered 503) and the advance worker."""
        self._stop.set()
        self._votes.put(None)
        if self.worker is not None and self.worker.poll() is None:
            os.killpg(self.worker.pid, signal.SIGTERM)   # its group: the renders too (it leads its session)
            try:
                self.worker.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.worker.pid, signal.SIGKILL)

    def _steward(self) -> None:
        while not self._stop.wait(CHECK_EVERY_S):
            try:
                self._check()
            except Exception as e:   # a bad journal written by another command: say so, keep serving
                self.worker_error = f"{type(e).__name__}: {e}"

    def _check(self) -> None:
        if self.worker is not None:
            if self.worker.poll() is None:
                return
            if self.worker.returncode != 0:
                self.worker_error = _last_line(self.dir / "serve" / "worker.log")
                self._retry_at = time.monotonic() + RETRY_AFTER_S
            else:
                self.worker_error = ""
            self.worker = None
        if time.monotonic() < self._retry_at:
            return
        with self.lock:
            due = self._due()
        if due:
            self._start_worker()

    def _due(self) -> bool:
        """A step or a render is due: the open round has its quorum, no round is open, or its pairs are missing."""
        run = self.fresh()
        if run.state.finished:
            return False
        if run.state.open_round is None or not run.missing_quorum():
            return True
        return not all(p.exists() for p in self.pairs().values())

    def _start_worker(self) -> None:
        command = [sys.executable, "-m", "gazeiga.serve.worker", str(self.dir), str(os.getpid())]
        if self.workers:
            command.append(str(self.workers))
        log = open(self.dir / "serve" / "worker.log", "ab")
        try:
            self.worker = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                           start_new_session=True)
        finally:
            log.close()

    @property
    def busy(self) -> bool:
        return self.worker is not None and self.worker.poll() is None


def _last_line(path: Path) -> str:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    except OSError:
        return "the advance worker failed"
    return lines[-1] if lines else "the advance worker failed"


def _settle(future: cf.Future, result=None, error: Exception | None = None) -> None:
    """Answer a vote's future once (one already answered, or given up by its request, is left as it is)."""
    try:
        if error is not None:
            future.set_exception(error)
        else:
            future.set_result(result)
    except cf.InvalidStateError:
        pass
