"""Every bad input a user can hand gazeiga gives one line `Error: PATH: reason; fix` and exit 1, never a
traceback, and changes nothing: odd output paths (FIFOs, devices, symlinks, impossible folders), input
files that are not files, binary or absurd files, a read-only run, a full disk, a foreign ballot."""

import csv
import io
import os
import re
import shlex
import shutil
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from conftest import (
    CROSSING,
    DEMO_GENOME,
    fill_ballot,
    fill_disk,
    invoke,
    new_run,
    play_to_the_end,
    prefers_higher_id,
    remount_read_only,
)
from gazeiga.errors import RunError
from gazeiga.review.create import RunOptions, create_run
from gazeiga.review.journal import JOURNAL, locked, read_journal
from gazeiga.review.run import Run


def error_line(result, *fragments):
    """The one-line error of a failed command, checked to contain each fragment."""
    assert result.exit_code == 1, result.output
    assert result.output.startswith("Error: ") and result.output.count("\n") == 1, result.output
    for fragment in fragments:
        assert fragment in result.output, result.output
    return result.output


def hidden_leftovers(folder):
    return sorted(p.name for p in folder.rglob(".*") if ".partial-" in p.name)


# ------------------------------------------------------------------ outputs

def test_ballot_to_a_fifo_is_refused_and_the_fifo_stays(tmp_path):
    run_dir = new_run(tmp_path)
    fifo = tmp_path / "b.csv"
    os.mkfifo(fifo)
    error_line(invoke("ballot", run_dir, "-o", fifo, ok=False), f"{fifo}: not a regular file")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


@pytest.mark.skipif(os.geteuid() != 0, reason="making a device node needs root")
def test_ballot_to_a_device_node_is_refused_and_the_node_stays(tmp_path):
    run_dir = new_run(tmp_path)
    node = tmp_path / "full"   # our own char device node in the test folder, never one of /dev
    os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 7))
    error_line(invoke("ballot", run_dir, "-o", node, ok=False), f"{node}: not a regular file")
    assert stat.S_ISCHR(os.lstat(node).st_mode)


def test_ballot_through_a_symlink_writes_its_target(tmp_path):
    run_dir = new_run(tmp_path)
    (tmp_path / "target.csv").write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to("target.csv")
    invoke("ballot", run_dir, "-o", link)
    assert link.is_symlink() and (tmp_path / "target.csv").read_text() == invoke("ballot", run_dir).output


def test_dash_means_standard_output(tmp_path, monkeypatch):
    run_dir = new_run(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert invoke("ballot", run_dir, "-o", "-").output == invoke("ballot", run_dir).output
    curves = invoke("preview", "--scene", CROSSING, "--genome", DEMO_GENOME, "--curves", "-").output
    invoke("preview", "--scene", CROSSING, "--genome", DEMO_GENOME, "--curves", tmp_path / "c.csv")
    assert curves == (tmp_path / "c.csv").read_text() and not (tmp_path / "-").exists()


def test_outputs_in_impossible_folders(tmp_path):
    run_dir = new_run(tmp_path)
    error_line(invoke("ballot", run_dir, "-o", "/proc/nope/b.csv", ok=False),
               "/proc/nope/b.csv: cannot create the folder /proc/nope")
    error_line(invoke("preview", "--scene", CROSSING, "--genome", DEMO_GENOME, "--curves", "/etc/passwd/x.csv",
                      ok=False), "/etc/passwd/x.csv: /etc/passwd is not a folder")


# ------------------------------------------------------------------ inputs that are not files

class Feeder:
    """A FIFO with a writer waiting on it (so code that wrongly opens it does not hang the test)."""

    def __init__(self, path, data=b""):
        self.path = path
        os.mkfifo(path)
        self.thread = threading.Thread(target=self._feed, args=(data,), daemon=True)
        self.thread.start()

    def _feed(self, data):
        with open(self.path, "wb") as f:
            f.write(data)

    def close(self):
        fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)  # lets a still waiting writer go
        self.thread.join(10)
        os.close(fd)


def test_a_fifo_ballot_is_refused_before_the_run_lock_is_taken(tmp_path):
    run_dir = new_run(tmp_path)
    good = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "good.csv")
    fifo = Feeder(tmp_path / "fifo.csv", good.read_bytes())
    before = (run_dir / JOURNAL).read_bytes()
    try:
        with locked(run_dir):   # another command holds the lock: a refused file must not wait for it
            error_line(invoke("ingest", run_dir, fifo.path, ok=False), "fifo.csv: not a regular file (a FIFO)")
    finally:
        fifo.close()
    error_line(invoke("ingest", run_dir, "/dev/zero", ok=False), "/dev/zero: not a regular file (a device)")
    big = tmp_path / "big.csv"
    with open(big, "wb") as f:
        f.truncate(64 << 20)
    error_line(invoke("ingest", run_dir, big, ok=False), "big.csv: 64.0 MB is too large for a ballot")
    assert (run_dir / JOURNAL).read_bytes() == before


def test_fifo_scene_and_genome_files_are_refused(tmp_path):
    fifo = Feeder(tmp_path / "scene.toml", CROSSING.read_bytes())
    try:
        error_line(invoke("new", tmp_path / "r", "--scene", fifo.path, "--no-render", ok=False),
                   "scene.toml: not a regular file (a FIFO)")
    finally:
        fifo.close()
    fifo = Feeder(tmp_path / "g.json", DEMO_GENOME.read_bytes())
    try:
        error_line(invoke("preview", "--scene", CROSSING, "--genome", fifo.path, "--curves", tmp_path / "c.csv",
                          ok=False), "g.json: not a regular file (a FIFO)")
    finally:
        fifo.close()


# ------------------------------------------------------------------ files that are absurd

def test_binary_and_deeply_nested_genome_files(tmp_path):
    binary, deep = tmp_path / "binary.json", tmp_path / "deep.json"
    binary.write_bytes(bytes(range(128, 256)) * 3)
    deep.write_text("[" * 100_000 + "]" * 100_000)
    for path, reason in ((binary, "not UTF-8 text"), (deep, "nested too deeply")):
        error_line(invoke("preview", "--scene", CROSSING, "--genome", path, "--curves", tmp_path / "c.csv", ok=False),
                   f"{path}", reason)
    scene = tmp_path / "deep.toml"
    scene.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    error_line(invoke("new", tmp_path / "r", "--scene", scene, ok=False), f"{scene}", "nested too deeply")


@pytest.mark.parametrize("row, column, value, says", [
    (2, 3, "9" * 5000, ":3: match must be a whole number, got '9999"),                                            # a 5000-digit number
    (3, 9, "a quoted, long comment " * 6000, ":4: a cell is longer than"),         # over csv's cell limit
])
def test_a_ballot_cell_too_long_is_a_one_line_error(tmp_path, row, column, value, says):
    run_dir = new_run(tmp_path)
    path = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "b.csv")
    rows = list(csv.reader(io.StringIO(path.read_text())))
    rows[row][column] = value
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    out = error_line(invoke("ingest", run_dir, path, ok=False), f"{path}{says}")
    assert len(out) < 400


# ------------------------------------------------------------------ new

def test_new_in_the_current_folder_is_refused(tmp_path, monkeypatch):
    (tmp_path / "empty").mkdir()
    monkeypatch.chdir(tmp_path / "empty")
    for where in (".", "..", "/"):
        error_line(invoke("new", where, "--scene", CROSSING, "--no-render", ok=False), f"{where}: ")
    assert not list((tmp_path / "empty").iterdir()) and hidden_leftovers(tmp_path) == []


def test_new_with_a_bad_seed_or_size_leaves_nothing(tmp_path):
    for bad in (("--seed", "-1"), ("--size", "481x360"), ("--size", "0x0"), ("--size", "20000x20000"),
                ("--size", "-96x72")):
        result = invoke("new", tmp_path / "r", "--scene", CROSSING, "--no-render", *bad, ok=False)
        assert result.exit_code == 2 and "Invalid value" in result.output, result.output
    with pytest.raises(RunError, match="seed -1"):   # the library checks what the CLI checks
        create_run(tmp_path / "r", CROSSING, RunOptions(seed=-1))
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# ------------------------------------------------------------------ vote

def test_vote_with_a_player_that_does_not_exist(tmp_path, monkeypatch):
    run_dir = new_run(tmp_path)
    monkeypatch.setenv("GAZEIGA_PLAYER", "/nonexistent --loop")
    before = (run_dir / JOURNAL).read_bytes()
    error_line(invoke("vote", run_dir, "--rater", "ann", "--play", input="1\n", ok=False),
               "GAZEIGA_PLAYER: /nonexistent: no such program")
    assert (run_dir / JOURNAL).read_bytes() == before


def test_vote_ends_cleanly_when_its_input_ends(tmp_path):
    run_dir = new_run(tmp_path)
    out = invoke("vote", run_dir, "--rater", "ann", input="1\n").output   # one answer, then end of input
    assert "Aborted" not in out and "recorded A-1" in out and "1 vote recorded" in out
    assert len(Run(run_dir).state.open_round.votes) == 1


# ------------------------------------------------------------------ ballots that are not this run's

def test_a_ballot_with_no_votes_is_an_error(tmp_path):
    run_dir = new_run(tmp_path)
    blank = tmp_path / "blank.csv"
    invoke("ballot", run_dir, "-o", blank, "--rater", "ann")
    error_line(invoke("ingest", run_dir, blank, ok=False), f"{blank}: the file held no votes")


def test_a_ballot_from_another_run_with_the_same_name(tmp_path):
    ours, theirs = new_run(tmp_path / "a", name="trial"), new_run(tmp_path / "b", name="trial")
    foreign = fill_ballot(theirs, "ann", prefers_higher_id, tmp_path / "theirs.csv")
    before = (ours / JOURNAL).read_bytes()
    error_line(invoke("ingest", ours, foreign, ok=False), "theirs.csv:2: ", "another run also named 'trial'")
    assert (ours / JOURNAL).read_bytes() == before
    cell = next(csv.DictReader(io.StringIO(invoke("ballot", ours).output)))["run"]
    assert cell.startswith("trial#") and cell == f"trial#{Run(ours).config.run_id}"


@pytest.mark.parametrize("video", ["pairs/g000-r1-m2.mp4", "", "../other/pairs/g000-r1-m1.mp4"])
def test_an_edited_video_cell_is_refused(tmp_path, video):
    run_dir = new_run(tmp_path)
    path = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "b.csv")
    rows = list(csv.reader(io.StringIO(path.read_text())))
    rows[1][6] = video if video != "pairs/g000-r1-m2.mp4" else rows[2][6]
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    error_line(invoke("ingest", run_dir, path, ok=False), f"{path}:2: ", "video")


def test_a_run_named_like_a_formula_is_neutralised_in_its_ballots(tmp_path):
    run_dir = new_run(tmp_path, name="=cmd")
    text = invoke("ballot", run_dir, "--rater", "@bob").output
    row = next(csv.DictReader(io.StringIO(text)))
    assert row["run"].startswith("'=cmd#") and row["rater"] == "'@bob"
    path = fill_ballot(run_dir, "+ann", prefers_higher_id, tmp_path / "b.csv")
    invoke("ingest", run_dir, path)
    assert {v.rater for v in Run(run_dir).state.open_round.votes} == {"+ann"}


# ------------------------------------------------------------------ a read-only run, a full disk

def test_a_read_only_run_directory(small_disk, tmp_path):
    run_dir = new_run(small_disk)
    ballot = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "b.csv")
    remount_read_only(small_disk)
    for command in (("ingest", run_dir, ballot), ("advance", run_dir, "--no-render"),
                    ("vote", run_dir, "--rater", "ann")):
        error_line(invoke(*command, input="1\n", ok=False), f"{run_dir}", "read-only")
    assert "4 open matches" in invoke("status", run_dir).output   # reading still works


def _vote_and_advance(run_dir, tmp_path):
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
    return invoke("advance", run_dir, "--no-render")


def test_a_full_disk_loses_nothing_and_says_so(small_disk, tmp_path):
    full = "the disk is full; free some space and run the command again (nothing was lost)"
    run_dir = new_run(small_disk, "--generations", 1)
    big_comments = fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "big.csv")
    rows = list(csv.reader(io.StringIO(big_comments.read_text())))
    for row in rows[1:]:
        row[9] = "x" * 3000   # the votes event needs a new page of the disk whatever the journal's slack
    with open(big_comments, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    filler = fill_disk(small_disk)
    before = (run_dir / JOURNAL).read_bytes()
    error_line(invoke("ingest", run_dir, big_comments, ok=False), full)
    assert (run_dir / JOURNAL).read_bytes() == before        # no torn event: the append was undone
    error_line(invoke("ballot", run_dir, "-o", small_disk / "b.csv", ok=False), "b.csv: ", full)
    error_line(invoke("new", small_disk / "other", "--scene", CROSSING, "--no-render", ok=False), full)
    filler.unlink()
    invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
    filler = fill_disk(small_disk)
    error_line(invoke("advance", run_dir, "--no-render", ok=False), full)
    Run(run_dir)                                              # the journal is whole
    filler.unlink()
    invoke("advance", run_dir, "--no-render")
    while not Run(run_dir).state.finished:                    # the rest of the run, as if nothing happened
        _vote_and_advance(run_dir, tmp_path)
    reference = new_run(tmp_path, "--generations", 1)
    while not Run(reference).state.finished:
        _vote_and_advance(reference, tmp_path)

    def events(run):   # a ballot names its run (name and id), so only the files' hashes differ
        return [{k: v for k, v in e.items() if k != "sha256"} for e in read_journal(run)[1:]]

    assert events(run_dir) == events(reference)
    assert hidden_leftovers(small_disk) == [] and not (small_disk / "other").exists()
    shutil.rmtree(run_dir / "export")
    filler = fill_disk(small_disk)
    error_line(invoke("export", run_dir, "--no-render", ok=False), full)
    assert not (run_dir / "export").exists() and hidden_leftovers(small_disk) == []


# ------------------------------------------------------------------ found by an adversarial pass

@pytest.mark.parametrize("name", ["", "  ", "x\ty", "a\nb", "esc\x1b"])
def test_vote_refuses_an_empty_or_control_character_rater_and_writes_nothing(tmp_path, name):
    """An empty --rater (an unset shell variable) once wrote a vote the run's own journal check refused:
    every later command failed."""
    run_dir = new_run(tmp_path)
    before = (run_dir / JOURNAL).read_bytes()
    error_line(invoke("vote", run_dir, "--rater", name, input="1\n", ok=False), "the rater name")
    assert (run_dir / JOURNAL).read_bytes() == before
    assert invoke("status", run_dir).exit_code == 0


def test_a_rater_is_one_name_whichever_way_the_vote_comes_in(tmp_path):
    run_dir = new_run(tmp_path)
    invoke("vote", run_dir, "--rater", " ann ", input="1\n")
    invoke("vote", run_dir, "--rater", "ann", input="1\n")            # the same person, the same vote
    ballot = fill_ballot(run_dir, " ann", prefers_higher_id, tmp_path / "ann.csv")
    invoke("ingest", run_dir, ballot, "--replace")
    assert {v.rater for v in Run(run_dir).state.open_round.votes} == {"ann"}
    tabbed = tmp_path / "tab.csv"
    tabbed.write_text(ballot.read_text().replace(",ann,", ",ann\tx,", 1))
    error_line(invoke("ingest", run_dir, tabbed, ok=False), "tab.csv:2:", "control character", "rater column")


def test_a_terminal_vote_for_a_round_that_closed_meanwhile_is_refused(tmp_path):
    """`vote` shows match 1 of round 1; meanwhile another rater's ballot closes the round and round 2
    opens with another match 1: the answer must not land on round 2's clips."""
    run_dir = new_run(tmp_path)
    watcher = Run(run_dir)
    open_round = watcher.open_round()
    shown = (open_round.generation, open_round.matches[1])
    invoke("ingest", run_dir, fill_ballot(run_dir, "bob", prefers_higher_id, tmp_path / "bob.csv"))
    invoke("advance", run_dir, "--no-render")
    before = (run_dir / JOURNAL).read_bytes()
    with pytest.raises(RunError, match="closed while you watched it.*nothing was recorded"):
        watcher.record_vote("ann", 1, "B-1", shown=shown)
    assert (run_dir / JOURNAL).read_bytes() == before
    watcher.record_vote("ann", 1, "B-1", shown=(0, Run(run_dir).open_round().matches[1]))  # what is open now


def test_an_advance_stopped_before_the_export_writes_it_when_run_again(tmp_path):
    """The `finished` event is journalled before the export is written: an advance killed (or whose
    output was closed) in between left a finished run without an export that `advance` said it had."""
    run_dir = new_run(tmp_path, "--generations", 1)
    play_to_the_end(run_dir, tmp_path)
    exported = sorted(p.name for p in (run_dir / "export").iterdir())
    shutil.rmtree(run_dir / "export")                        # as if killed right after `finished`
    out = invoke("advance", run_dir, "--no-render").output
    assert "its export is missing: writing it" in out and "exported the champion of generation 1" in out
    assert sorted(p.name for p in (run_dir / "export").iterdir()) == exported
    before = {p.name: p.stat().st_mtime_ns for p in (run_dir / "export").iterdir()}
    assert "nothing to do" in invoke("advance", run_dir, "--no-render").output
    assert invoke("render", run_dir).output == "nothing to render: the run is finished\n"
    assert {p.name: p.stat().st_mtime_ns for p in (run_dir / "export").iterdir()} == before


def test_export_never_replaces_the_export_of_another_run(tmp_path):
    runs = []
    for name in ("one", "two"):
        run_dir = new_run(tmp_path, "--generations", 1, name=name)
        play_to_the_end(run_dir, tmp_path)
        runs.append(run_dir)
    theirs = sorted((runs[0] / "export").iterdir())
    error_line(invoke("export", runs[1], "-o", runs[0] / "export", "--no-render", ok=False),
               "is the export of another run")
    assert sorted((runs[0] / "export").iterdir()) == theirs
    assert invoke("export", runs[1], "-o", tmp_path / "fresh", "--no-render").exit_code == 0
    assert invoke("export", runs[1], "-o", tmp_path / "fresh", "--no-render").exit_code == 0  # its own: replaced


@pytest.mark.parametrize("value, says", [("18446744073709551616", "is out of range"),
                                         ("9" * 400, "must be a number, got 99999")])
def test_a_genome_with_an_integer_too_large_for_a_float(tmp_path, value, says):
    genome = tmp_path / "big.json"
    genome.write_text(re.sub(r'"t_start": [0-9.]+', f'"t_start": {value}', DEMO_GENOME.read_text()))
    assert value in genome.read_text()
    out = error_line(invoke("preview", "--scene", CROSSING, "--genome", genome, "--curves", "-", ok=False), "big.json:")
    assert says in out and len(out) < 300


def test_preview_refuses_one_file_for_the_clip_and_the_curves(tmp_path):
    result = invoke("preview", "--scene", CROSSING, "--genome", DEMO_GENOME, "-o", tmp_path / "o.mp4",
                    "--curves", tmp_path / "o.mp4", ok=False)
    assert result.exit_code == 2 and "-o and --curves are the same file" in result.output
    assert not (tmp_path / "o.mp4").exists()


def test_a_closed_standard_output_is_no_error_message(tmp_path):
    run_dir = new_run(tmp_path)
    exe = Path(sys.executable).with_name("gazeiga")
    p = subprocess.Popen([exe, "status", run_dir], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()                                        # the reader left (`| head -0`)
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 1 and "Error" not in err and "Traceback" not in err, err


def test_a_scene_too_short_for_two_frames_is_refused_by_new_and_leaves_nothing(tmp_path):
    scene = tmp_path / "short.toml"
    text = re.sub(r"(?m)^t = (2\.8|4\.2|6\.0)$", lambda m: f"t = {float(m.group(1)) / 60:.3f}", CROSSING.read_text())
    scene.write_text(text.replace("duration_s = 6.0", "duration_s = 0.1", 1))
    error_line(invoke("new", tmp_path / "r", "--scene", scene, "--fps", 5, "--no-render", ok=False),
               "short.toml: duration_s = 0.1 s at 5 fps gives 0 frame(s)", "raise --fps")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.toml"]


def test_the_commands_it_suggests_can_be_pasted_into_a_shell(tmp_path):
    run_dir = tmp_path / "my run $(touch pwned)"
    out = invoke("new", run_dir, "--scene", CROSSING, "--population", 2, "--no-render").output
    hint = next(line for line in out.splitlines() if "gazeiga ingest" in line).split("#")[0].strip()
    words = shlex.split(hint)
    assert words[:2] == ["gazeiga", "ingest"] and words[2] == str(run_dir)


@pytest.mark.parametrize("args, says", [
    (("--dask", "tcp://127.0.0.1"), "is not a Dask scheduler address; give tcp://HOST:PORT"),
    (("--dask", "garbage"), "is not a Dask scheduler address"),
    (("--dask", "tcp://127.0.0.1:8786", "--workers", "2"), "give one of them"),
    (("--workers", "2", "--dask", "tcp://127.0.0.1:8786"), "give one of them"),
])
def test_farm_options_are_checked_before_anything_connects(tmp_path, args, says):
    run_dir = new_run(tmp_path)
    result = invoke("render", run_dir, *args, ok=False)
    assert result.exit_code == 2 and says in result.output and "Traceback" not in result.output


@pytest.mark.parametrize("name", ["out", "clip.gif", "frame.png"])
def test_a_clip_is_written_only_to_an_mp4_name(tmp_path, name):
    result = invoke("render-clip", "--scene", CROSSING, "--genome", DEMO_GENOME, "-o", tmp_path / name, ok=False)
    assert result.exit_code == 2 and "give a file name ending in .mp4" in result.output
    assert list(tmp_path.iterdir()) == []
