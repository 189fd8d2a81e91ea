"""The command line's structure: one meaning per option name, thin commands, an instant ``--help``.

- every option string means one thing in every command that has it (same destination, action and value
  parser; the value's name in the help may say what is written, CSV or FOLDER), and every flag the library's errors name (``ironcal.errors.PARAM_FLAGS``) exists;
- no command module imports another command module (shared options and printing live in
  ``commands/options.py`` and ``commands/printing.py``);
- ``ironcal --help`` and each ``COMMAND --help`` import no scipy, matplotlib, rich, pyserial, the report
  package or the fit (a subprocess, so that nothing else in the test session has imported them);
- the command line runs BLAS on one thread unless the user set a thread count (``ironcal.blas_threads``).
"""

import argparse
import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ironcal import blas_threads
from ironcal.cli import build_parser
from ironcal.commands import COMMANDS
from ironcal.errors import PARAM_FLAGS

COMMANDS_DIR = Path(__file__).resolve().parents[1] / "src" / "ironcal" / "commands"
SHARED = {"options", "printing", "__init__"}


def _walk(parser: argparse.ArgumentParser, name: str, table: dict) -> None:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                _walk(sub, f"{name} {sub_name}".strip(), table)
            continue
        if isinstance(action, argparse._HelpAction):
            continue
        kind = (action.dest, type(action).__name__, getattr(action.type, "__name__", action.type))
        for option in action.option_strings:
            table.setdefault(option, {}).setdefault(kind, []).append(name)


def test_every_option_name_means_one_thing_across_commands():
    table: dict = {}
    _walk(build_parser(), "", table)
    mixed = {option: kinds for option, kinds in table.items() if len(kinds) > 1}
    assert not mixed, "options with different meanings in different commands:\n" + "\n".join(
        f"{option}: " + "; ".join(f"{k} in {', '.join(v)}" for k, v in kinds.items()) for option, kinds in mixed.items()
    )


def test_the_flags_the_library_names_exist():
    table: dict = {}
    _walk(build_parser(), "", table)
    for param, flag in PARAM_FLAGS.items():
        for part in flag.split("/"):
            if part.startswith("-"):
                assert part in table, f"{param} is shown as {part}, which no command has"


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


@pytest.mark.parametrize("module", sorted(p.stem for p in COMMANDS_DIR.glob("*.py") if p.stem not in SHARED))
def test_no_command_module_imports_another(module):
    others = {f"ironcal.commands.{m}" for m in COMMANDS if m != module}
    imported = _imported_modules(COMMANDS_DIR / f"{module}.py")
    assert not imported & others, f"commands/{module}.py imports {sorted(imported & others)}"


def test_the_registered_commands_are_the_modules():
    modules = {p.stem for p in COMMANDS_DIR.glob("*.py")} - SHARED
    assert modules == set(COMMANDS)


HEAVY = ("scipy", "matplotlib", "rich", "serial", "ironcal.report", "ironcal.pipeline", "ironcal.fit.auto")


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["fit", "--help"], ["acquire", "--help"]])
def test_help_imports_nothing_heavy(argv):
    code = (
        "import sys\nfrom ironcal.cli import main\n"
        f"assert main({argv!r}) == 0\n"
        f"print('HEAVY:' + ','.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    heavy = result.stdout.rsplit("HEAVY:", 1)[1].strip()
    assert heavy == "", f"{argv} imported {heavy}"


_THREADS = (
    "import os\nfrom ironcal.cli import main\nassert main(['--version']) == 0\n"
    "print('THREADS:' + ','.join(f'{k}={os.environ.get(k)}' for k in "
    "('OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS', 'OMP_NUM_THREADS')))"
)


@pytest.mark.parametrize(
    ("user", "expected"),
    [
        ({}, "OPENBLAS_NUM_THREADS=1,MKL_NUM_THREADS=1,OMP_NUM_THREADS=None"),
        ({"OPENBLAS_NUM_THREADS": "2"}, "OPENBLAS_NUM_THREADS=2,MKL_NUM_THREADS=None,OMP_NUM_THREADS=None"),
        ({"OMP_NUM_THREADS": "4"}, "OPENBLAS_NUM_THREADS=None,MKL_NUM_THREADS=None,OMP_NUM_THREADS=4"),
    ],
)
def test_the_command_line_runs_blas_on_one_thread_unless_the_user_chose(user, expected):
    env = {k: v for k, v in os.environ.items() if k not in blas_threads.USER_SETTINGS} | user
    result = subprocess.run([sys.executable, "-c", _THREADS], capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.rsplit("THREADS:", 1)[1].strip() == expected


def test_the_thread_default_leaves_a_process_with_numpy_alone():
    import numpy  # noqa: F401  (loaded: a thread count set now would not apply)

    environ: dict[str, str] = {}
    assert not blas_threads.limit(environ)
    assert environ == {}
