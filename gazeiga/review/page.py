"""The review page: a self-contained folder a rater opens in any browser, rates the open round in, and
from which they download a ballot CSV that `gazeiga ingest` takes unchanged.

The folder holds `index.html` (the package's one template, `review_page.html`, with the round's data
embedded as JSON: `file://` pages may not fetch) and the round's pair MP4s beside it, hard-linked
where possible (pairs are only ever replaced by rename, so a link never sees a half-written file),
copied otherwise. It is built under a temp name and renamed into place.

The ballot the page downloads is byte for byte `ballot_csv.ballot_text(open_round, rater, votes)`:
every row's first eight cells (run .. rater) are written here by `ballot_csv.row_text`, in both of
its quoting modes, and the page's script only encodes the vote and comment cells, with the same
`cell_out` formula leads and CSV quoting, and picks the mode the Python writer would.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from gazeiga.errors import BallotError, Need, Option, ReviewError
from gazeiga.formats import ballot_csv
from gazeiga.fsio import atomic_write_text, fsync_dir, partial_path, replace_folder
from gazeiga.ga import votes
from gazeiga.ga.votes import MEANINGS, VOTE_KEYS

TEMPLATE = "review_page.html"
DATA_MARK = "/*GAZEIGA_ROUND_DATA*/"  # where the template takes the round's JSON
PAGE_FORMAT = "gazeiga-review-1"      # names the embedded data's layout; the page checks it
INDEX = "index.html"
_UNSAFE_IN_NAME = re.compile(r"[^\w.-]+")
_EMBEDDED = re.compile(r'<script type="application/json" id="round-data">(.*?)</script>', re.S)


@dataclass(frozen=True)
class ReviewFolder:
    """What `build_review` wrote: the folder, the ballot file name the page saves, and the videos."""

    path: Path
    ballot_name: str
    matches: int
    linked: int   # pair videos hard-linked from the run
    copied: int   # pair videos copied (another file system)


def name_part(text: str, limit: int = 60) -> str:
    """`text` as part of a file name: letters, digits, `.`, `-` and `_` kept, runs of anything else
    (slashes, spaces, quotes) made one `_`; no leading dot (hidden files), at most `limit` characters."""
    return _UNSAFE_IN_NAME.sub("_", text.strip()).lstrip(".")[:limit] or "_"


def folder_name(open_round: ballot_csv.OpenRound, rater: str) -> str:
    """`gNNN-rR-NAME`: the default review folder under RUN/review/."""
    return f"g{open_round.generation:03d}-r{open_round.round}-{name_part(rater)}"


def ballot_name(open_round: ballot_csv.OpenRound, rater: str) -> str:
    """`RUN-gNNN-rR-NAME.csv`: the file the page downloads."""
    return f"{name_part(open_round.name)}-{folder_name(open_round, rater)}.csv"


def check_rater(rater: str) -> str:
    """The rater's name as it goes in the ballot (spaces around it taken off), or ReviewError."""
    try:
        return votes.rater_name(rater)
    except BallotError as e:
        raise ReviewError(*e.parts, ": ", Option("rater"), " NAME") from None


def page_data(open_round: ballot_csv.OpenRound, rater: str) -> dict:
    """Everything the page needs, as embedded in it. Each match carries its row's first eight cells
    already encoded by the ballot writer: `plain` (csv's minimal quoting) and `quoted` (every cell
    quoted, the writer's mode for a row holding a CR, flagged by `cr`)."""
    rows = ballot_csv.ballot_rows(open_round, rater)
    matches = []
    for number, row in zip(sorted(open_round.matches), rows):
        cells = row[:8]
        matches.append({"match": number, "file": Path(open_round.videos[number]).name,
                        "plain": ballot_csv.row_text(cells, quote_all=False)[:-1],
                        "quoted": ballot_csv.row_text(cells, quote_all=True)[:-1],
                        "cr": any("\r" in c for c in cells)})
    return {"format": PAGE_FORMAT, "run": open_round.name, "generation": open_round.generation,
            "round": open_round.round, "rater": rater.strip(), "ballot_name": ballot_name(open_round, rater),
            "storage_key": "gazeiga-review:" + json.dumps([open_round.run, open_round.generation,
                                                           open_round.round, rater.strip()]),
            "header": ballot_csv.row_text(ballot_csv.HEADER),
            "formula_leads": list(ballot_csv.FORMULA_LEADS),
            "answers": [{"key": key, "code": code, "label": MEANINGS[code]} for key, code in VOTE_KEYS.items()],
            "matches": matches}


def embed_json(data: dict) -> str:
    """`data` as JSON that is inert inside a <script> element: ASCII only, and `<`, `>`, `&` written
    as \\u escapes, so neither `</script` nor `<!--` can appear whatever the run or rater names hold."""
    text = json.dumps(data, ensure_ascii=True, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def page_html(data: dict) -> str:
    """index.html: the template with `data` embedded (the template's only substitution)."""
    template = resources.files("gazeiga.review").joinpath(TEMPLATE).read_text(encoding="utf-8")
    if template.count(DATA_MARK) != 1:
        raise RuntimeError(f"{TEMPLATE} must hold {DATA_MARK} exactly once")
    return template.replace(DATA_MARK, embed_json(data))


def embedded_data(index: Path) -> dict | None:
    """The data embedded in a review page written by `page_html`, or None if `index` is not one."""
    try:
        found = _EMBEDDED.search(index.read_text(encoding="utf-8"))
        data = json.loads(found.group(1)) if found else None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) and data.get("format") == PAGE_FORMAT else None


def build_review(run, rater: str, out: str | Path | None = None) -> ReviewFolder:
    """Write the review folder of `rater` for the matches of `run`'s open round that still need that rater's
    vote (`Run.ballot_round`) to `out` (default
    RUN/review/gNNN-rR-NAME) and return what was written. An earlier review folder of the same rater
    there is replaced; anything else in the way is an error, and nothing is changed."""
    rater = check_rater(rater)
    open_round = run.ballot_round(rater)  # only what still needs this rater's vote; RunError if nothing does
    sources = {n: run.dir / open_round.videos[n] for n in sorted(open_round.matches)}
    missing = [n for n, path in sources.items() if not path.is_file()]
    if missing:
        need = Need("render", "render the open round's pairs first", str(run.dir))
        raise ReviewError(f"{sources[missing[0]]}: the pair of match {missing[0]} is not rendered yet "
                          f"({len(missing)} of {len(sources)} missing); ", need)
    target = Path(out) if out is not None else run.layout.review / folder_name(open_round, rater)
    _check_replaceable(target, rater)
    data = page_data(open_round, rater)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(target)
    tmp.mkdir()
    try:
        linked = sum(_link_or_copy(src, tmp / Path(open_round.videos[n]).name) for n, src in sources.items())
        atomic_write_text(tmp / INDEX, page_html(data))
        fsync_dir(tmp)
        replace_folder(tmp, target)  # an earlier folder of this rater goes in the same step
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return ReviewFolder(target, data["ballot_name"], len(sources), linked, len(sources) - linked)


def _check_replaceable(target: Path, rater: str) -> None:
    """Nothing at `target`, an empty folder, or an earlier review folder of this rater holding only its
    own files."""
    if not target.exists():
        return
    where = f"{target}: already exists and"
    if not target.is_dir():
        raise ReviewError(f"{where} is not a folder; choose another -o DIR")
    if not any(target.iterdir()):
        return  # an empty folder: the review folder takes its place
    previous = embedded_data(target / INDEX)
    if previous is None:
        raise ReviewError(f"{where} is not a gazeiga review folder; choose another -o DIR (a new or empty one)")
    if previous.get("rater") != rater:
        raise ReviewError(f"{where} holds the review folder of rater {previous.get('rater')!r}; "
                          "choose another -o DIR for this rater")
    others = sorted(p.name for p in target.iterdir() if p.name != INDEX and not p.name.endswith(".mp4"))
    if others:
        raise ReviewError(f"{where} holds files gazeiga did not write there ({', '.join(others[:3])}); "
                          "move them out (a downloaded ballot?) or choose another -o DIR")


def _link_or_copy(src: Path, dst: Path) -> bool:
    """Hard-link `src` to `dst` (True), or copy it where links are not possible (False)."""
    try:
        os.link(src, dst)
        return True
    except OSError:  # another file system, or links not allowed there
        shutil.copyfile(src, dst)
        with open(dst, "rb+") as f:
            os.fsync(f.fileno())
        return False
