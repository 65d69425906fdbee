"""A run in a shot: the character from his own file in the set made in Blender (tests/data/shots), a
generation rendered (tiny, for real), voted, advanced and exported; the export holds the shot,
best-gNNN-idI-shot.glb: the set's nodes where the set file puts them and him under his placement."""

import sys
from pathlib import Path

import numpy as np

from conftest import TINY, fill_ballot, invoke, prefers_higher_id
from gazeiga.formats.gltf_set import load_set
from gazeiga.formats.gltf_shot import CHARACTER_ROOT
from gazeiga.review.run import Run

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "formats"))
from test_gltf_shot import SET, shot_scene  # noqa: E402


def finished_run(tmp_path) -> Path:
    """A one-generation run on the shot scene, voted to its end; its export folder."""
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", shot_scene(tmp_path), "--seed", 5, "--generations", 1, "--workers", 1,
           "--silent", *TINY)
    while not Run(run_dir).state.finished:
        invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
        invoke("advance", run_dir, "--no-render")
    return run_dir


def test_a_run_in_a_shot_exports_the_shot(tmp_path):
    run_dir = finished_run(tmp_path)
    generation, ident = Run(run_dir).best()
    shot = run_dir / "export" / f"best-g{generation:03d}-id{ident}-shot.glb"
    assert shot.name in (run_dir / "export" / "export.json").read_text()
    out, the_set = load_set(shot), load_set(SET)
    times = [0.0, 1.0, 4.5]
    for name in ("Car", "Door", "Camera"):
        np.testing.assert_allclose(out.world(out.index(name), times), the_set.world(the_set.index(name), times),
                                   atol=1e-5)
    assert out.names[out.parents[out.index("Hips")]] == CHARACTER_ROOT
