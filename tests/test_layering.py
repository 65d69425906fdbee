"""The package's layering (import-linter contracts in pyproject.toml) and what `import gazeiga` loads."""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

LINT = Path(sys.executable).with_name("lint-imports")


def lint(package_parent: Path, config: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(package_parent)}
    return subprocess.run([str(LINT), "--no-cache", "--config", str(config)], cwd=package_parent, env=env,
                          capture_output=True, text=True)


def test_the_package_keeps_every_layering_contract():
    result = lint(ROOT, ROOT / "pyproject.toml")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


@pytest.mark.parametrize("module, line, broken", [
    ("anim/gaze.py", "import OpenGL", "The animation and GA cores import only numpy"),
    ("ga/operators.py", "from gazeiga.render import clip", "Stages are layered"),
    ("review/status.py", "import pyrender", "Only the render backend imports OpenGL and pyrender"),
    ("review/status.py", "from gazeiga.render import backend", "The review stage never imports the renderer's GL"),
    ("ga/votes.py", "from gazeiga.ga import tournament", "No import cycles"),
])
def test_a_forbidden_import_breaks_its_contract(tmp_path, module, line, broken):
    """The contracts can fail: the same package with one forbidden import added is rejected."""
    copy = tmp_path / "gazeiga"
    shutil.copytree(ROOT / "gazeiga", copy, ignore=shutil.ignore_patterns("__pycache__"))
    path = copy / module
    path.write_text(path.read_text().replace("from __future__ import annotations\n",
                                             f"from __future__ import annotations\n{line}  # noqa\n", 1))
    if "cycles" in broken:  # tournament must import votes too for a cycle
        t = copy / "ga/tournament.py"
        t.write_text(t.read_text().replace("from __future__ import annotations\n",
                                           "from __future__ import annotations\nfrom gazeiga.ga import votes  # noqa\n", 1))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    result = lint(tmp_path, tmp_path / "pyproject.toml")
    assert result.returncode != 0
    assert broken in result.stdout.replace("\n", " ") and "BROKEN" in result.stdout


# What the plain scene may import: it sits at the bottom of anim/ (issue 33), under everything that places,
# animates or frames it.
SCENE_MAY_IMPORT = {"__future__", "dataclasses", "numpy", "gazeiga.anim.geometry", "gazeiga.anim.trajectory",
                    "gazeiga.errors", "gazeiga.values"}


def imported(source: str) -> set:
    """The modules a Python source imports (`from gazeiga.anim import geometry` -> gazeiga.anim.geometry)."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            package = node.module or ""
            found |= {f"{package}.{a.name}" if package == "gazeiga.anim" else package for a in node.names}
    return found


def id_calls(source: str) -> list:
    """Lines calling the builtin id(): a cache keyed by an object's identity (issue 33: the placed scene
    owns what was derived from it instead)."""
    return [n.lineno for n in ast.walk(ast.parse(source))
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "id"]


def test_the_scene_is_plain_data_at_the_bottom_of_anim():
    assert imported((ROOT / "gazeiga/anim/scene.py").read_text()) <= SCENE_MAY_IMPORT
    planted = "from __future__ import annotations\nfrom gazeiga.anim.camera import main_poses\n"
    assert not imported(planted) <= SCENE_MAY_IMPORT


def test_no_module_keeps_a_cache_keyed_by_identity():
    found = {str(p.relative_to(ROOT)): id_calls(p.read_text()) for p in (ROOT / "gazeiga").rglob("*.py")}
    assert {p: lines for p, lines in found.items() if lines} == {}
    assert id_calls("_SOLVED = {}\ndef solved(scene):\n    return _SOLVED.setdefault(id(scene), 1)\n") == [3]


def test_importing_the_library_loads_no_gl_meshes_or_plotting():
    code = ("import sys, gazeiga, gazeiga.cli, gazeiga.review.run, gazeiga.review.export, gazeiga.review.rendering, "
            "gazeiga.farm, gazeiga.ga.simulate\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'OpenGL', 'pyrender', 'trimesh', 'matplotlib', 'distributed'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_the_main_types_are_reexported_lazily():
    import gazeiga

    assert gazeiga.Run.__module__ == "gazeiga.review.run" and gazeiga.RenderSettings().gl == "osmesa"
    assert set(gazeiga.__all__) >= {"Scene", "Genome", "GenomeSpace", "IGAConfig", "Run", "RenderSettings"}
    with pytest.raises(AttributeError):
        gazeiga.nope


def test_the_code_is_clean_of_unused_names_and_unsorted_imports():
    result = subprocess.run([str(Path(sys.executable).with_name("ruff")), "check", "--no-cache", "gazeiga", "tests",
                             "benchmarks"], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout


@pytest.mark.parametrize("source, rule", [("x = 1\n\n\n\ny = 2\n", "E303"), ("x = 1 \n", "W291"),
                                          ("x = 1\n\n", "W391")])
def test_the_lint_also_catches_blank_lines_and_stray_whitespace(tmp_path, source, rule):
    sample = tmp_path / "sample.py"
    sample.write_text(source)
    result = subprocess.run([str(Path(sys.executable).with_name("ruff")), "check", "--no-cache", "--output-format",
                             "json", "--config", str(ROOT / "pyproject.toml"), str(sample)],
                            capture_output=True, text=True)
    assert [found["code"] for found in json.loads(result.stdout)] == [rule]
