"""The character corpus of `bench_characters.py`: real glTF/VRM characters from public repositories, each
with where it came from (repository, commit, path) and its licence. Nothing here downloads (CI has no
network): a file is copied from a local git mirror of its repository (a bare clone, `--mirror DIR` holding
`owner+name/repo`, as `git clone --bare https://github.com/owner/name DIR/owner+name/repo` makes), or the
line to get it is printed. Everything lands in benchmarks/characters/ (git-ignored: most licences here are
not CC0/CC-BY, and only those may be committed); the bundled files are read where they are.

    .venv/bin/python benchmarks/fetch_characters.py [--mirror /work/.mirror]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "benchmarks" / "characters"


@dataclass(frozen=True)
class Entry:
    """One character: `name` (the file's name in FOLDER, without suffix), `source` (who made it, with what),
    `repo` ("owner/name", "" for a file of this repository), `commit`, `path` in it, `licence`, `beside`:
    the files it names (images), relative to its folder."""

    name: str
    source: str
    repo: str
    commit: str
    path: str
    licence: str
    beside: tuple = ()

    @property
    def file(self) -> Path:
        return ROOT / self.path if not self.repo else FOLDER / f"{self.name}{Path(self.path).suffix}"

    @property
    def url(self) -> str:
        return f"https://github.com/{self.repo}/raw/{self.commit}/{self.path}" if self.repo else self.path


Q = ("trebeljahr/quaternius-showcase", "eab2e43a7e688dad1cc6be764c1c4ba593e1961c")
CORPUS = (
    Entry("robot-expressive", "three.js examples (Tomas Laulhe, Quaternius; Blender)", "", "",
          "scenes/characters/RobotExpressive.glb", "CC0 1.0"),
    Entry("kenney-platformer", "Kenney platformer kit (rigid parts, node animation)", "", "",
          "tests/data/characters/kenney-platformer-character.glb", "CC0 1.0"),
    *(Entry(f"quaternius-men-{n.lower()}", "Quaternius modular men (Blender)", *Q, f"public/glb/modular_men/{n}.glb",
            "CC0 1.0 (Quaternius)") for n in ("Adventurer", "Casual", "Suit", "Swat", "King")),
    *(Entry(f"quaternius-women-{n.lower()}", "Quaternius modular women (Blender)", *Q,
            f"public/glb/modular_women/{n}.glb", "CC0 1.0 (Quaternius)") for n in ("Witch", "Soldier", "Formal")),
    Entry("quaternius-platformer", "Quaternius platformer game pack", *Q, "public/glb/platformer_game_pack/Character.glb",
          "CC0 1.0 (Quaternius)"),
    Entry("quaternius-humanoid-rig", "Quaternius platformer game pack (humanoid rig)", *Q,
          "public/glb/platformer_game_pack/Character_HumanoidRig.glb", "CC0 1.0 (Quaternius)"),
    Entry("quaternius-knight", "Quaternius single knight pack", *Q, "public/glb/single_knight_pack/KnightCharacter.glb",
          "CC0 1.0 (Quaternius)"),
    Entry("quaternius-mech-george", "Quaternius mech pack", *Q, "public/glb/mech_pack/George.glb",
          "CC0 1.0 (Quaternius)"),
    Entry("kaykit-mannequin", "KayKit character animations (Kay Lousberg)", "sketchpunklabs/kaykit_char",
          "c1a21d20b1e75a899bf854fca4dc8ec6270a73df", "res/anim/Med_General.glb", "CC0 1.0"),
    Entry("godette-vrm", "Godot VRM sample (VRM 0.x; SirRichard94, Lyuma)", "V-Sekai/godot-vrm",
          "9fae4049f20954e70d9d7de6f3ed2695a6870e04", "vrm_samples/Godette_vrm_v4.vrm", "CC-BY 3.0"),
    Entry("mixamo-xbot", "Mixamo X Bot (through a converter)", "runxaway/models",
          "50737ac393cbefa82b2def7f27a03553e6cedbf4", "Xbot.glb", "Mixamo terms (not redistributable here)"),
    Entry("mixamo-ely", "Mixamo Ely (through a converter)", "runxaway/models",
          "50737ac393cbefa82b2def7f27a03553e6cedbf4", "Ely.glb", "Mixamo terms (not redistributable here)"),
    Entry("mixamo-mannequin", "Mixamo-rigged mannequin", "runxaway/models",
          "50737ac393cbefa82b2def7f27a03553e6cedbf4", "Mannequin.glb", "unknown (none given)"),
    Entry("gdquest-sophia", "GDQuest Sophia (Godot demo)", "floppyhammer/godot-vrm-demo",
          "792266f77e04ac5bfa6763a49bf44532aac4922c", "godot/models/sophia/sophia.glb", "unknown (none given)"),
    Entry("rpm-male-standing", "Ready Player Me avatar (visage docs)", "readyplayerme/visage",
          "5a6607fd4b126c9af7d00aef3a0d6b73f298dd27", "public/male-pose-standing.glb", "Ready Player Me terms"),
    Entry("rpm-female-standing", "Ready Player Me avatar (visage docs)", "readyplayerme/visage",
          "44b10516a24354a1606e957b8c6702cfbcf911c6", "public/female-pose-standing.glb", "Ready Player Me terms"),
)


def fetch(entry: Entry, mirror: Path) -> str:
    """Copy one file from its repository's bare mirror into FOLDER; what happened, as a line."""
    if not entry.repo or entry.file.exists():
        return f"have    {entry.file.relative_to(ROOT)}"
    git = mirror / entry.repo.replace("/", "+") / "repo"
    if not git.is_dir():
        return f"missing {entry.name}: no mirror {git}; get it with: curl -L -o {entry.file} {entry.url}"
    data = _show(git, entry.commit, entry.path)
    if data is None:
        return f"missing {entry.name}: not in {git}; get it with: curl -L -o {entry.file} {entry.url}"
    for name in entry.beside:
        extra = _show(git, entry.commit, str(Path(entry.path).parent / name))
        if extra is not None:
            (FOLDER / name).parent.mkdir(parents=True, exist_ok=True)
            (FOLDER / name).write_bytes(extra)
    FOLDER.mkdir(exist_ok=True)
    entry.file.write_bytes(data)
    return f"fetched {entry.file.relative_to(ROOT)} ({len(data) / 1e6:.2f} MB, {entry.licence})"


def _show(git: Path, commit: str, path: str) -> bytes | None:
    """A file's bytes at a commit of a bare mirror; None when absent (snapshots leave out files of 4 MiB
    and more) or a Git LFS pointer."""
    done = subprocess.run(["git", f"--git-dir={git}", "show", f"{commit}:{path}"], capture_output=True)
    return done.stdout if done.returncode == 0 and len(done.stdout) >= 1000 else None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mirror", type=Path, default=Path("/work/.mirror"), help="folder of bare git mirrors")
    args = parser.parse_args(argv)
    for entry in CORPUS:
        print(fetch(entry, args.mirror))
    return 0


if __name__ == "__main__":
    sys.exit(main())
