"""Library messages say what happened and what is needed; only the front ends (gazeiga/cli/) name a
`gazeiga` command (issue 25: a served page has no commands, a library caller may have none)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from gazeiga.cli import cli

PACKAGE = Path(__file__).resolve().parent.parent / "gazeiga"
FRONT_ENDS = ("cli",)
# A command as messages name one: quoted (`gazeiga advance ...`) or after a verb (run gazeiga advance). Not "a
# gazeiga review folder" (a folder the review command wrote) or a page title ("gazeiga serve: RUN").
COMMAND = re.compile(r"(`|\b(?:run|with|use|try|see|then)\s+)gazeiga ("
                     + "|".join(sorted(map(re.escape, cli.commands), key=len, reverse=True)) + r")\b")


def _docstrings(tree: ast.AST) -> set:
    """The ids of the string nodes that are docstrings (documentation may name commands)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                found.add(id(first.value))
    return found


def library_strings():
    """(file:line, text) of every string literal outside the front ends and docstrings (f-string parts too)."""
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.relative_to(PACKAGE).parts[0] in FRONT_ENDS:
            continue
        tree = ast.parse(path.read_text(), str(path))
        skip = _docstrings(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
                yield f"{path.relative_to(PACKAGE.parent)}:{node.lineno}", node.value


def test_the_scan_sees_the_library_messages():
    texts = [text for _, text in library_strings()]
    assert len(texts) > 500 and any("not a gazeiga run" in t for t in texts)
    assert COMMAND.search("nothing was recorded: run `gazeiga vote` again")
    assert COMMAND.search("run gazeiga advance first") and COMMAND.search("with `gazeiga render-clip --scene`")
    assert not COMMAND.search("is not a gazeiga review folder")


def test_no_library_message_names_a_gazeiga_command():
    named = [f"{where}: {text!r}" for where, text in library_strings() if COMMAND.search(text)]
    assert not named, "library strings naming a gazeiga command (word it in cli/, carry an errors.Need):\n" + \
        "\n".join(named)
