"""Library messages say what happened and what is needed; only the front ends (gazeiga/cli/) name a
`gazeiga` command (issue 25: a served page has no commands, a library caller may have none) or an option
(issue 33: a library error carries the setting it names as an `errors.Option`, which the CLI words)."""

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


# An option as a command line spells it (`--shifts`, `--max-votes`).
OPTION = re.compile(r"--[a-z]")
# The functions whose job is to write a `gazeiga` command line (a render-farm job's), not a message.
COMMAND_LINES = {"cli_args", "job_command"}
# Other programs' options a message may tell the user to give (a `dask worker` they start themselves).
FOREIGN = ("--nthreads",)


def _command_lines(tree: ast.AST) -> set:
    """The ids of the string nodes inside the functions that build command lines."""
    return {id(node) for fn in ast.walk(tree) if isinstance(fn, ast.FunctionDef) and fn.name in COMMAND_LINES
            for node in ast.walk(fn)}


def _docstrings(tree: ast.AST) -> set:
    """The ids of the string nodes that are docstrings (documentation may name commands)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                found.add(id(first.value))
    return found


def library_strings(skip_command_lines: bool = False):
    """(file:line, text) of every string literal outside the front ends and docstrings (f-string parts too),
    and outside the command-line builders if `skip_command_lines`."""
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.relative_to(PACKAGE).parts[0] in FRONT_ENDS:
            continue
        tree = ast.parse(path.read_text(), str(path))
        skip = _docstrings(tree) | (_command_lines(tree) if skip_command_lines else set())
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


def _names_an_option(text: str) -> bool:
    for foreign in FOREIGN:
        text = text.replace(foreign, "")
    return bool(OPTION.search(text))


def test_the_option_scan_sees_options_and_skips_only_command_lines():
    assert _names_an_option("give --shifts 2") and _names_an_option("(leave out --max-votes)")
    assert not _names_an_option("dask worker tcp://h:8786 --nthreads 1") and not _names_an_option("a -- b")
    everything = [text for _, text in library_strings()]
    messages = [text for _, text in library_strings(skip_command_lines=True)]
    assert "--scene" in everything and "--scene" not in messages   # job_command's argv
    assert len(everything) - len(messages) < 20


def test_no_library_message_names_an_option():
    named = [f"{where}: {text!r}" for where, text in library_strings(skip_command_lines=True)
             if _names_an_option(text)]
    assert not named, "library strings naming a command-line option (carry an errors.Option, the CLI words it):\n" + \
        "\n".join(named)
