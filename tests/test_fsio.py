import os
import time

import pytest

from gazeiga.fsio import PARTIAL_MARK, atomic_output, atomic_write_text, partial_path, sweep_partials


def test_atomic_write_replaces_whole_files_and_cleans_up_on_error(tmp_path):
    path = tmp_path / "a.txt"
    atomic_write_text(path, "one")
    with pytest.raises(RuntimeError):
        with atomic_output(path) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert path.read_text() == "one" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_partial_names_are_hidden_and_keep_the_suffix(tmp_path):
    p = partial_path(tmp_path / "clip.mp4")
    assert p.name.startswith(".clip") and PARTIAL_MARK in p.name and p.suffix == ".mp4"


def test_sweep_removes_only_old_partials(tmp_path):
    old, fresh, clip = partial_path(tmp_path / "a.mp4"), partial_path(tmp_path / "b.mp4"), tmp_path / "c.mp4"
    for p in (old, fresh, clip):
        p.write_bytes(b"x")
    past = time.time() - 7200
    os.utime(old, (past, past))
    os.utime(clip, (past, past))
    assert sweep_partials(tmp_path) == [old]
    assert fresh.exists() and clip.exists() and not old.exists()
    assert sweep_partials(tmp_path / "missing") == []
