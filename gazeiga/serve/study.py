"""The study as the server runs it: one `Run` kept current (re-read when the journal grows, whoever
wrote to it: this server, `gazeiga vote`, `ingest`), the phase a rater's page shows, votes recorded at
once, and the advance worker: when every match of the open round has its quorum (or the round's pairs
are missing, after a crash), one worker process runs the library's `advance_and_render`, which closes
the round, breeds, exports after the last generation and renders the next round on the farm. A vote
never waits for it: the worker holds the run's lock only while it journals a step, never while it
renders.

The worker is a process of its own group that kills its group (its render processes too) when the
server is gone, so a killed server leaves nothing running; killed anywhere, the next worker finishes
the same step the same way (`Run.advance` and the renders are resumable, files appear by rename)."""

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
from pathlib import Path

from gazeiga.ga.tournament import Match
from gazeiga.ga.votes import VOTES
from gazeiga.review.layout import match_name
from gazeiga.review.run import Run

CHECK_EVERY_S = 0.3        # how often the steward looks whether a step is due
RETRY_AFTER_S = 5.0        # after a worker that failed
TIMINGS = "timings.jsonl"  # RUN/serve/: seconds each served vote took the rater (the panel's, not the journal's)


class Refused(Exception):
    """A request that changes nothing: an HTTP status (4xx) and a short reason for the rater."""

    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


class Study:
    """The served run. Every use of `run` holds `lock` (request threads and the steward share it)."""

    def __init__(self, run_dir: str | Path, workers: int | None = None):
        self.run = Run(run_dir)
        self.dir = self.run.dir
        self.workers = workers
        self.lock = threading.Lock()
        self.worker: subprocess.Popen | None = None
        self.worker_error = ""          # the last failed worker's last line, for the operator
        self._retry_at = 0.0
        self._seen = self._journal_stamp()
        self._pairs: tuple | None = None  # (n_events, {match: pair path}) of the open round
        self._stop = threading.Event()
        self._votes = queue.Queue()
        threading.Thread(target=self._recorder, name="gazeiga-votes", daemon=True).start()

    # ------------------------------------------------------------------ keeping current
    def _journal_stamp(self) -> tuple:
        st = os.stat(self.run.layout.journal)
        return st.st_size, st.st_mtime_ns

    def fresh(self) -> Run:
        """The run, re-read if its journal changed since (the caller holds `lock`)."""
        stamp = self._journal_stamp()
        if stamp != self._seen:
            self.run.reload()
            self._seen = stamp
        return self.run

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
    def vote(self, rater: str, body: dict) -> cf.Future:
        """Record one answer of `rater` (a checked body: generation, round, match, a, b, vote, comment,
        seconds) for the match they were shown; a changed answer replaces their earlier one. The future
        gives {"recorded", "match"} once the vote is a durable journal line, or raises Refused (409,
        nothing recorded) when that match is no longer open. Votes that arrive together are journalled
        together, in one event (one append and fsync for all: `Run.record_votes`)."""
        future = cf.Future()
        self._votes.put((rater, body, future))
        return future

    def _recorder(self) -> None:
        while True:
            batch = [self._votes.get()]
            while True:
                try:
                    batch.append(self._votes.get_nowait())
                except queue.Empty:
                    break
            self._record(batch)

    def _record(self, batch: list) -> None:
        given = [(rater, b["match"], b["vote"], b["comment"], (b["generation"], Match(b["round"], b["match"], b["a"],
                                                                                       b["b"])))
                 for rater, b, _ in batch]
        try:
            with self.lock:
                outcome = self.run.record_votes(given, source="page")
                self._seen = self._journal_stamp()
        except Exception as e:   # the lock timed out, the disk is full: none of the batch was recorded
            for _, _, future in batch:
                future.set_exception(Refused(503, f"the vote was not recorded ({type(e).__name__}); try again"))
            return
        for (rater, body, future), refused in zip(batch, outcome):
            if refused is None:
                self._log_timing(rater, body)
                future.set_result({"recorded": body["vote"], "match": body["match"]})
            else:
                why = "is decided already" if "decided" in refused else "is closed"
                future.set_exception(Refused(409, self._closed(body, why)))

    @staticmethod
    def _closed(body: dict, why: str = "is closed") -> str:
        return (f"match {body['match']} of generation {body['generation'] + 1} round {body['round']} {why}: "
                "your answer was not recorded; the page shows what needs your vote next")

    def _log_timing(self, rater: str, body: dict) -> None:
        line = json.dumps({"rater": rater, "generation": body["generation"], "round": body["round"],
                           "match": body["match"], "seconds": body["seconds"]})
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
        threading.Thread(target=self._steward, name="gazeiga-steward", daemon=True).start()

    def stop(self) -> None:
        self._stop.set()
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


def check_vote_body(data) -> dict:
    """A vote request's JSON, checked field by field: Refused(400) names the first bad field."""
    if not isinstance(data, dict):
        raise Refused(400, "the body must be a JSON object")
    allowed = {"generation", "round", "match", "a", "b", "vote", "comment", "seconds", "rater"}
    extra = sorted(set(data) - allowed)
    if extra:
        raise Refused(400, f"unknown field {extra[0]!r}")
    for key in ("generation", "round", "match", "a", "b"):
        value = data.get(key)
        if not (isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 10**6):
            raise Refused(400, f"field {key}: must be a whole number >= 0")
    if data.get("vote") not in VOTES:
        raise Refused(400, f"field vote: must be one of {', '.join(VOTES)}")
    comment = data.get("comment", "")
    if not isinstance(comment, str) or len(comment) > 500 or any(ord(c) < 32 and c not in "\t\n" for c in comment):
        raise Refused(400, "field comment: must be text of at most 500 characters")
    seconds = data.get("seconds", 0)
    if not (isinstance(seconds, (int, float)) and not isinstance(seconds, bool) and 0 <= seconds < 86400):
        raise Refused(400, "field seconds: must be a number of seconds >= 0")
    return {**data, "comment": comment, "seconds": float(seconds)}
