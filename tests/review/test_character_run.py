"""A run on a glTF character: a generation rendered (tiny, for real), voted, advanced and exported; the
export holds the character's GLB (the input plus one gaze clip) beside the BVH."""

import sys
from pathlib import Path

from conftest import TINY, fill_ballot, invoke, prefers_higher_id
from gazeiga.formats.gltf_reader import load_gltf
from gazeiga.formats.gltf_writer import ANIMATION_NAME
from gazeiga.review.run import Run

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "formats"))
from synthetic_gltf import write_gltf  # noqa: E402
from test_gltf_export import scene_file  # noqa: E402


def test_a_generation_on_a_gltf_character_is_rendered_voted_advanced_and_exported(tmp_path):
    write_gltf(tmp_path, matrix_node=True)     # one root node: a BVH of its tree too
    scene = scene_file(tmp_path, mesh="hero.gltf")
    run_dir = tmp_path / "run"
    invoke("new", run_dir, "--scene", scene, "--seed", 5, "--generations", 1, "--workers", 1, "--silent", *TINY)
    assert (run_dir / "hero.gltf").exists() and (run_dir / "hero.bin").exists()
    assert list((run_dir / "pairs").glob("*.mp4"))             # round 1's pairs, on its own mesh
    while not Run(run_dir).state.finished:
        invoke("ingest", run_dir, fill_ballot(run_dir, "ann", prefers_higher_id, tmp_path / "v.csv"))
        invoke("advance", run_dir, "--no-render")
    generation, ident = Run(run_dir).best()
    stem = f"best-g{generation:03d}-id{ident}"
    export = run_dir / "export"
    assert (export / f"{stem}.bvh").exists()
    before, after = load_gltf(tmp_path / "hero.gltf"), load_gltf(export / f"{stem}.glb")
    assert [c.name for c in after.clips] == [c.name for c in before.clips] + [ANIMATION_NAME]
    assert after.names == before.names and after.mesh.n_triangles == before.mesh.n_triangles
