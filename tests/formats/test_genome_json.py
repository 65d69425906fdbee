import dataclasses
import json
import re

import numpy as np
import pytest

from conftest import DEMO_GENOME, with_genes
from gazeiga.anim.genome import MIN_MAX_DEG
from gazeiga.errors import GenomeError
from gazeiga.formats.genome_json import genome_from_dict, load_genome


def test_demo_genome_loads_and_round_trips(space, demo_genome):
    assert demo_genome.targets == ("car",) and demo_genome.blend == (1.0, 0.6, 0.25)
    assert genome_from_dict(json.loads(demo_genome.to_json()), space) == demo_genome
    targets, u = space.encode(demo_genome)
    assert targets == (1,) and u.shape == (16,) and np.all((u >= 0) & (u <= 1))
    back = space.decode(targets, u)
    assert back.targets == demo_genome.targets
    np.testing.assert_allclose(back.reals, demo_genome.reals, atol=1e-12)


def test_content_hash_depends_on_genes_and_settings(demo_genome):
    nudged = with_genes(demo_genome, t_end=demo_genome.shifts[0].t_end - 1e-9)
    assert demo_genome.content_hash("a") == dataclasses.replace(demo_genome).content_hash("a")
    assert demo_genome.content_hash("a") != demo_genome.content_hash("b")
    assert demo_genome.content_hash("a") != nudged.content_hash("a")


def test_repair_restores_constraints(space):
    u = np.full(16, 0.5)
    u[3:7] = [0.9, 0.2, 0.5, 0.1]        # times out of order
    u[10], u[13] = 0.8, 0.3               # TA_e > MA_e
    u[11], u[14] = 0.0, 0.0               # MA_h = 0
    u[0] = 1.7                            # outside [0, 1]
    r = space.repair_unit(u)
    assert np.all(np.diff(r[3:7]) >= 0) and r[0] == 1.0
    assert r[10] < r[13] and (r[10], r[13]) == pytest.approx((0.3, 0.8))
    genome = space.decode(0, r)
    assert genome.max[1] >= MIN_MAX_DEG
    space.validate(genome)
    assert np.array_equal(space.repair_unit(r), r)


def test_random_genomes_are_valid(space):
    rng = np.random.default_rng(1)
    for target in range(space.n_targets):
        for u in space.random_unit(50, rng):
            space.validate(space.decode(target, u))


def write(tmp_path, text):
    path = tmp_path / "g.json"
    path.write_text(text)
    return path


def mutated(**changes):
    data = json.loads(DEMO_GENOME.read_text())
    for key, value in changes.items():
        if "." in key:
            table, joint = key.split(".")
            data[table][joint] = value
        elif value is None:
            del data[key]
        else:
            data[key] = value
    return json.dumps(data, indent=1)


BAD = [
    (mutated(target="bus"), r"target 'bus' is not in the scene; choose one of road_right, car, pedestrian"),
    (mutated(t_in=1.0), r"t_in = 1 is out of range; allowed: \[2.2, 6\].*t_in must be >= t_start"),
    (mutated(t_end=9.0), r"t_end = 9 is out of range; allowed: \[4.3, 6\]"),
    (mutated(**{"blend.head": 1.5}), r"blend.head = 1.5 is out of range; allowed: \[0, 1\]"),
    (mutated(**{"max.eye": 50.0}), r"max.eye = 50 is out of range; allowed: \[1, 45\].*eye limit is 45"),
    (mutated(**{"threshold.chest": 30.0}), r"threshold.chest = 30 is out of range; allowed: 0 <= threshold.chest < max.chest \(30\)"),
    (mutated(offset=[0.0, 9.0, 0.0]), r"offset\[1\] = 9 is out of range; allowed: \[0, 1.45\].*car's offset box"),
    (mutated(offset=[0.0, 1.0]), r"offset must be a list of 3 numbers"),
    (mutated(t_start="soon"), r"t_start must be a number, got 'soon'"),
    (mutated(t_start=None), r"missing key 't_start'"),
    (mutated(speed=3), r"unknown key 'speed'"),
    (mutated(blend={"eye": 1.0}), r"blend must be an object with exactly the keys eye, head, chest"),
    ('{"target": "car",\n "offset": [0, 1, 0],,\n}', r"g.json:2: invalid JSON"),
    ("[1, 2]", r"must be a JSON object"),
    ("[" * 100_000 + "]" * 100_000, r"invalid genome JSON \(arrays or objects nested too deeply\)"),
    ('{"t_start": ' + "9" * 5000 + "}", r"invalid genome JSON \(a number too long\)"),
]


@pytest.mark.parametrize("text, message", BAD, ids=[m[:40] for _, m in BAD])
def test_bad_genome_json_names_file_and_key(tmp_path, space, text, message):
    path = write(tmp_path, text)
    with pytest.raises(GenomeError) as err:
        load_genome(path, space)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)
    assert re.search(message, str(err.value)), str(err.value)


def test_errors_name_the_line_of_the_key(tmp_path, space):
    text = mutated(**{"max.head": 500.0})
    line = next(n for n, row in enumerate(text.splitlines(), 1) if '"max"' in row or row.strip() == '"max": {')
    head_line = next(n for n, row in enumerate(text.splitlines(), 1) if n >= line and '"head"' in row)
    path = write(tmp_path, text)
    with pytest.raises(GenomeError, match=rf"g.json:{head_line}: max.head = 500 is out of range"):
        load_genome(path, space)


# ------------------------------------------------------------------------------ gaze sequences

DEMO_SEQUENCE = DEMO_GENOME.parent / "demo-sequence.json"


def sequence_text(*shift_changes, **top):
    """The demo sequence with changes per shift (dicts, None to leave a shift alone) and at the top."""
    data = json.loads(DEMO_SEQUENCE.read_text())
    for shift, changes in zip(data["shifts"], shift_changes):
        shift.update(changes or {})
    for key, value in top.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return json.dumps(data, indent=1)


def test_a_sequence_reads_and_writes_the_shifts_form(space):
    genome = load_genome(DEMO_SEQUENCE, space)
    assert genome.n_shifts == 2 and genome.targets == ("car", "pedestrian")
    data = json.loads(genome.to_json())
    assert set(data) == {"shifts", "blend", "threshold", "max"} and len(data["shifts"]) == 2
    assert set(data["shifts"][0]) == {"target", "offset", "t_start", "t_in", "t_out", "t_end"}
    assert genome_from_dict(data, space) == genome
    assert genome.content_hash() != load_genome(DEMO_GENOME, space).content_hash()


def test_one_shift_is_written_flat_and_read_in_either_form(space, demo_genome):
    """The paper's form stays the file form of one shift (so clip names and hashes do not change);
    a one-item shifts list is the same genome."""
    assert set(demo_genome.to_dict()) == {"target", "offset", "t_start", "t_in", "t_out", "t_end", "blend",
                                          "threshold", "max"}
    flat = json.loads(DEMO_GENOME.read_text())
    listed = {"shifts": [{k: flat.pop(k) for k in ("target", "offset", "t_start", "t_in", "t_out", "t_end")}], **flat}
    assert genome_from_dict(listed, space) == demo_genome
    assert demo_genome.canonical_json() == (
        '{"blend":{"chest":0.25,"eye":1.0,"head":0.6},"max":{"chest":30.0,"eye":35.0,"head":60.0},'
        '"offset":[0.0,0.9,0.4],"t_end":5.0,"t_in":2.9,"t_out":4.3,"t_start":2.2,'
        '"target":"car","threshold":{"chest":15.0,"eye":0.0,"head":5.0}}')


def five_shifts():
    one = {"target": "car", "offset": [0.0, 0.9, 0.4]}
    return [dict(one, target=("car", "pedestrian")[k % 2], t_start=k, t_in=k + 0.5, t_out=k + 0.6, t_end=k + 1.0)
            for k in range(5)]


BAD_SEQUENCES = [  # (genome text, (key, its occurrence) of the line the error names, or None; message)
    (sequence_text(None, {"t_start": 3.0}), ("t_start", 1), r"shifts\[1\].t_start = 3 is before shifts\[0\].t_out = 3.8: "
     r"shifts must be in time order.*make shifts\[1\].t_start >= 3.8"),
    (sequence_text(None, {"t_start": 3.8, "t_in": 4.2}), ("t_in", 1), r"shifts\[1\].t_in = 4.2 is before shifts\[0\].t_end "
     r"= 4.5.*make shifts\[1\].t_in >= 4.5 or shifts\[0\].t_end <= 4.2"),
    (sequence_text(None, {"target": "car", "offset": [0.0, 0.9, 0.4]}), ("target", 1), r"shifts\[1\].target 'car' is "
     r"the target of shifts\[0\] too.*set repeat_targets = true in the scene"),
    (sequence_text(target="car"), ("target", 2), r"'target' next to 'shifts': a genome is either the flat form of one "
     r"gaze shift or a 'shifts' list"),
    (sequence_text(shifts=five_shifts()), ("shifts", 0), r"shifts must be a list of 1 to 4 objects"),
    (sequence_text(shifts=[]), ("shifts", 0), r"shifts must be a list of 1 to 4 objects"),
    (sequence_text(None, {"speed": 1}), ("speed", 0), r"unknown key 'shifts\[1\].speed'; allowed: target, offset"),
    (sequence_text(None, {"t_end": 7.0}), ("t_end", 1), r"shifts\[1\].t_end = 7 is out of range; allowed: \[5.4, 6\]"),
    (sequence_text({"target": "bus"}), ("target", 0), r"shifts\[0\].target 'bus' is not in the scene"),
]


def line_of(text: str, key: str, occurrence: int) -> int:
    return [n for n, row in enumerate(text.splitlines(), 1) if f'"{key}":' in row][occurrence]


@pytest.mark.parametrize("text, where, message", BAD_SEQUENCES, ids=[m[:40] for _, _, m in BAD_SEQUENCES])
def test_bad_sequences_are_one_line_errors_with_the_fix(tmp_path, space, text, where, message):
    path = write(tmp_path, text)
    with pytest.raises(GenomeError) as err:
        load_genome(path, space)
    assert str(err.value).startswith(f"{path}:{line_of(text, *where)}: ") and "\n" not in str(err.value)
    assert re.search(message, str(err.value)), str(err.value)


def test_a_scene_that_allows_repeats_accepts_them(tmp_path, scene, space):
    repeats = dataclasses.replace(space, repeat_targets=True)
    genome = load_genome(write(tmp_path, sequence_text(None, {"target": "car", "offset": [0.0, 0.9, 0.4]})), repeats)
    assert genome.targets == ("car", "car")


def test_a_genome_of_other_shifts_than_asked_is_refused(space):
    with pytest.raises(GenomeError, match=r"demo-sequence.json: the genome has 2 gaze shifts and shifts asks for 1; "
                                          r"give shifts 2, or a genome of 1 gaze shift$") as e:
        load_genome(DEMO_SEQUENCE, space, shifts=1)
    assert e.value.options == ("shifts", "shifts")   # the CLI words them as --shifts
    assert load_genome(DEMO_SEQUENCE, space, shifts=2).n_shifts == 2
