"""The public API (``evojax_morph.__all__``, docs/api.md): every name resolves and says what it
is, the page names them all, its example runs, and importing the package imports no JAX."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile

import numpy as np
import pytest

import evojax_morph

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAGE = os.path.join(ROOT, "docs", "api.md")


def _page() -> str:
    with open(PAGE, encoding="utf-8") as f:
        return f.read()


def _example() -> str:
    """The page's example: the first python block under its "## Example" heading."""
    section = _page().split("\n## Example\n", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.parametrize("name", evojax_morph.__all__)
def test_every_public_name_resolves_and_says_what_it_is(name):
    obj = getattr(evojax_morph, name)
    module, attribute, what = evojax_morph.PUBLIC[name]
    assert obj is getattr(sys.modules[module], attribute)
    doc = (obj.__doc__ or "").strip()
    # a dataclass without a docstring gets its signature as one: "Genome(body: ..., legs: ...)"
    assert doc and not doc.startswith(f"{obj.__name__}("), f"{name}: no docstring"
    assert what and "\n" not in what
    assert re.search(rf"^\| `{name}` \|", _page(), re.M), f"docs/api.md has no row for {name}"


def test_the_names_are_the_packages_and_none_is_a_module():
    assert len(set(evojax_morph.__all__)) == len(evojax_morph.__all__) == len(evojax_morph.PUBLIC)
    assert set(evojax_morph.__all__) <= set(dir(evojax_morph))
    modules = {os.path.splitext(f)[0] for f in os.listdir(os.path.dirname(evojax_morph.__file__))}
    assert not modules & set(evojax_morph.__all__)  # importing one would replace the name
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        evojax_morph.nothing  # noqa: B018


def test_the_page_lists_only_public_names():
    rows = re.findall(r"^\| `(\w+)` \|", _page(), re.M)
    assert rows == evojax_morph.__all__


# what each name costs to import, in a fresh interpreter: (names, whether jax comes with them)
LIGHT = [n for n in evojax_morph.__all__ if n not in ("MorphEnv", "make_population_train", "run")]


@pytest.mark.parametrize("names, jax", [([], False), (LIGHT, False), (["run"], True)])
def test_importing_the_package_imports_no_jax(names, jax):
    """The package and its genome, MJCF, config and run-directory names leave JAX and
    MuJoCo's MJX unimported (the command line parses before either loads); the loop brings
    JAX in, which is what makes the other case's "no" a finding."""
    code = (f"import json, sys, evojax_morph; [getattr(evojax_morph, n) for n in {names!r}]; "
            "print(json.dumps([m for m in ('jax', 'mujoco.mjx') if m in sys.modules]))")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": ROOT, "JAX_PLATFORMS": "cpu"})
    assert p.returncode == 0, p.stderr[-2000:]
    loaded = json.loads(p.stdout.strip().splitlines()[-1])
    assert loaded == (["jax", "mujoco.mjx"] if jax else []), loaded


def test_the_pages_example_runs(tmp_path, monkeypatch, capsys):
    """The example as written, in this process, its training replaced by a stand-in (the same
    as the notebook's test: no MJX compile; real training is the smoke run's test): every
    name it uses, the run directory it writes and reads back."""
    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n = len(cohort.trained)
        fitness = np.arange(n, dtype=np.float64)
        return Rows(fitness, fitness[:, None], np.full((n, 1), float(steps)), {"w": np.zeros((n, 3))}), None

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    code = _example()
    assert len(code.strip().splitlines()) <= 15
    exec(compile(code, PAGE, "exec"), {})
    out = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(r"8 motors; \d+ characters of MJCF", out[0]), out[0]
    assert out[1] == "4 bodies; 197 observations, 12 actions", out[1]
    assert out[-1] == "['evolved', 'evolved', 'evolved', 'evolved', 'baseline:ant'] [0. 1. 2. 3. 4.] True", out[-1]
    assert [p.name for p in tmp_path.iterdir()] and list(tmp_path.glob("*/run/gen_000/fitness.csv"))


# What benchmarks/ and notebooks/ still import from inside the package, file by file: a shrinking
# list. A file that starts importing another module fails (use the public names, or add it here
# and say why in the commit); one that stops fails until its entry goes, so the list stays true.
INTERNAL = {
    "benchmarks/common.py": "body.genome body.template fields sim.cpu tasks",
    "benchmarks/fidelity.py": "body.template",
    "benchmarks/parity.py": "body.mjx_warp store.generation store.paused store.run_config store.rundir",
    "benchmarks/physics.py": "body.mjx_warp body.padded body.template",
    "benchmarks/peers.py": "sim.cpu",
    "benchmarks/train_throughput.py": "td3.learner td3.networks td3.replay",
    "notebooks/explore_batched_run.ipynb": "view.draw view.gl view.query view.render",
}


def _source(path: str) -> str:
    if not path.endswith(".ipynb"):
        with open(path, encoding="utf-8") as f:
            return f.read()
    with open(path, encoding="utf-8") as f:
        cells = [c for c in json.load(f)["cells"] if c["cell_type"] == "code"]
    lines = "\n".join("".join(c["source"]) for c in cells).splitlines()
    return "\n".join(line for line in lines if not line.lstrip().startswith(("%", "!")))  # IPython's magics


def internal_imports(source: str) -> set[str]:
    """The package's modules (less ``evojax_morph.``) that ``source`` imports other than through
    the public names: ``from evojax_morph.body import genome`` is ``body.genome``."""
    import ast
    import importlib.util

    def module(name: str) -> bool:
        try:
            return importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:
            return False

    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").split(".")[0] == "evojax_morph":
            for a in node.names:
                if not (node.module == "evojax_morph" and a.name in evojax_morph.PUBLIC):
                    found.add(f"{node.module}.{a.name}" if module(f"{node.module}.{a.name}") else node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("evojax_morph.")}
    return {m.removeprefix("evojax_morph.") for m in found}


def test_benchmarks_and_notebooks_import_the_public_api_or_what_is_listed():
    files = [f"{d}/{n}" for d in ("benchmarks", "notebooks") for n in sorted(os.listdir(os.path.join(ROOT, d)))
             if n.endswith((".py", ".ipynb"))]
    got = {f: " ".join(sorted(m)) for f in files if (m := internal_imports(_source(os.path.join(ROOT, f))))}
    new = {f: sorted(set(m.split()) - set(INTERNAL.get(f, "").split())) for f, m in got.items()}
    assert not {f: m for f, m in new.items() if m}, "import these through `evojax_morph`'s public names (docs/api.md)"
    assert got == INTERNAL, "a file imports less of the package's inside than INTERNAL says: shorten its entry"


def test_an_inside_import_is_found():
    src = ("import evojax_morph as em\nfrom evojax_morph import EnvConfig, fields\n"
           "def f():\n    from evojax_morph.body import genome as G, mjcf\n    import evojax_morph.sim.cpu\n")
    assert internal_imports(src) == {"fields", "body.genome", "body.mjcf", "sim.cpu"}
