"""The package's layers are checked, not promised: the import-linter contracts in
pyproject.toml ([tool.importlinter]: the folders' order, and no circles within a folder) hold
for the package as it is, and an upward import added to a copy of it breaks them with a
message naming that import. import-linter comes with the ``test`` extra (CI installs it).
And the tree stays one a reader can follow: a few modules at the top, none of them long. The
scripts of benchmarks/ are held too: they import the package as installed (no sys.path edits)
and share helpers only through benchmarks/common.py; the
entry point, ``python -m benchmarks``, runs the scripts in their own processes and imports none."""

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
    # the entries (train, render, report, mjcf), config, and the bottom (errors, stop, fields, files):
    # the rest lives in the layers' folders
    assert len(top) <= 9, top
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


# Who may call files.py's writers: store/ (every file of a run directory), and three writers of
# files the user names or views derive (a genome file, an exported MJCF, the HTML report).
WRITERS_OUTSIDE_STORE = {"body/genome.py", "cli/mjcf.py", "view/report.py"}


def test_only_store_writes_the_run_directory():
    """Every run-directory file is written by store/: no other module calls files.py's writers
    (atomic_write, write_json, write_npz) but the three named above."""
    import ast

    writers = {"atomic_write", "write_json", "write_npz"}
    found = set()
    for folder, _, names in os.walk(PACKAGE):
        for name in (n for n in names if n.endswith(".py")):
            path = os.path.join(folder, name)
            rel = os.path.relpath(path, PACKAGE).replace(os.sep, "/")
            with open(path, encoding="utf-8") as f:
                tree = ast.parse(f.read())
            for node in ast.walk(tree):
                called = node.func if isinstance(node, ast.Call) else None
                name_ = getattr(called, "attr", None) or getattr(called, "id", None)
                if name_ in writers and not rel.startswith("store/") and rel != "files.py":
                    found.add(rel)
    assert found == WRITERS_OUTSIDE_STORE, found


# ---------------------------------------------------------------------------------------
# benchmarks/: scripts run from the repository root, not a second package

BENCHMARKS = os.path.join(ROOT, "benchmarks")
SHARED = "common"  # the one module of benchmarks/ that the others import helpers from
ENTRY = "__main__"  # python -m benchmarks: runs scripts by path, in their own process; imports none
# The few names of a script that another script may use: each is a whole program that the
# other runs in its own process, not a helper (a helper goes into common.py).
ENTRY_POINTS = {
    # the paper's loop, timed by end_to_end.py and train_throughput.py; rejax, by train_throughput.py
    "peers": {"reference_steps_per_s", "rejax_measure"},
    "parity": {"main"},  # results_doc.py runs `parity.py compare ...` and keeps its output
}


def benchmark_problems(folder: str) -> list[str]:
    """What breaks the benchmarks' rule in ``folder``'s scripts: a mention of ``sys.path`` in
    code (the package comes installed or from PYTHONPATH; a script's own folder is on the path
    already), a relative import, and a name used from a sibling script other than a public name
    of common.py or one of ENTRY_POINTS (by ``from X import n`` or by ``X.n`` after ``import X``,
    however deep in the file). common.py imports no other script and defines no ``_private``
    top-level name."""
    import ast

    scripts = sorted(n[:-3] for n in os.listdir(folder) if n.endswith(".py"))
    problems = []
    for name in scripts:
        path = os.path.join(folder, name + ".py")
        with open(path, encoding="utf-8") as f:
            tree = ast.parse(f.read(), path)

        def bad(node, what):
            problems.append(f"benchmarks/{name}.py:{node.lineno}: {what}")

        def use(node, module, attr):
            if module == name:
                return
            if name == SHARED:
                bad(node, f"{name}.py imports {module}.{attr}: it imports no other script")
            elif module == SHARED:
                if attr == "*" or attr.startswith("_"):
                    bad(node, f"uses {module}.{attr}: only common.py's public names")
            elif attr not in ENTRY_POINTS.get(module, ()):
                bad(node, f"uses {module}.{attr} of the script {module}.py: put a shared helper in common.py")

        aliases = {}  # a sibling imported whole: the name it is bound to -> the script
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr == "path" and getattr(node.value, "id", None) == "sys":
                bad(node, "touches sys.path")
            elif isinstance(node, ast.ImportFrom) and node.level:
                bad(node, "a relative import")
            elif isinstance(node, ast.ImportFrom) and node.module == "sys" and any(a.name == "path" for a in node.names):
                bad(node, "touches sys.path")
            elif isinstance(node, (ast.Import, ast.ImportFrom)) and _package_siblings(node):
                for sibling in sorted(_package_siblings(node)):
                    bad(node, f"imports benchmarks.{sibling}: the entry point runs a script in its own process")
            elif isinstance(node, ast.ImportFrom) and node.module.split(".")[0] in scripts:
                for a in node.names:
                    use(node, node.module, a.name)
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] in scripts:
                        aliases[a.asname or a.name] = a.name
                        if name == SHARED:
                            bad(node, f"{name}.py imports {a.name}: it imports no other script")
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
                use(node, aliases[node.value.id], node.attr)
        if name == SHARED:
            for node in tree.body:
                targets = ([node] if isinstance(node, (ast.FunctionDef, ast.ClassDef)) else
                           node.targets if isinstance(node, ast.Assign) else
                           [node.target] if isinstance(node, ast.AnnAssign) else [])
                for t in targets:
                    n = getattr(t, "name", getattr(t, "id", ""))
                    if n.startswith("_"):
                        bad(node, f"{name}.py defines {n}: its names are public")
    return problems


def _package_siblings(node) -> set[str]:
    """The modules of benchmarks/ that ``import benchmarks.X`` / ``from benchmarks(.X) import ...``
    names (what the entry point, run as ``python -m benchmarks``, would import)."""
    import ast

    if isinstance(node, ast.Import):
        return {a.name.split(".")[1] for a in node.names if a.name.startswith("benchmarks.")}
    parts = (node.module or "").split(".")
    if parts[0] != "benchmarks" or node.level:
        return set()
    return {parts[1]} if len(parts) > 1 else {a.name for a in node.names}


def test_the_benchmarks_import_the_package_and_share_only_common():
    """No benchmark edits sys.path or reaches into another script: what several share is a
    public name of benchmarks/common.py, and a script uses another only through its entry point
    (ENTRY_POINTS)."""
    assert os.path.isfile(os.path.join(BENCHMARKS, SHARED + ".py"))
    assert benchmark_problems(BENCHMARKS) == []


def test_the_benchmarks_rule_names_what_breaks_it(tmp_path):
    for name in os.listdir(BENCHMARKS):
        if name.endswith(".py"):
            shutil.copy(os.path.join(BENCHMARKS, name), tmp_path / name)
    with open(tmp_path / "fidelity.py", "a", encoding="utf-8") as f:
        f.write("\n\ndef _broken():\n    import sys\n    sys.path.insert(0, '..')\n"
                "    from physics import ant_bodies  # noqa: F401\n    from common import _hidden  # noqa: F401\n"
                "    import parity as p\n    return p.snap\n")
    with open(tmp_path / "common.py", "a", encoding="utf-8") as f:
        f.write("\n\n_cache = {}\n\n\ndef helper():\n    import fidelity\n    return fidelity.run_mjx\n")
    with open(tmp_path / "__main__.py", "a", encoding="utf-8") as f:
        f.write("\n\ndef _inline():\n    from benchmarks import physics  # noqa: F401\n")
    problems = "\n".join(benchmark_problems(str(tmp_path)))
    for want in ("fidelity.py", "touches sys.path"), ("fidelity.py", "physics.ant_bodies of the script physics.py"), \
            ("fidelity.py", "common._hidden"), ("fidelity.py", "parity.snap"), ("common.py", "defines _cache"), \
            ("common.py", "imports fidelity.run_mjx"), ("__main__.py", "imports benchmarks.physics"):
        assert any(want[0] in line and want[1] in line for line in problems.splitlines()), (want, problems)
    assert "parity.main" not in problems and "peers" not in problems


def test_a_benchmark_starts_from_the_repository_root():
    """`python benchmarks/X.py` as documented: the script's folder gives it common.py, the
    package comes from PYTHONPATH (as benchmarks/gpu_env.sh sets it) or an install."""
    script = os.path.join("benchmarks", "parity.py")
    out = subprocess.run([sys.executable, script, "share", "--help"], cwd=ROOT, capture_output=True, text=True,
                         timeout=300, env={**os.environ, "PYTHONPATH": ROOT})
    assert out.returncode == 0 and "--seeds" in out.stdout, out.stdout + out.stderr


def test_no_tracked_text_file_holds_a_merge_conflict():
    # a merge once committed its markers into a results log: nothing read them until a reader did
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True)
    if listed.returncode:
        pytest.skip("not a git checkout")
    markers = ("<<<<<<< ", "=======\n", ">>>>>>> ")
    found = []
    for path in listed.stdout.decode().split("\0"):
        if not path.endswith((".py", ".md", ".sh", ".toml", ".txt", ".queue", ".cfg", ".ipynb")):
            continue
        try:
            with open(os.path.join(ROOT, path), encoding="utf-8") as f:
                lines = f.readlines()
        except (OSError, UnicodeDecodeError):
            continue
        found += [f"{path}:{i + 1}" for i, line in enumerate(lines) if line.startswith(markers)]
    assert not found, f"merge conflict markers in {found}"
