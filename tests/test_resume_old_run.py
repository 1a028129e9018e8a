"""A run directory written before the package's folders became its layers resumes after it.

``tests/data/run_before_layers`` is one generation of the smoke preset written by the code
at 8f17882 (before the restructure), training stubbed by :func:`fake_cohort` below (the same
stub wrote it, with that code's module names); ``expected_gen_001`` holds what that code
wrote for generation 1 of the same run left uninterrupted (2 generations). Resumed here with
``--run.generations 2``, the run writes exactly those files: nothing a run directory holds
(JSON, CSV, ``numpy.savez`` of plain arrays keyed by pytree paths) names a module.
/work/notes/layers/make_old_run.py wrote both.
"""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "run_before_layers")


def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
    """The stub that wrote the data: every row a function of its genome and the generation's key."""
    import jax

    from evojax_morph.body import genome as G
    from evojax_morph.loop.cohort import Rows

    n, k = len(cohort.trained), max(1, -(-steps // trainer.cfg.eval_every))
    seed = float(np.asarray(jax.random.key_data(key), np.uint64).sum() % 997)
    body = np.array([sum(map(ord, json.dumps(G.to_dict(cohort.genomes[i])))) % 101 for i in cohort.trained],
                    np.float64)
    curves = body[:, None] + seed + np.arange(k)[None] / 10
    for e in range(k):
        if progress is not None:
            progress(e + 1, 200 * (e + 1), curves[:, : e + 1].max(axis=1))
    actors = {"layer/w": curves[:, :1] * np.ones((n, 3)), "layer/b": np.full((n, 2), seed)}
    return Rows(curves.max(axis=1), curves, np.tile(200.0 * np.arange(k), (n, 1)), actors), None


@pytest.fixture
def old_run(tmp_path):
    d = tmp_path / "run"
    shutil.copytree(DATA, d, ignore=shutil.ignore_patterns("expected_gen_001"))
    return str(d)


def test_a_run_directory_from_before_the_layers_resumes_to_what_the_old_code_wrote(old_run, monkeypatch, capsys):
    from evojax_morph.cli import main as cli
    from evojax_morph.loop import evolution
    from evojax_morph.store import generation, rundir

    g0 = generation.load_generation(old_run, 0)  # the old files read as they are
    assert g0.size == 5 and g0.roles[-1] == rundir.ROLE_ANT
    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)
    assert cli.main(["train", "--resume", old_run, "--run.generations", "2"]) == 0
    assert rundir.generations(old_run) == [0, 1]
    expected = os.path.join(DATA, "expected_gen_001")
    for name in sorted(os.listdir(expected)):
        ours = os.path.join(old_run, "gen_001", name)
        if name in ("checkpoint.json", "metrics.csv"):
            ours = os.path.join(old_run, name)
        with open(ours, encoding="utf-8") as a, open(os.path.join(expected, name), encoding="utf-8") as b:
            ours, theirs = a.read(), b.read()
        if name == "metrics.csv":  # but for the wall times
            wall = ours.splitlines()[0].split(",").index("wall_s")
            ours, theirs = ([line.split(",")[:wall] + line.split(",")[wall + 1:] for line in text.splitlines()]
                            for text in (ours, theirs))
        if name == "curves.csv":  # and the fitness_return column: an old run's is its eval_return
            rows = [line.split(",") for line in ours.splitlines()]
            assert rows[0][-1] == "fitness_return" and all(r[-1] == r[-2] for r in rows[1:]), rows[:3]
            ours = "".join(",".join(r[:-1]) + "\n" for r in rows)
        assert ours == theirs, name
    assert "error" not in capsys.readouterr().err
