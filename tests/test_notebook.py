"""notebooks/explore_batched_run.ipynb runs top to bottom (nbclient, a real Jupyter kernel).

Given a run directory (``EXPLORE_RUN_DIR``) the notebook explores it without training:
here a copy of the session's smoke run (tests/conftest.py), whose every view it shows.
Without one it trains its own tiny run, which would compile programs of its own for
minutes: that cell runs here in-process with the training stubbed, so what it hands
``evojax_morph.run`` is checked without the compile, and so is the removal of its temporary
folder when the interpreter exits. It runs without OpenGL too (the MuJoCo views skipped, saying
why). The executed copies, outputs included, are kept in ``test-artifacts/``.
"""

from __future__ import annotations

import os
import re

import nbformat
from nbclient import NotebookClient

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOK = os.path.join(ROOT, "notebooks", "explore_batched_run.ipynb")
ARTIFACTS = os.path.join(ROOT, "test-artifacts")


def _code(nb) -> str:
    return "\n".join(c.source for c in nb.cells if c.cell_type == "code")


def test_notebook_uses_the_public_api_only():
    """Names of ``evojax_morph.__all__`` (docs/api.md), and the ``view`` modules that draw a run."""
    import evojax_morph

    nb = nbformat.read(NOTEBOOK, as_version=4)
    src = _code(nb)
    imported = re.findall(r"from evojax_morph(?:\.(\w+))? import ([\w, ]+)", src)
    assert imported, "the notebook imports nothing from evojax_morph"
    assert len(imported) == src.count("evojax_morph"), "an import of the package the pattern above does not read"
    for module, names in imported:
        names = {n.strip() for n in names.split(",")}
        assert (module == "" and names <= set(evojax_morph.__all__)) or (module == "view" and not any(
            n.startswith("_") for n in names)), (module, names)
    assert not re.search(r"\b(api|config|rundir|train)\._", src), "private attribute used"
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit the notebook without outputs"


def _execute(smoke_run, tmp_path, monkeypatch, artifact: str):
    """The notebook run in a real kernel on a copy of the session's smoke run; its cells."""
    run_dir = smoke_run.copy("run", tmp_path / "run")
    monkeypatch.setenv("EXPLORE_RUN_DIR", run_dir)  # a trained run: the notebook explores it
    monkeypatch.setenv("JAX_PLATFORMS", "cpu")
    monkeypatch.setenv("PYTHONPATH", ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(nb, timeout=1200, kernel_name="python3", allow_errors=False,
                            resources={"metadata": {"path": str(tmp_path)}})
    try:
        client.execute()
    finally:
        os.makedirs(ARTIFACTS, exist_ok=True)
        ignore = os.path.join(ARTIFACTS, ".gitignore")  # the folder ignores itself
        if not os.path.exists(ignore):
            with open(ignore, "w") as f:
                f.write("# written by the tests: screenshots and executed notebooks, not sources\n*\n")
        nbformat.write(nb, os.path.join(ARTIFACTS, artifact))
    return run_dir, nb


def test_notebook_runs_top_to_bottom(gl, smoke_run, tmp_path, monkeypatch):
    run_dir, nb = _execute(smoke_run, tmp_path, monkeypatch, "explore_batched_run.ipynb")
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    mimes = [m for o in outputs if o.output_type in ("display_data", "execute_result") for m in o.get("data", {})]
    html = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert f"exploring the existing run in {run_dir}" in text and "trained in" not in text
    # tables: summary, population, best vs Ant, ancestry; the population has 4 bodies + the Ant
    tables = [h for h in html if h.startswith("<table")]
    assert len(tables) >= 4 and any("baseline:ant" in t and t.count("<tr") == 6 for t in tables)
    assert mimes.count("image/png") == 3  # fitness curves of 2 generations + best vs Ant
    pictures = [h for h in html if 'class="ej-images"' in h]
    assert len(pictures) == 1 and pictures[0].count("<img") == 5  # every body, side by side
    svgs = [o["data"]["image/svg+xml"] for o in outputs if "image/svg+xml" in o.get("data", {})]
    assert len(svgs) == 1 and svgs[0].count('class="node') == 10 and "#cc0000" in svgs[0]
    assert mimes.count("image/gif") == 1
    # the replay check, with its verdict (view.replay.ReplayCheck: render's and report's words)
    assert re.search(r"^replay check, open loop \(.*\): torso [\d.]+ mm apart \(allowed 20\), observations \S+ apart "
                     r"\(allowed 0\.01\); same body and physics: yes$", text, re.M), text
    assert re.search(r"^replay check, returns: CPU MuJoCo -?\d+\.\d, the mean of 10 episodes \(sd \d+\.\d\) vs batch "
                     r"evaluation -?\d+\.\d \(its latest, at [\d,]+ env steps, a mean of 2 episodes\): (inside|outside) "
                     r"the 95% interval \[-?\d+\.\d, -?\d+\.\d\] of a 2-episode mean", text, re.M), text
    assert "error:" not in text


def test_notebook_runs_without_opengl(smoke_run, tmp_path, monkeypatch):
    """No usable OpenGL (here: MUJOCO_GL=osmesa with PYOPENGL_PLATFORM=egl, which gl.check_gl
    refuses, standing in for a missing library): the first cell says so and why, the two
    MuJoCo views say they were skipped, and every other view is there."""
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setenv("PYOPENGL_PLATFORM", "egl")
    run_dir, nb = _execute(smoke_run, tmp_path, monkeypatch, "explore_batched_run_no_gl.ipynb")
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    why = "MUJOCO_GL=osmesa needs PYOPENGL_PLATFORM=osmesa or unset, got 'egl'"
    assert f"no OpenGL: {why}; the stills and the animation below are skipped, everything else runs" in text, text
    assert f"skipped: the stills need OpenGL ({why})" in text and "skipped: the animation" in text
    mimes = [m for o in outputs if o.output_type in ("display_data", "execute_result") for m in o.get("data", {})]
    assert mimes.count("image/png") == 3 and mimes.count("image/svg+xml") == 1 and "image/gif" not in mimes
    assert sum(1 for o in outputs if o.get("data", {}).get("text/html", "").startswith("<table")) >= 4


def test_the_notebooks_own_run_is_deleted_when_the_kernel_stops(tmp_path):
    """Without EXPLORE_RUN_DIR the notebook trains into a folder of its own (``explore-*``
    under the temporary folder), removed when the interpreter exits: its first cells run in
    a fresh one, training stubbed (it writes a file where the run would be)."""
    import subprocess
    import sys

    code = (
        "import json, os, sys\n"
        "from evojax_morph.loop import evolution\n"
        "def fake_run(cfg, run_dir):\n"
        "    os.makedirs(run_dir); open(os.path.join(run_dir, 'trained'), 'w').close()\n"
        "evolution.run = fake_run\n"
        "cells = json.loads(sys.argv[1]); scope = {}\n"
        "for src in cells:\n"
        "    exec(compile(src, 'notebook', 'exec'), scope)\n"
        "print('RUN', scope['run_dir'], os.path.isfile(os.path.join(scope['run_dir'], 'trained')))\n")
    cells = [c.source for c in nbformat.read(NOTEBOOK, as_version=4).cells if c.cell_type == "code"]
    upto = next(i for i, src in enumerate(cells) if "run(cfg, run_dir)" in src)
    import json

    env = {k: v for k, v in os.environ.items() if k != "EXPLORE_RUN_DIR"}
    env.update(TMPDIR=str(tmp_path), JAX_PLATFORMS="cpu", PYTHONPATH=ROOT + os.pathsep + env.get("PYTHONPATH", ""))
    p = subprocess.run([sys.executable, "-c", code, json.dumps(cells[: upto + 1])], capture_output=True, text=True,
                       env=env, cwd=str(tmp_path), timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    run_dir, trained = p.stdout.split("RUN ")[-1].split()
    assert trained == "True" and os.path.basename(os.path.dirname(run_dir)).startswith("explore-")
    assert os.path.dirname(os.path.dirname(run_dir)) == str(tmp_path)
    assert not os.path.exists(os.path.dirname(run_dir)) and not list(tmp_path.glob("explore-*"))


def test_the_notebooks_own_run_is_what_train_run_takes(tmp_path, monkeypatch):
    """The notebook's first cells with no run directory to explore: its tiny config resolves
    and its training cell runs ``evojax_morph.run`` to the end (2 generations written), training
    stubbed (no MJX compile; real smoke-sized training is the smoke run's test)."""
    import numpy as np

    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows
    from evojax_morph.store import rundir
    from evojax_morph.view import gl

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n = len(cohort.trained)
        fitness = np.arange(n, dtype=np.float64)
        return Rows(fitness, fitness[:, None], np.full((n, 1), float(steps)), {"w": np.zeros((n, 3))}), None

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)
    monkeypatch.setattr(gl, "setup_gl", lambda: "none: nothing is drawn here")
    monkeypatch.setenv("EXPLORE_RUN_DIR", str(tmp_path / "run"))  # a fresh directory: the notebook trains
    cells = [c.source for c in nbformat.read(NOTEBOOK, as_version=4).cells if c.cell_type == "code"]
    upto = next(i for i, src in enumerate(cells) if "run(cfg, run_dir)" in src)
    scope: dict = {}
    for src in cells[: upto + 1]:  # imports and the OpenGL choice, the config, the run
        exec(compile(src, NOTEBOOK, "exec"), scope)
    assert scope["cfg"].evolve.population == 4 and scope["cfg"].run.generations == 2
    assert rundir.generations(str(tmp_path / "run")) == [0, 1]
