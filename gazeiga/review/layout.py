"""Where a run keeps what: every path of the run directory, and how clips and pairs are named.

A run directory holds `run.toml` (an informational snapshot of the settings), `scene.toml` (a copy of
the scene), `journal.jsonl` (the source of truth) and files derived from it: `gen-NNN/` (population,
contact sheet), `clips/` (one MP4 per distinct genome and render setting, named by content hash),
`pairs/` (A | B of each match), `ballots/` (a blank ballot of each round), `review/` (browser pages)
and `export/`.

A derived file is named by what it shows, so one left over from another history of the run (a journal
restored from a backup or cut back) is never taken for the current one: a clip by the content hash of
its genome, scene and render settings, a pair by its match and a hash of its two ids and clips.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from gazeiga.anim.genome import Genome
from gazeiga.anim.scene import Scene
from gazeiga.ga.tournament import Match
from gazeiga.render.settings import RenderSettings

JOURNAL = "journal.jsonl"
SCENE_COPY = "scene.toml"
RUN_TOML = "run.toml"


def match_name(generation: int, rnd: int, match: int) -> str:
    """`gNNN-rR-mM`: generation (from 0, three digits), round and match (from 1)."""
    return f"g{generation:03d}-r{rnd}-m{match}"


def pair_name(generation: int, match: Match, clip_a: str, clip_b: str) -> str:
    """`gNNN-rR-mM-<hash>.mp4`: the match, and 8 hex digits of a hash of what its pair shows (ids a and b,
    left and right, and their clip names, which carry the genomes and render settings)."""
    stem = match_name(generation, match.round, match.number)
    shown = f"{stem} a={match.a} b={match.b} {clip_a} {clip_b}"
    return f"{stem}-{hashlib.sha256(shown.encode()).hexdigest()[:8]}.mp4"


def clip_name(scene: Scene, genome: Genome, settings: RenderSettings) -> str:
    """`<content-hash>.mp4`: one file per distinct genome, scene file and render setting."""
    return f"{genome.content_hash(scene.digest, settings.key())}.mp4"


class RunLayout:
    """The paths of one run directory (nothing is created or read here)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.journal = self.root / JOURNAL
        self.scene_copy = self.root / SCENE_COPY
        self.run_toml = self.root / RUN_TOML
        self.clips = self.root / "clips"
        self.pairs = self.root / "pairs"
        self.ballots = self.root / "ballots"
        self.review = self.root / "review"
        self.export = self.root / "export"

    def generation_dir(self, generation: int) -> Path:
        return self.root / f"gen-{generation:03d}"

    def population(self, generation: int) -> Path:
        return self.generation_dir(generation) / "population.json"

    def contact_sheet(self, generation: int) -> Path:
        return self.generation_dir(generation) / "contact.png"

    def clip(self, scene: Scene, genome: Genome, settings: RenderSettings) -> Path:
        return self.clips / clip_name(scene, genome, settings)

    def pair(self, generation: int, match: Match, clip_a: str, clip_b: str) -> Path:
        return self.pairs / pair_name(generation, match, clip_a, clip_b)

    def ballot(self, generation: int, rnd: int) -> Path:
        return self.ballots / f"g{generation:03d}-r{rnd}.csv"

    def relative(self, path: Path) -> str:
        """`path` as the run's files spell it: relative to the run directory, with forward slashes."""
        return Path(path).relative_to(self.root).as_posix()
