"""The run directory: an append-only journal (the source of truth), a lock, and the state it replays to.

Each journal line is one JSON event with a sequence number and a CRC-32 of its canonical form, so a
truncated or corrupted line is detected and reported with its line number. Events carry no clock
time: replaying the same decisions gives the same bytes, which is how kill-and-resume is tested.
A torn LAST line (a write interrupted by a crash) is moved aside to `journal.torn-<n>.jsonl` and
reported when the next mutation takes the lock; a bad line anywhere else stops the command.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from gazeiga.ballot import MatchOutcome, Vote
from gazeiga.errors import RunError
from gazeiga.fsio import append_line_durably, fsync_dir

JOURNAL = "journal.jsonl"
LOCK = "run.lock"
LOCK_TIMEOUT_S = 120.0


def _canonical(event: dict) -> str:
    return json.dumps(event, sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def encode_event(seq: int, kind: str, data: dict) -> str:
    body = {"seq": seq, "event": kind, **data}
    return _canonical({**body, "crc": f"{zlib.crc32(_canonical(body).encode()):08x}"})


def decode_line(text: str, where: str) -> dict:
    try:
        event = json.loads(text)
        crc = event.pop("crc")
    except (json.JSONDecodeError, AttributeError, KeyError, TypeError):
        raise RunError(f"{where}: corrupted journal line (not a complete event); restore the run from a "
                       f"backup or ask for help: nothing after this line can be trusted") from None
    if f"{zlib.crc32(_canonical(event).encode()):08x}" != crc:
        raise RunError(f"{where}: journal line fails its checksum (the file was edited or damaged); "
                       f"restore the run from a backup")
    return event


def read_journal(run_dir: Path, warnings: list | None = None) -> list:
    """Every event, in order. RunError names a bad line. A torn LAST line (an interrupted append) is an
    error too, unless `warnings` is given: then it is left out and a warning is added to the list."""
    path = Path(run_dir) / JOURNAL
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise RunError(f"{run_dir}: not a gazeiga run (no {JOURNAL}); create one with `gazeiga new`") from None
    lines = raw.split(b"\n")
    if lines[-1]:
        message = f"{path}:{len(lines)}: the last journal line is incomplete (an interrupted write)"
        if warnings is None:
            raise RunError(f"{message}; run any command that changes the run (e.g. `gazeiga advance`) "
                           f"to set it aside")
        warnings.append(f"{message}: ignored; the next change to the run sets it aside")
    events = []
    for number, line in enumerate(lines[:-1], start=1):
        event = decode_line(line.decode("utf-8", "replace"), f"{path}:{number}")
        if event.get("seq") != number:
            raise RunError(f"{path}:{number}: journal sequence number {event.get('seq')} where {number} "
                           f"was expected (lines were lost or reordered); restore the run from a backup")
        events.append(event)
    return events


def _set_aside_torn_line(run_dir: Path) -> str | None:
    """Called under the lock: move an incomplete last line to journal.torn-<n>.jsonl. Returns a notice."""
    path = run_dir / JOURNAL
    raw = path.read_bytes()
    if not raw or raw.endswith(b"\n"):
        return None
    keep = raw[: raw.rfind(b"\n") + 1]
    n = keep.count(b"\n") + 1
    aside = run_dir / f"journal.torn-{n}.jsonl"
    aside.write_bytes(raw[len(keep):])
    with open(path, "rb+") as f:
        f.truncate(len(keep))
        os.fsync(f.fileno())
    fsync_dir(run_dir)
    return f"{path}:{n}: set aside an interrupted journal write in {aside.name}"


@contextlib.contextmanager
def locked(run_dir: Path, timeout_s: float = LOCK_TIMEOUT_S) -> Iterator[list]:
    """Hold the run's lock (flock: released even on kill -9). Yields a list of notices for the user."""
    run_dir = Path(run_dir)
    if not (run_dir / JOURNAL).exists():
        raise RunError(f"{run_dir}: not a gazeiga run (no {JOURNAL}); create one with `gazeiga new`")
    with open(run_dir / LOCK, "a+") as f:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise RunError(f"{run_dir}: another gazeiga command has held the run's lock for "
                                   f"{timeout_s:.0f} s; wait for it to finish and try again") from None
                time.sleep(0.05)
        try:
            notice = _set_aside_torn_line(run_dir)
            yield [notice] if notice else []
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def append_event(run_dir: Path, kind: str, data: dict, seq: int) -> dict:
    """Append one event (the caller holds the lock and passes the next sequence number)."""
    append_line_durably(Path(run_dir) / JOURNAL, encode_event(seq, kind, data))
    return {"seq": seq, "event": kind, **data}


# ---------------------------------------------------------------------------------------------
# State replayed from the events


@dataclass
class Individual:
    id: int
    target: int
    u: list                 # 16 floats in [0, 1] (gazeiga.genome layout)
    source: int | None = None   # id of the elite this one is a copy of
    parents: list | None = None  # ids of the UNDX parents


@dataclass
class Round:
    generation: int
    number: int
    matches: dict            # match index -> (a, b)
    votes: list = field(default_factory=list)      # ballot.Vote
    outcomes: dict | None = None                   # match index -> ballot.MatchOutcome once closed


@dataclass
class Generation:
    number: int
    individuals: dict        # id -> Individual, in bracket order
    rounds: list = field(default_factory=list)

    @property
    def complete(self) -> bool:
        last = self.rounds[-1] if self.rounds else None
        return bool(last and last.outcomes is not None and len(last.matches) == 1)

    @property
    def champion(self) -> int | None:
        """Id of the winner of the final, once the generation is complete."""
        return self.rounds[-1].outcomes[1].winner if self.complete else None


@dataclass
class RunState:
    config: dict
    generations: list = field(default_factory=list)
    finished: dict | None = None
    sources: dict = field(default_factory=dict)   # sha256 of ingested files -> event seq
    n_events: int = 0

    @property
    def current(self) -> Generation:
        return self.generations[-1]

    @property
    def open_round(self) -> Round | None:
        if not self.generations or not self.current.rounds:
            return None
        last = self.current.rounds[-1]
        return last if last.outcomes is None else None

    def individual(self, ident: int) -> Individual:
        for gen in reversed(self.generations):
            if ident in gen.individuals:
                return gen.individuals[ident]
        raise KeyError(ident)


def _vote_from(data: dict, run: str, gen: int, rnd: int, a: int, b: int) -> Vote:
    return Vote(run, gen, rnd, data["match"], a, b, data["rater"], data["vote"], data.get("comment", ""))


def replay(events: list, where: str = JOURNAL) -> RunState:
    """Fold the events into a RunState, checking they follow the run's state machine."""
    if not events or events[0]["event"] != "created":
        raise RunError(f"{where}:1: the journal must start with a 'created' event")
    state = RunState(config=events[0]["config"], n_events=1)
    for ev in events[1:]:
        try:
            apply_event(state, ev)
        except (KeyError, IndexError, TypeError, ValueError, AssertionError) as e:
            raise RunError(f"{where}:{ev.get('seq')}: event {ev.get('event')!r} does not fit the run's "
                           f"history ({type(e).__name__}: {e}); restore the run from a backup") from None
    return state


def apply_event(state: RunState, ev: dict) -> None:
    """Fold one event into `state` (replay, and a mutation keeping its state current after appending)."""
    _apply(state, ev)
    state.n_events += 1


def _apply(state: RunState, ev: dict) -> None:
    kind, run = ev["event"], state.config["run"]
    if kind == "generation":
        if state.generations and not state.current.complete or state.finished:
            raise ValueError("a new generation before the previous one was rated")
        if ev["generation"] != len(state.generations):
            raise ValueError(f"generation {ev['generation']} out of order")
        state.generations.append(Generation(ev["generation"], {
            i["id"]: Individual(i["id"], i["target"], i["u"], i.get("source"), i.get("parents"))
            for i in ev["individuals"]}))
    elif kind == "round_opened":
        gen = state.current
        if ev["generation"] != gen.number or state.open_round or ev["round"] != len(gen.rounds) + 1:
            raise ValueError("a round opened out of order")
        gen.rounds.append(Round(gen.number, ev["round"], {m["match"]: (m["a"], m["b"]) for m in ev["matches"]}))
    elif kind == "votes":
        rnd = state.open_round
        if rnd is None or (ev["generation"], ev["round"]) != (rnd.generation, rnd.number):
            raise ValueError("votes for a round that is not open")
        superseded = {(v["match"], v["rater"]) for v in ev["votes"]}
        rnd.votes = [v for v in rnd.votes if (v.match, v.rater) not in superseded]
        rnd.votes += [_vote_from(v, run, rnd.generation, rnd.number, *rnd.matches[v["match"]]) for v in ev["votes"]]
        if ev.get("sha256"):
            state.sources[ev["sha256"]] = ev["seq"]
    elif kind == "round_closed":
        rnd = state.open_round
        if rnd is None or (ev["generation"], ev["round"]) != (rnd.generation, rnd.number):
            raise ValueError("closing a round that is not open")
        rnd.outcomes = {o["match"]: MatchOutcome(o["winner"], o["loser"], o["clearly"], o["mean"],
                                                 o["n_votes"], o["tie_broken"]) for o in ev["outcomes"]}
    elif kind == "finished":
        if not state.current.complete:
            raise ValueError("finished before the last generation was rated")
        state.finished = {k: v for k, v in ev.items() if k not in ("seq", "event")}
    else:
        raise ValueError(f"unknown event kind {kind!r}")


def load_state(run_dir: Path, warnings: list | None = None) -> RunState:
    return replay(read_journal(Path(run_dir), warnings), str(Path(run_dir) / JOURNAL))
