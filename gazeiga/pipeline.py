"""The review pipeline over a run directory: new, render, ballot, ingest, vote, advance, status.

Every mutation takes the run lock, re-reads the journal, decides, appends events, then derives files
(population.json, ballots, clips, pairs) that can always be re-derived from the journal. `advance`
is a resumable state machine: killed anywhere, running it again finishes the same step the same way,
because every random draw comes from `rng_for(seed, generation, purpose, ...)`.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from gazeiga import ballot, evolution, iga
from gazeiga.errors import BallotError, RunError
from gazeiga.fsio import atomic_write_text, partial_path, sweep_partials
from gazeiga.genome import Genome, GenomeSpace
from gazeiga.scene import Scene, load_scene
from gazeiga.seeding import rng_for
from gazeiga.store import RunState, append_event, apply_event, load_state, locked

SCENE_COPY = "scene.toml"
VOTE_KEYS = {"1": "A-1", "2": "A-2", "3": "B-2", "4": "B-1"}


@dataclass(frozen=True)
class RunOptions:
    """How `gazeiga new` sets up a run; `engine` holds population, generations and the GA constants."""

    seed: int = 0
    quorum: int = 1
    width: int = 480
    height: int = 360
    fps: int = 30
    inset: bool = True
    engine: iga.IGAConfig = iga.IGAConfig()


def _engine_config(config: dict) -> iga.IGAConfig:
    return iga.IGAConfig(**{f.name: config[f.name] for f in fields(iga.IGAConfig)})


def _toml_value(v) -> str:
    return json.dumps(v) if isinstance(v, str) else str(v).lower() if isinstance(v, bool) else repr(v)


class Run:
    """A run directory. Cheap to construct; every method re-reads what it needs."""

    def __init__(self, run_dir: str | Path):
        self.dir = Path(run_dir)
        self._reload()
        self.scene: Scene = load_scene(self.dir / SCENE_COPY)
        if self.scene.digest != self.config["scene_digest"]:
            raise RunError(f"{self.dir / SCENE_COPY}: the run's scene copy was changed after the run was "
                           f"created; restore it (sha256 {self.config['scene_digest'][:12]}...) or start a new run")
        self.space = GenomeSpace.from_scene(self.scene)
        self.iga = _engine_config(self.config).validate()

    def _reload(self) -> None:
        """Read the journal again (a mutation does this once it holds the lock)."""
        self.warnings = []  # e.g. a torn last journal line, left out until a mutation sets it aside
        self.state = load_state(self.dir, self.warnings)
        self.config = self.state.config

    # ------------------------------------------------------------------ creating
    @classmethod
    def create(cls, run_dir: str | Path, scene_path: str | Path, options: RunOptions,
               seed_genomes: tuple = ()) -> "Run":
        """Make the run directory with generation 0 and round 1 open (no rendering)."""
        run_dir = Path(run_dir)
        if run_dir.exists() and any(run_dir.iterdir()):
            raise RunError(f"{run_dir}: already exists and is not empty; choose a new run directory")
        scene = load_scene(scene_path)
        space = GenomeSpace.from_scene(scene)
        config = {"run": run_dir.name, "scene_source": str(scene_path), "scene_digest": scene.digest,
                  **{k: v for k, v in asdict(options).items() if k != "engine"}, **asdict(options.engine)}
        try:
            options.engine.validate()
        except ValueError as e:
            raise RunError(f"invalid run settings: {e}") from None
        if options.quorum < 1:
            raise RunError("--quorum must be at least 1")
        population = options.engine.population
        if len(seed_genomes) > population:
            raise RunError(f"{len(seed_genomes)} seed genomes but the population is {population}")
        # Build in a hidden sibling folder and rename: a killed `new` leaves no half-made run.
        tmp = partial_path(run_dir)
        tmp.mkdir(parents=True)
        shutil.copyfile(scene_path, tmp / SCENE_COPY)
        atomic_write_text(tmp / "run.toml", "".join(f"{k} = {_toml_value(v)}\n" for k, v in config.items()))
        (tmp / "journal.jsonl").touch()
        append_event(tmp, "created", {"config": config}, 1)
        members = evolution.generation_zero(space, population, options.seed, seed_genomes)
        append_event(tmp, "generation", {"generation": 0, "individuals": [m.to_json() for m in members]}, 2)
        first = evolution.first_matches(options.seed, 0, members)
        append_event(tmp, "round_opened", _round_event(0, 1, first), 3)
        if run_dir.exists():
            run_dir.rmdir()
        tmp.rename(run_dir)
        run = cls(run_dir)
        run.write_derived()
        return run

    # ------------------------------------------------------------------ reading
    @property
    def settings(self):
        from gazeiga.render import RenderSettings  # no GL import: RenderSettings is plain data

        c = self.config
        return RenderSettings(width=c["width"], height=c["height"], fps=c["fps"], inset=c["inset"])

    def genome(self, ident: int) -> Genome:
        ind = self.state.individual(ident)
        return self.space.decode(ind.target, np.array(ind.u))

    def clip_path(self, ident: int) -> Path:
        from gazeiga import farm

        return self.dir / "clips" / farm.clip_name(self.scene, self.genome(ident), self.settings)

    @staticmethod
    def match_name(generation: int, rnd: int, match: int) -> str:
        return f"g{generation:03d}-r{rnd}-m{match}"

    def pair_path(self, generation: int, rnd: int, match: int) -> Path:
        return self.dir / "pairs" / f"{self.match_name(generation, rnd, match)}.mp4"

    def open_round(self) -> ballot.OpenRound:
        rnd = self.state.open_round
        if rnd is None:
            raise RunError(f"{self.dir}: {self._no_open_round_reason()}")
        return ballot.OpenRound(self.config["run"], rnd.generation, rnd.number, {
            m: ballot.MatchRef(rnd.generation, rnd.number, m, a, b,
                               str(self.pair_path(rnd.generation, rnd.number, m).relative_to(self.dir)))
            for m, (a, b) in rnd.matches.items()})

    def _no_open_round_reason(self) -> str:
        if self.state.finished:
            return "the run is finished; see its export/ folder (or `gazeiga export`)"
        return "no round is open; run `gazeiga advance` to open the next one"

    def fitness(self, generation: int) -> dict:
        """id -> fitness of a fully rated generation (paper eq. 2-3), else {}."""
        gen = self.state.generations[generation]
        if not gen.complete:
            return {}
        return iga.tournament_fitness(_results(gen), self.iga)

    def best(self) -> tuple | None:
        """(generation, id) of the champion of the latest fully rated generation."""
        for gen in reversed(self.state.generations):
            if gen.complete:
                return gen.number, gen.champion
        return None

    # ------------------------------------------------------------------ derived files
    def write_derived(self) -> list:
        """population.json of the current generation and the blank ballot of the open round."""
        gen = self.state.current
        fitness = self.fitness(gen.number)
        people = [{"id": i, "source": ind.source, "parents": ind.parents, "fitness": fitness.get(i),
                   "genome": self.genome(i).to_dict()} for i, ind in gen.individuals.items()]
        folder = self.dir / f"gen-{gen.number:03d}"
        atomic_write_text(folder / "population.json", json.dumps(people, indent=1) + "\n")
        written = [folder / "population.json"]
        if self.state.open_round is not None:
            open_round = self.open_round()
            path = self.dir / "ballots" / f"g{open_round.generation:03d}-r{open_round.round}.csv"
            ballot.write_ballot(path, open_round)
            written.append(path)
        return written

    # ------------------------------------------------------------------ rendering
    def clip_jobs(self, idents) -> list:
        from gazeiga import farm

        return [farm.ClipJob.create(self.scene, self.genome(i), self.settings, self.dir / "clips") for i in idents]

    def render_clips(self, idents, *, workers=None, dask=None, progress=None) -> list:
        from gazeiga import farm

        return farm.render_jobs(self.clip_jobs(idents), workers=workers, dask=dask, progress=progress)

    def render(self, *, workers=None, dask=None, progress=None) -> dict:
        """Render what the open round lacks: clips of the current generation, then its pairs. Idempotent."""
        from gazeiga import video

        rnd = self.state.open_round
        if rnd is None:
            return {"clips": 0, "pairs": 0}
        for folder in ("clips", "pairs"):
            sweep_partials(self.dir / folder)
        # Final names appear only after a verified atomic rename, so an existing clip is a finished one:
        # later rounds (whose clips all exist) go straight to composing pairs, without decoding 8 clips.
        missing = [i for i in self.state.current.individuals if not self.clip_path(i).exists()]
        outcomes = self.render_clips(missing, workers=workers, dask=dask, progress=progress) if missing else []
        pairs, fps = 0, self.config["fps"]
        clips = video.VideoInfo(self.scene.n_frames(fps), self.config["width"], self.config["height"], fps)
        for m, (a, b) in sorted(rnd.matches.items()):
            out = self.pair_path(rnd.generation, rnd.number, m)
            if not out.exists():
                video.compose_pair(self.clip_path(a), self.clip_path(b), out, fps=fps, clips=clips,
                                   match_id=self.match_name(rnd.generation, rnd.number, m))
                pairs += 1
        if not self.contact_sheet_path().exists():
            self.write_contact_sheet()
        return {"clips": sum(o.rendered for o in outcomes), "pairs": pairs}

    def contact_sheet_path(self) -> Path:
        return self.dir / f"gen-{self.state.current.number:03d}" / "contact.png"

    def write_contact_sheet(self) -> Path:
        """gen-NNN/contact.png: each individual at the middle of its keeping phase, labelled, for an
        operator who would rather look than read population.json."""
        from gazeiga import video

        fps = self.config["fps"]
        last_frame = self.scene.n_frames(fps) - 1
        frames, labels = [], []
        for ident in self.state.current.individuals:
            genome = self.genome(ident)
            wanted = min(int(0.5 * (genome.t_in + genome.t_out) * fps), last_frame)
            frame = next(f for k, f in enumerate(video.iter_frames(self.clip_path(ident))) if k == wanted)
            frames.append(frame.copy())
            labels.append(f"#{ident} {genome.target} t={wanted / fps:.1f}s")
        return video.contact_sheet(frames, self.contact_sheet_path(), labels=labels)

    def pending_commands(self) -> list:
        """Shell lines that render the open round's missing clips (for OpenCue, Deadline, SLURM...)."""
        from gazeiga import farm

        if self.state.open_round is None:
            return []
        return farm.pending_commands(self.clip_jobs(list(self.state.current.individuals)))

    # ------------------------------------------------------------------ status
    def status(self) -> dict:
        """Everything `gazeiga status --json` prints."""
        state, gen = self.state, self.state.current
        rnd = state.open_round
        fitness = self.fitness(gen.number)
        votes = self.votes_by_match()
        best = self.best()
        return {
            "run": self.config["run"], "dir": str(self.dir), "finished": bool(state.finished),
            "generation": gen.number, "generations": self.iga.generations,
            "round": rnd.number if rnd else None, "quorum": self.config["quorum"],
            "matches": [{"match": ref.match, "a": ref.a, "b": ref.b, "video": ref.video,
                         "video_ready": (self.dir / ref.video).exists(), "votes": len(votes[ref.match]),
                         "raters": sorted({v.rater for v in votes[ref.match]})}
                        for _, ref in sorted(self.open_round().matches.items())] if rnd else [],
            "individuals": [{"id": i, "target": genome["target"], "genome": genome, "fitness": fitness.get(i),
                             "source": ind.source}
                            for i, ind in gen.individuals.items() for genome in [self.genome(i).to_dict()]],
            "best_so_far": None if best is None else {"generation": best[0], "id": best[1],
                                                      "genome": self.genome(best[1]).to_dict()},
            "summary": summary_of(state),
        }

    # ------------------------------------------------------------------ votes
    def ingest(self, paths: list, *, replace: bool = False, default_rater: str | None = None) -> dict:
        """Validate every file whole, then record their new votes. Nothing is recorded if any is bad."""
        with locked(self.dir) as notices:
            self._reload()
            open_round = self.open_round()
            existing = list(self.state.open_round.votes)
            batches, unchanged = [], 0
            for path in paths:
                data = Path(path).read_bytes() if Path(path).is_file() else None
                new = ballot.parse_votes(path, open_round, default_rater=default_rater)
                digest = hashlib.sha256(data).hexdigest() if data is not None else ""
                existing, added, same = ballot.merge_votes(existing, new, replace=replace)
                unchanged += same
                if added:
                    batches.append((Path(path).name, digest, existing[len(existing) - added:]))
            for name, digest, votes in batches:
                self._append("votes", {"generation": open_round.generation, "round": open_round.round,
                                       "file": name, "sha256": digest, "votes": [_vote_json(v) for v in votes]})
        return {"added": sum(len(b[2]) for b in batches), "unchanged": unchanged, "notices": notices}

    def record_vote(self, rater: str, match: int, answer: str, comment: str = "") -> None:
        """One interactive vote (`gazeiga vote`); a changed answer replaces the rater's earlier one."""
        if answer not in ballot.VOTES:
            raise BallotError(f"vote {answer!r} is not one of {', '.join(ballot.VOTES)}")
        with locked(self.dir):
            self._reload()
            rnd = self.state.open_round
            if rnd is None or match not in rnd.matches:
                raise RunError(f"{self.dir}: match {match} is not open")
            self._append("votes", {"generation": rnd.generation, "round": rnd.number, "file": "", "sha256": "",
                                   "votes": [{"match": match, "rater": rater, "vote": answer, "comment": comment}]})

    def votes_by_match(self) -> dict:
        rnd = self.state.open_round
        out = {m: [] for m in (rnd.matches if rnd else {})}
        for v in (rnd.votes if rnd else []):
            out[v.match].append(v)
        return out

    def missing_quorum(self) -> list:
        q = self.config["quorum"]
        return [m for m, votes in self.votes_by_match().items() if len({v.rater for v in votes}) < q]

    # ------------------------------------------------------------------ the state machine
    def advance(self) -> list:
        """Take every step that is due: close the open round if it has its quorum, open the next round,
        breed the next generation, or finish the run. Returns what happened, one line per step."""
        steps = []
        with locked(self.dir) as notices:
            steps += notices
            self._reload()
            while (step := self._next_step()) is not None:
                steps.append(step)
        if not steps:
            missing = self.missing_quorum() if self.state.open_round else []
            if missing:
                rnd = self.state.open_round
                steps.append(f"waiting for votes: generation {rnd.generation} round {rnd.number} matches "
                             f"{', '.join(map(str, missing))} have fewer than {self.config['quorum']} "
                             f"vote(s); hand out `gazeiga ballot {self.dir}`")
        self.write_derived()
        return steps

    def _next_step(self) -> str | None:
        state, seed = self.state, self.config["seed"]
        if state.finished:
            return None
        rnd = state.open_round
        gen = state.current
        if rnd is not None:
            if self.missing_quorum():
                return None
            outcomes = [_outcome_json(m, ballot.aggregate(votes, rng_for(seed, gen.number, "tiebreak", rnd.number, m)))
                        for m, votes in sorted(self.votes_by_match().items())]
            self._append("round_closed", {"generation": gen.number, "round": rnd.number, "outcomes": outcomes})
            return f"closed generation {gen.number} round {rnd.number}"
        if not gen.rounds:  # a bred generation (or a crash right after breeding): open its round 1
            first = evolution.first_matches(seed, gen.number, list(gen.individuals.values()))
            self._append("round_opened", _round_event(gen.number, 1, first))
            return f"opened generation {gen.number} round 1"
        last = gen.rounds[-1]
        if len(last.matches) > 1:
            matches = evolution.next_matches(seed, gen.number, _results_of(last))
            self._append("round_opened", _round_event(gen.number, last.number + 1, matches))
            return f"opened generation {gen.number} round {last.number + 1}"
        if gen.number + 1 < self.iga.generations:
            self._breed(gen)
            return f"bred generation {gen.number + 1}"
        winner = gen.champion
        self._append("finished", {"generation": gen.number, "best": winner})
        return f"finished: the champion of generation {gen.number} is individual {winner}"

    def _breed(self, gen) -> None:
        next_id = 1 + max(i for generation in self.state.generations for i in generation.individuals)
        members = evolution.next_generation(self.space, self.iga, self.config["seed"], gen.number + 1,
                                            list(gen.individuals.values()), self.fitness(gen.number), next_id)
        self._append("generation", {"generation": gen.number + 1, "individuals": [m.to_json() for m in members]})

    def _append(self, kind: str, data: dict) -> None:
        """Journal one event (the caller holds the lock) and fold it into the state, which stays current."""
        apply_event(self.state, append_event(self.dir, kind, data, self.state.n_events + 1))


def _round_event(generation: int, rnd: int, matches: list) -> dict:
    """Match numbers are 1-based in files and ballots (iga.Match.index is 0-based)."""
    return {"generation": generation, "round": rnd,
            "matches": [{"match": m.index + 1, "a": m.left, "b": m.right} for m in matches]}


def _vote_json(v: ballot.Vote) -> dict:
    return {"match": v.match, "rater": v.rater, "vote": v.vote, "comment": v.comment}


def _outcome_json(match: int, o: ballot.MatchOutcome) -> dict:
    return {"match": match, "winner": o.winner, "loser": o.loser, "clearly": o.clearly, "mean": o.mean,
            "n_votes": o.n_votes, "tie_broken": o.tie_broken}


def _results_of(rnd) -> list:
    return [iga.Result(iga.Match(rnd.number, m - 1, *rnd.matches[m]), o.winner, o.loser, bool(o.clearly))
            for m, o in sorted(rnd.outcomes.items())]


def _results(gen) -> list:
    return [r for rnd in gen.rounds for r in _results_of(rnd)]


def summary_of(state: RunState) -> str:
    rnd = state.open_round
    if state.finished:
        return f"finished after generation {state.finished['generation']}"
    if rnd is None:
        return f"generation {state.current.number}: round closed, run `gazeiga advance`"
    return f"generation {rnd.generation} round {rnd.number}: {len(rnd.matches)} match(es) open"
