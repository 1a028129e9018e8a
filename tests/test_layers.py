"""The package's layers are checked, not promised: the import-linter contracts in
pyproject.toml ([tool.importlinter]: the folders' order, and no circles within a folder) hold
for the package as it is, and an upward import added to a copy of it breaks them with a
message naming that import. import-linter comes with the ``test`` extra (CI installs it).
And the tree stays one a reader can follow: a few modules at the top, none of them long."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = os.path.join(ROOT, "evojax_morph")


def test_few_modules_at_the_top_and_none_long():
    top = sorted(f for f in os.listdir(PACKAGE) if f.endswith(".py") and f not in ("__init__.py", "__main__.py"))
    assert len(top) <= 8, top  # the rest lives in the layers' folders
    long = {}
    for folder, _, names in os.walk(PACKAGE):
        for name in names:
            if name.endswith(".py"):
                with open(os.path.join(folder, name), encoding="utf-8") as f:
                    n = sum(1 for _ in f)
                if n > 500:
                    long[os.path.relpath(os.path.join(folder, name), ROOT)] = n
    assert not long, f"modules over 500 lines (split them by job): {long}"


def _needs_import_linter():
    pytest.importorskip("importlinter", reason="needs import-linter to check the layers: pip install -e '.[test]' "
                                               "(or pip install import-linter)")


def _lint(root: str) -> subprocess.CompletedProcess:
    """lint-imports on the package under ``root`` with its pyproject.toml's contracts (no
    cache written into the tree)."""
    code = ("import sys; from importlinter.cli import lint_imports; "
            "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))")
    env = {**os.environ, "PYTHONPATH": root}
    return subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True,
                          timeout=300)


def test_the_import_contracts_hold():
    _needs_import_linter()
    p = _lint(ROOT)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "2 kept, 0 broken" in p.stdout, p.stdout


def test_an_upward_import_breaks_the_layers_contract_naming_it(tmp_path):
    """body/genome.py importing the command line (a layer far above it) fails the check, and
    the report names the importer and the imported module; a circle inside a folder fails the
    other contract."""
    _needs_import_linter()
    shutil.copytree(os.path.join(ROOT, "evojax_morph"), tmp_path / "evojax_morph",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(os.path.join(ROOT, "pyproject.toml"), tmp_path / "pyproject.toml")
    genome = tmp_path / "evojax_morph" / "body" / "genome.py"
    genome.write_text(genome.read_text() + "\n\ndef _upward():\n    from evojax_morph.cli import main  # noqa: F401\n")
    p = _lint(str(tmp_path))
    assert p.returncode == 1, p.stdout + p.stderr
    assert "BROKEN" in p.stdout and "evojax_morph.body.genome -> evojax_morph.cli.main" in p.stdout, p.stdout

    genome.write_text(genome.read_text().replace("from evojax_morph.cli import main", "from evojax_morph.body import padded"))
    p = _lint(str(tmp_path))  # padded imports genome: a circle in body/
    assert p.returncode == 1 and "No cycles are allowed in evojax_morph.body" in p.stdout, p.stdout


def test_the_command_line_imports_no_loop_until_it_trains():
    """The exit codes and the commands' table sit below the loop: reading the command line
    (and so `mjcf`, `pack`, `--help`) imports neither the loop, the evolver nor JAX."""
    code = ("import json, sys; from evojax_morph.cli import main; "
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith(('evojax_morph.loop', 'evojax_morph.evolve', "
            "'evojax_morph.td3', 'jax')))))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": ROOT})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout


def test_no_function_takes_more_than_8_parameters():
    """Data travels as records (GenerationRecord, Video, Simulator + Wiring, a TrainState),
    not as long argument lists: no function or method of the package takes more than 8."""
    import ast

    long = []
    for folder, _, names in os.walk(PACKAGE):
        for name in (n for n in names if n.endswith(".py")):
            path = os.path.join(folder, name)
            with open(path, encoding="utf-8") as f:
                tree = ast.parse(f.read())
            for node in ast.walk(tree):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    a = node.args
                    params = [*a.posonlyargs, *a.args, *a.kwonlyargs, *filter(None, (a.vararg, a.kwarg))]
                    n = len([p for p in params if p.arg not in ("self", "cls")])
                    if n > 8:
                        long.append(f"{os.path.relpath(path, ROOT)}:{node.lineno} {node.name} ({n})")
    assert not long, long
