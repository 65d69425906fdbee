"""Runs of gaze sequences (`--shifts 2`) through CSV ballots to an export; and runs made before
sequences existed, replayed by today's code to the same decisions."""

import csv
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import CROSSING, DEMO_GENOME, TINY, fill_ballot, invoke, play_to_the_end
from gazeiga.formats.curves_csv import COLUMNS
from gazeiga.formats.genome_json import load_genome
from gazeiga.review.advance import advance
from gazeiga.review.events import encode_individual
from gazeiga.review.export import export_run
from gazeiga.review.journal import read_journal
from gazeiga.review.run import Run

BEFORE = Path(__file__).resolve().parent.parent / "data" / "before-sequences"
BEFORE_RULE = BEFORE.parent / "before-quorum-rule"   # auto quorum runs whose rule holds model_weight 0.0
DEMO_SEQUENCE = DEMO_GENOME.parent / "demo-sequence.json"


def prefers_car_then_pedestrian(run_dir):
    """A scripted rater who wants the car, then the pedestrian: A if A's targets are closer to that."""
    want = ("car", "pedestrian")

    def choose(a, b):
        run = Run(run_dir)
        score = [sum(x == y for x, y in zip(run.genome(i).targets, want)) for i in (a, b)]
        return "A-1" if score[0] > score[1] else "B-1" if score[1] > score[0] else ("A-2" if a > b else "B-2")
    return choose


@pytest.mark.gl
def test_a_two_shift_run_through_csv_ballots_to_an_export(tmp_path):
    run_dir = tmp_path / "glances"
    out = invoke("new", run_dir, "--scene", CROSSING, "--seed", 5, "--shifts", 2, "--generations", 3,
                 "--no-render", *TINY).output
    assert "2 gaze shifts a clip" in out
    run = Run(run_dir)
    assert run.config.shifts == 2 and run.space.n_shifts == 2
    gen0 = list(run.state.generations[0].individuals.values())
    combos = {m.targets for m in gen0}
    assert len(combos) == 6 and all(len(m.u) == 24 for m in gen0)   # all 6 orders of 3 targets, 8 clips
    status = json.loads(invoke("status", run_dir, "--json").output)
    assert status["shifts"] == 2 and all(len(i["targets"]) == 2 for i in status["individuals"])
    assert " then " in status["individuals"][0]["target"]
    assert ", then " in invoke("status", run_dir).output

    play_to_the_end(run_dir, tmp_path, prefers_car_then_pedestrian(run_dir))
    run = Run(run_dir)
    assert run.state.finished
    for gen in run.state.generations[1:]:
        for ind in gen.individuals.values():
            assert len(ind.targets) == 2 and ind.targets[0] != ind.targets[1]
            run.space.validate(run.genome(ind.id))

    out = invoke("export", run_dir).output  # renders the answer's clip for real (96x72, 5 fps)
    manifest = json.loads((run_dir / "export" / "export.json").read_text())
    stem = f"best-g{manifest['generation']:03d}-id{manifest['id']}"
    answer = load_genome(run_dir / "export" / f"{stem}.json", run.space, shifts=2)
    assert answer == run.genome(manifest["id"]) and answer.targets == ("car", "pedestrian")
    assert manifest["shifts"] == answer.describe() and f"({answer.describe()})" in out
    with open(run_dir / "export" / f"{stem}-curves.csv") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == COLUMNS and len(rows) == 1 + 30          # one column set: the current gaze point
    bvh = (run_dir / "export" / f"{stem}.bvh").read_text()
    assert bvh.startswith("HIERARCHY") and "Frames: 30" in bvh
    assert (run_dir / "export" / f"{stem}.mp4").stat().st_size > 0
    with open(run_dir / "export" / "history.csv") as f:
        history = list(csv.DictReader(f))
    assert {"p_x_1", "t_end_2", "MA_b"} <= set(history[0]) and len(history) == 3 * 8
    assert all(len(r["target"].split()) == 2 for r in history)


def test_a_sequence_run_refuses_a_one_shift_seed_and_a_one_shift_run_a_sequence(tmp_path):
    out = invoke("new", tmp_path / "a", "--scene", CROSSING, "--seed-genome", DEMO_SEQUENCE, "--no-render", ok=False)
    assert out.exit_code == 1 and "the genome has 2 gaze shifts and --shifts asks for 1; give --shifts 2" in out.output
    out = invoke("new", tmp_path / "b", "--scene", CROSSING, "--shifts", 2, "--seed-genome", DEMO_GENOME,
                 "--no-render", ok=False)
    assert out.exit_code == 1 and "the genome has 1 gaze shift and --shifts asks for 2" in out.output
    out = invoke("new", tmp_path / "c", "--scene", CROSSING, "--shifts", 5, "--no-render", ok=False)
    assert out.exit_code == 2 and "5 is not in the range 1<=x<=4" in out.output
    assert not any((tmp_path / name).exists() for name in "abc")
    run = Run(invoke("new", tmp_path / "d", "--scene", CROSSING, "--shifts", 2, "--seed-genome", DEMO_SEQUENCE,
                     "--no-render") and tmp_path / "d")
    first = run.genome(0)
    assert first.targets == ("car", "pedestrian")
    np.testing.assert_allclose(first.reals, load_genome(DEMO_SEQUENCE, run.space).reals, atol=1e-9)


def test_a_scene_of_one_target_needs_repeats_for_a_sequence(tmp_path):
    text = CROSSING.read_text()
    blocks = text.split("\n[[target]]")           # the head, then one block per target (the last with the props)
    car = next(b for b in blocks[1:] if 'name = "car"' in b)
    one = blocks[0] + "\n[[target]]" + car.split("\n[[prop]]")[0] + "\n[[prop]]" + text.split("\n[[prop]]", 1)[1]
    scene = tmp_path / "one.toml"
    scene.write_text(one)
    out = invoke("new", tmp_path / "r", "--scene", scene, "--shifts", 2, "--no-render", ok=False)
    assert out.exit_code == 1 and "needs two targets to look at one after the other" in out.output
    scene.write_text("repeat_targets = true\n" + one)
    run = Run(invoke("new", tmp_path / "r", "--scene", scene, "--shifts", 2, "--no-render") and tmp_path / "r")
    assert {m.targets for m in run.state.generations[0].individuals.values()} == {(0, 0)}


# ------------------------------------------------------------------ runs made before sequences

def replay_votes(old_dir: Path, new_dir: Path) -> list:
    """A new run with the old run's settings, fed the old journal's votes round by round with
    today's code; its journal events."""
    old = read_journal(old_dir)
    config = old[0]["config"]
    invoke("new", new_dir, "--scene", old_dir / "scene.toml", "--seed", config["seed"], "--engine", config["engine"],
           "--generations", config["iga"]["generations"], "--quorum", config["quorum"], "--no-render")
    run = Run(new_dir)
    for ev in old[1:]:
        if ev["event"] == "votes":
            for v in ev["votes"]:
                run.desk.record_vote(v["rater"], v["match"], v["vote"], v.get("comment", ""))
        elif ev["event"] == "round_closed":
            advance(run)
    return read_journal(new_dir)


DECISIONS = ("generation", "round_opened", "round_closed", "finished")


@pytest.mark.parametrize("engine", ["paper", "assisted"])
def test_a_run_made_before_sequences_replays_to_the_same_decisions(tmp_path, engine):
    old_dir = shutil.copytree(BEFORE / engine, tmp_path / "old")
    run = Run(old_dir)
    assert run.state.finished and run.space.n_shifts == 1 and run.config.shifts == 1
    assert "shifts" not in read_journal(old_dir)[0]["config"]
    new = replay_votes(old_dir, tmp_path / "new")
    strip = lambda events: [{k: v for k, v in e.items() if k not in ("crc", "seq")}  # noqa: E731
                            for e in events if e["event"] in DECISIONS]
    assert strip(new) == strip(read_journal(old_dir))   # every generation, match, outcome and the answer


@pytest.mark.parametrize("engine", ["paper", "assisted"])
def test_a_run_made_before_sequences_exports_the_same_files(tmp_path, engine):
    old_dir = shutil.copytree(BEFORE / engine, tmp_path / "old")
    done = export_run(Run(old_dir), tmp_path / "export", render_missing=False)
    before = old_dir / "export"
    for name in ["history.csv", *(p.name for p in before.glob("best-*.json"))]:
        assert (tmp_path / "export" / name).read_bytes() == (before / name).read_bytes(), name
    assert done["id"] == json.loads((before / "export.json").read_text())["id"]


@pytest.mark.parametrize("engine", ["paper", "assisted"])
def test_an_auto_quorum_run_whose_rule_held_model_weight_replays_to_the_same_decisions(tmp_path, engine):
    """A run's quorum rule no longer holds model_weight (no engine's prior reaches a run's quorum); a
    journal from before, which holds 0.0, replays, and today's run of its votes decides the same."""
    old_dir = shutil.copytree(BEFORE_RULE / engine, tmp_path / "old")
    old = read_journal(old_dir)
    assert old[0]["config"]["quorum_rule"]["model_weight"] == 0.0
    run = Run(old_dir)
    assert run.state.finished and run.config.policy.auto and run.config.policy.max_votes == 3
    new = replay_votes(old_dir, tmp_path / "new")
    assert sorted(new[0]["config"]["quorum_rule"]) == ["boundary", "exponent", "max_votes"]
    strip = lambda events: [{k: v for k, v in e.items() if k not in ("crc", "seq")}  # noqa: E731
                            for e in events if e["event"] in DECISIONS]
    assert strip(new) == strip(old)


def test_generation_zero_of_a_one_shift_run_is_drawn_as_before(tmp_path):
    old = read_journal(BEFORE / "paper")
    run = Run(invoke("new", tmp_path / "r", "--scene", CROSSING, "--seed", old[0]["config"]["seed"], "--no-render")
              and tmp_path / "r")
    assert [encode_individual(m) for m in run.state.generations[0].individuals.values()] == old[1]["individuals"]


def ballot_rows(text):
    return list(csv.reader(io.StringIO(text)))


def test_fill_ballot_of_a_sequence_run_is_the_same_csv(tmp_path):
    """Ballots do not change with sequences: same columns, one row per match."""
    run_dir = tmp_path / "s"
    invoke("new", run_dir, "--scene", CROSSING, "--shifts", 3, "--no-render")
    rows = ballot_rows(fill_ballot(run_dir, "ann", lambda a, b: "A-1", tmp_path / "v.csv").read_text())
    assert rows[0] == ["run", "generation", "round", "match", "a", "b", "video", "rater", "vote", "comment"]
    assert len(rows) == 5


def test_preview_and_simulate_read_k_from_the_genome_and_check_shifts(tmp_path):
    out = invoke("preview", "--scene", CROSSING, "--genome", DEMO_SEQUENCE, "--curves", tmp_path / "c.csv").output
    with open(tmp_path / "c.csv") as f:
        rows = list(csv.reader(f))
    assert "wrote" in out and tuple(rows[0]) == COLUMNS and len(rows) == 1 + 180
    weight = np.array([float(r[1]) for r in rows[1:]])
    assert weight.max() == pytest.approx(1.0) and weight[0] == 0.0  # 0 before the first switch, up to 1 after
    bad = invoke("preview", "--scene", CROSSING, "--genome", DEMO_SEQUENCE, "--shifts", 1, "--curves", "-", ok=False)
    assert bad.exit_code == 1 and "the genome has 2 gaze shifts and --shifts asks for 1" in bad.output
    out = invoke("simulate", "--scene", CROSSING, "--ideal", DEMO_SEQUENCE, "--generations", 2, "--seed", 3).output
    assert out.count(" then ") == 2          # each generation's answer: its two targets in order
    bad = invoke("simulate", "--scene", CROSSING, "--ideal", DEMO_GENOME, "--shifts", 2, ok=False)
    assert bad.exit_code == 1 and "the genome has 1 gaze shift and --shifts asks for 2" in bad.output
