"""The README's library example runs as it stands, and prints what its comments say."""

import ast
import re
import shutil
import subprocess
import sys

import pytest

from conftest import ROOT


def readme_example() -> str:
    section = (ROOT / "README.md").read_text(encoding="utf-8").split("## Using it as a library", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.timeout(900)  # its subprocess alone may take 300 s
def test_the_library_example_runs_from_the_repository_folder(tmp_path):
    shutil.copytree(ROOT / "scenes", tmp_path / "scenes")
    done = subprocess.run([sys.executable, "-c", readme_example()], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    steps, summary = done.stdout.splitlines()
    promised = re.search(r"print\(gazeiga\.advance\(run\)\.steps\)\s*# (.*)", readme_example()).group(1)
    assert ast.literal_eval(steps) == ast.literal_eval(promised)
    assert re.fullmatch(r"answer \d+\.\d\d degrees from the ideal after 70 votes", summary)
    assert (tmp_path / "renders" / "lib" / "journal.jsonl").is_file()
