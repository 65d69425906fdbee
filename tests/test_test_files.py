"""The suite's own shape: test modules are imported by basename (the folders hold no __init__.py), so two
test files of one name in two folders would break collection of the second."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def test_no_two_test_files_share_a_basename():
    by_name = defaultdict(list)
    for path in TESTS.rglob("test_*.py"):
        by_name[path.name].append(path.relative_to(TESTS).as_posix())
    shared = {name: sorted(paths) for name, paths in by_name.items() if len(paths) > 1}
    assert not shared, f"test files sharing a basename (rename one of each): {shared}"
