"""notebooks/explore_batched_run.ipynb runs top to bottom (nbclient, a real Jupyter kernel).

The notebook trains its own tiny batched run on the CPU (compiling the batched program is
most of its time), then shows every view of it. The executed copy, outputs included, is
kept as ``test-artifacts/explore_batched_run.ipynb``.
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
    nb = nbformat.read(NOTEBOOK, as_version=4)
    src = _code(nb)
    imported = re.findall(r"from evojax_morph(?:\.(\w+))? import ([\w, ]+)", src)
    assert imported, "the notebook imports nothing from evojax_morph"
    for module, names in imported:
        for name in (n.strip() for n in names.split(",")):
            assert not name.startswith("_") and not (module or "").startswith("_"), name
    assert not re.search(r"\b(api|config|rundir|train)\._", src), "private attribute used"
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit the notebook without outputs"


def test_notebook_runs_top_to_bottom(gl, tmp_path, monkeypatch):
    monkeypatch.setenv("EXPLORE_RUN_DIR", str(tmp_path / "run"))  # a fresh directory: the notebook trains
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
        nbformat.write(nb, os.path.join(ARTIFACTS, "explore_batched_run.ipynb"))

    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    mimes = [m for o in outputs if o.output_type in ("display_data", "execute_result") for m in o.get("data", {})]
    html = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "trained in" in text  # it trained the run (not an existing one)
    assert (tmp_path / "run" / "gen_001" / "fitness.csv").is_file()
    # tables: summary, population, best vs Ant, ancestry; the population has 4 bodies + the Ant
    tables = [h for h in html if h.startswith("<table")]
    assert len(tables) >= 4 and any("baseline:ant" in t and t.count("<tr") == 6 for t in tables)
    assert mimes.count("image/png") == 3  # fitness curves of 2 generations + best vs Ant
    pictures = [h for h in html if 'class="ej-images"' in h]
    assert len(pictures) == 1 and pictures[0].count("<img") == 5  # every body, side by side
    svgs = [o["data"]["image/svg+xml"] for o in outputs if "image/svg+xml" in o.get("data", {})]
    assert len(svgs) == 1 and svgs[0].count('class="node') == 10 and "#cc0000" in svgs[0]
    assert mimes.count("image/gif") == 1
    assert "replayed return" in text
