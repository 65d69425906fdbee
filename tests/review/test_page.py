"""`gazeiga review`: the folder it writes (page + hard-linked or copied pairs), the data embedded in the
page (inert whatever the names hold, rows from the ballot writer), and what it refuses. The page itself
is driven in Chromium in test_page_browser.py."""

import json
import os
import shutil
import tempfile
from pathlib import Path

import pytest

from conftest import TINY, copy_run, invoke, new_run
from gazeiga.formats import ballot_csv
from gazeiga.review import page
from gazeiga.review.run import Run

pytestmark = pytest.mark.gl  # the round's pairs are rendered for real (once, tiny)
HOSTILE = '</script><script>alert("x")</script><!-- & \'=HYPERLINK("u")'


def template_count(text: str) -> int:
    source = (Path(page.__file__).with_name(page.TEMPLATE)).read_text(encoding="utf-8")
    return source.count(text)


def test_review_writes_the_page_and_hard_links_the_pairs(rendered_round, tmp_path):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    out = invoke("review", run_dir, "--rater", " ann ").output.splitlines()
    folder = run_dir / "review" / "g000-r1-ann"
    assert out == [f"wrote {folder}: index.html and 4 pair videos (hard-linked)",
                   'for ann: open index.html in a browser, rate every match, press "Download ballot" and send '
                   "back run-g000-r1-ann.csv",
                   f"then: gazeiga ingest {run_dir} run-g000-r1-ann.csv"]
    videos = Run(run_dir).open_round().videos
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted(Path(v).name for v in videos.values()) + ["index.html"]
    for m in range(1, 5):
        assert os.path.samefile(folder / Path(videos[m]).name, run_dir / videos[m])
    assert [p.name for p in (run_dir / "review").iterdir()] == ["g000-r1-ann"]  # no temp folder left


def test_each_row_of_the_page_is_the_ballot_writers_row(rendered_round, tmp_path):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    invoke("review", run_dir, "--rater", "ann")
    data = page.embedded_data(run_dir / "review" / "g000-r1-ann" / "index.html")
    open_round = Run(run_dir).open_round()
    blank = ballot_csv.ballot_text(open_round, "ann").split("\n")
    assert data["header"] == blank[0] + "\n"
    assert [m["plain"] + ",," for m in data["matches"]] == blank[1:-1]
    assert [m["match"] for m in data["matches"]] == [1, 2, 3, 4] and not any(m["cr"] for m in data["matches"])
    assert (data["run"], data["generation"], data["round"], data["rater"]) == ("run", 0, 1, "ann")
    assert data["ballot_name"] == "run-g000-r1-ann.csv"
    assert [a["key"] + a["code"] for a in data["answers"]] == ["1A-1", "2A-2", "3B-2", "4B-1"]


def test_hostile_run_and_rater_names_stay_data(rendered_round, tmp_path):
    """A run folder and a rater named to break out of the script, the HTML or a spreadsheet."""
    run_dir = new_run(tmp_path, *TINY, name=HOSTILE.replace("/", "|"))
    for folder in ("clips", "pairs"):  # the same seed and settings render the same files
        shutil.copytree(rendered_round / folder, run_dir / folder, dirs_exist_ok=True)
    assert "nothing to render" in invoke("render", run_dir, "--silent").output
    rater = HOSTILE + "\u2028 \u65e5\u672c"
    invoke("review", run_dir, "--rater", rater)
    [folder] = (run_dir / "review").iterdir()
    assert folder.name == "g000-r1-_script_script_alert_x_script_--_HYPERLINK_u_\u65e5\u672c"
    html = (folder / "index.html").read_text(encoding="utf-8")
    for marker in ("</script", "<!--", "<script"):  # only the template's own
        assert html.count(marker) == template_count(marker), marker
    data = page.embedded_data(folder / "index.html")
    open_round = Run(run_dir).open_round()
    assert data == page.page_data(open_round, rater)
    assert data["run"] == HOSTILE.replace("/", "|") and data["rater"] == rater
    row = ballot_csv.ballot_text(open_round, rater).split("\n")[1]
    assert data["matches"][0]["plain"] + ",," == row
    assert data["ballot_name"] == f"{page.name_part(data['run'])}-{folder.name}.csv" and "/" not in data["ballot_name"]


def test_writing_again_replaces_the_raters_folder_and_nothing_else(rendered_round, tmp_path):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    out = tmp_path / "ann-page"
    invoke("review", run_dir, "--rater", "ann", "-o", out)
    (out / "index.html").write_text((out / "index.html").read_text().replace("Download ballot", "OLD"))
    invoke("review", run_dir, "--rater", "ann", "-o", out)  # replaced: the old page is gone
    assert "OLD" not in (out / "index.html").read_text() and sorted(tmp_path.iterdir()) == [out, run_dir]
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def refused(*args, says):
        result = invoke("review", run_dir, *args, ok=False)
        assert result.exit_code == 1 and says in result.output and "Traceback" not in result.output, result.output
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before

    refused("--rater", "bob", "-o", out, says=f"{out}: already exists and holds the review folder of rater 'ann'")
    (out / "ann.csv").write_text("a downloaded ballot")
    before["ann.csv"] = b"a downloaded ballot"
    refused("--rater", "ann", "-o", out, says="holds files gazeiga did not write there (ann.csv)")
    refused("--rater", "ann", "-o", run_dir, says=f"{run_dir}: already exists and is not a gazeiga review folder")
    refused("--rater", "  ", "-o", out, says="the rater name is empty")
    empty = tmp_path / "empty"
    empty.mkdir()
    invoke("review", run_dir, "--rater", "bob", "-o", empty)  # an empty folder is taken
    assert sorted(p.name for p in empty.iterdir())[-1] == "index.html"
    refused("--rater", "a\nb", "-o", out, says="contains a control character")


def test_pairs_not_rendered_yet_are_refused(rendered_round, tmp_path):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    pair = run_dir / Run(run_dir).open_round().videos[3]
    pair.unlink()
    result = invoke("review", run_dir, "--rater", "ann", ok=False)
    assert result.exit_code == 1
    assert (f"Error: {pair}: the pair of match 3 is not rendered yet (1 of 4 "
            f"missing); run `gazeiga render {run_dir}` first") in result.output
    assert not (run_dir / "review").exists()


def test_another_file_system_gets_copies(rendered_round, tmp_path):
    other = Path("/dev/shm")
    if not other.is_dir() or os.stat(other).st_dev == os.stat(tmp_path).st_dev:
        pytest.skip("needs /dev/shm on another file system than the test's temp folder")
    run_dir = copy_run(rendered_round, tmp_path / "run")
    with tempfile.TemporaryDirectory(dir=other) as elsewhere:
        out = Path(elsewhere) / "ann"
        assert "(copied)" in invoke("review", run_dir, "--rater", "ann", "-o", out).output
        for video in Run(run_dir).open_round().videos.values():
            copy, pair = out / Path(video).name, run_dir / video
            assert copy.read_bytes() == pair.read_bytes() and not os.path.samefile(copy, pair)


def test_status_lists_whose_ballots_came_back(rendered_round, tmp_path):
    run_dir = copy_run(rendered_round, tmp_path / "run")
    assert "ballots back: none yet" in invoke("status", run_dir).output
    blank = Run(run_dir).open_round()
    ann = tmp_path / "run-g000-r1-ann.csv"
    ann.write_text(ballot_csv.ballot_text(blank, "ann", {1: ("A-1", ""), 2: ("B-2", "")}))
    invoke("ingest", run_dir, ann)
    invoke("vote", run_dir, "--rater", "bob", input="s\n3\nq\n")  # offered 3 and 4 only (quorum 1: 1, 2 are decided)
    assert "ballots back: ann (2 of 4 matches: run-g000-r1-ann.csv), bob (1 of 4 matches: terminal)" in \
        invoke("status", run_dir).output
    info = json.loads(invoke("status", run_dir, "--json").output)
    assert info["ballots"] == [{"rater": "ann", "matches": [1, 2], "files": ["run-g000-r1-ann.csv"], "sources": ["file"]},
                               {"rater": "bob", "matches": [4], "files": [""], "sources": ["terminal"]}]
