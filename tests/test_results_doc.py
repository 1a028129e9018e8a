"""The blocks of benchmarks/RESULTS.md that a script prints (``<!-- results_doc: parity.py
compare ... -->``) are that script's output on the CSVs in the repository: the figures they
hold cannot drift from the curves. ``python benchmarks/results_doc.py`` rewrites them."""

import csv
import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))
import results_doc  # noqa: E402


def append(path: str, row: dict) -> None:
    """A row of a results CSV as ``python -m benchmarks`` writes it: the file's columns, then the row's new ones."""
    old = results_doc.read_csv(path)
    columns = list(dict.fromkeys([*(old[0] if old else {}), *row]))
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, columns, restval="")
        w.writeheader()
        w.writerows([*old, {k: "" if v is None else v for k, v in row.items()}])


def test_results_blocks_are_the_scripts_output():
    with open(results_doc.RESULTS, encoding="utf-8") as f:
        text = f.read()
    assert len(results_doc.BLOCK.findall(text)) >= 6  # the walk and walk-ant-v5 parity blocks
    stale = results_doc.stale(text)
    assert not stale, f"benchmarks/RESULTS.md blocks differ from their output (python benchmarks/results_doc.py): {stale}"


def test_a_block_that_drifted_is_found_and_rewritten():
    block = ("<!-- results_doc: parity.py compare --task walk --no-table -->\n```text\n"
             "ours vs reference: parity (steps 90000-100000: ours seed-mean -104.5)\n```\n")
    assert results_doc.stale(block) == ["parity.py compare --task walk --no-table"]
    fixed = results_doc.rewrite(block)
    # one window for every side: the last evaluations all of them have (SB3 seed 0 ends at 190k)
    assert results_doc.stale(fixed) == [] and "steps 180000-190000" in fixed and "90000-100000" not in fixed


def test_results_holds_the_current_tables_only():
    """RESULTS.md keeps the current figures, at most 500 lines (issue 34); the history moves to the
    dated files of benchmarks/results-log/, each listed in its README, whose copies of the blocks
    carry a renamed marker, so that the only live blocks (checked above) are RESULTS.md's."""
    with open(results_doc.RESULTS, encoding="utf-8") as f:
        lines = f.read().splitlines()
    assert len(lines) <= 500, f"benchmarks/RESULTS.md has {len(lines)} lines (at most 500: move history to results-log/)"
    log = os.path.join(os.path.dirname(results_doc.RESULTS), "results-log")
    with open(os.path.join(log, "README.md"), encoding="utf-8") as f:
        index = f.read()
    dated = sorted(n for n in os.listdir(log) if n != "README.md")
    assert dated and all(n.endswith(".md") and f"({n})" in index for n in dated), (dated, "results-log/README.md")
    for name in dated:
        with open(os.path.join(log, name), encoding="utf-8") as f:
            assert not results_doc.BLOCK.search(f.read()), f"results-log/{name} holds a live results_doc block"


def test_a_rows_block_is_the_latest_row_of_each_configuration(tmp_path, monkeypatch):
    """``rows NAME FIGURE ...``: one line per (device, size, options), its latest by date, with the
    day, commit and device; a figure the CSV lacks, or no CSV, is an error naming it."""
    path = str(tmp_path / "physics.csv")
    base = {"commit": "abc", "jax": "-", "mujoco": "-", "flax": "-", "options": "", "status": "ok", "wall_s": 1}
    append(path, {"date": "2026-12-20T10:00:00Z", "device": "NVIDIA H100 80GB HBM3", "size": "paper", **base, "x": 1})
    append(path, {"date": "2026-12-19T10:00:00Z", "device": "AMD EPYC (2 cores)", "size": "tiny", **base, "x": 2})
    append(path, {"date": "2026-12-21T10:00:00Z", "device": "NVIDIA H100 80GB HBM3", "size": "paper", **base, "x": 3})
    monkeypatch.setattr(results_doc, "RESULTS_DIR", str(tmp_path))
    head, *lines = results_doc.output("rows physics x").splitlines()
    assert head.split() == ["day", "commit", "device", "size", "status", "x", "options"]
    assert [line.split()[0] for line in lines] == ["2026-12-19", "2026-12-21"], lines
    assert "AMD EPYC (2 cores)" in lines[0] and lines[1].split()[2:6] == ["H100", "80GB", "HBM3", "paper"], lines
    assert lines[1].split()[-1] == "3", lines  # the 2026-12-20 row of that configuration is superseded
    for cmd, says in [("rows physics nope", "no column nope"), ("rows train x", "no rows")]:
        with pytest.raises(SystemExit, match=says):
            results_doc.output(cmd)
