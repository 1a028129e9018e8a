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
