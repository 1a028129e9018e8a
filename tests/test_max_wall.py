"""``--max-wall SECONDS``: a run split into jobs of a wall-time budget, with stubbed training
and a fake clock (each evaluation chunk takes ``CHUNK_S``, a job's first one ``COMPILE_S``
more), so no MJX program is compiled; and the watchdog of a real process."""

import json
import os
import re
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COMPILE_S, CHUNK_S = 5.0, 10.0  # smoke: 3 evaluation chunks a generation, so 35 s for one in a job


class Clock:
    def __init__(self):
        self.t, self.fresh = 1000.0, True

    def __call__(self):
        return self.t


@pytest.fixture
def stubbed(monkeypatch):
    """train_cohort stubbed: reports every evaluation chunk, the fake clock advancing; every
    row is computed from its genome and the generation's key, so a generation trained again
    after a stop gives the same files. Returns (clock, calls)."""
    import jax

    from evojax_morph import stop
    from evojax_morph.body import genome as G
    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows

    clock, calls = Clock(), []

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n, k = len(cohort.trained), max(1, -(-steps // trainer.cfg.eval_every))
        calls.append(n)
        seed = float(np.asarray(jax.random.key_data(key), np.uint64).sum() % 997)
        body = np.array([sum(map(ord, json.dumps(G.to_dict(cohort.genomes[i])))) % 101 for i in cohort.trained],
                        np.float64)
        curves = body[:, None] + seed + np.arange(k)[None] / 10
        for e in range(k):
            clock.t += CHUNK_S + (COMPILE_S if clock.fresh else 0.0)
            clock.fresh = False
            if progress is not None:  # with the evaluations ended so far: t = 0 and one per chunk
                ended = curves[:, : e + 1], np.tile(200.0 * np.arange(e + 1), (n, 1)), curves[:, : e + 1] + 1000
                progress(e + 1, 200 * (e + 1), curves[:, : e + 1].max(axis=1), ended=ended)
        actors = {"layer/w": curves[:, :1] * np.ones((n, 3)), "layer/b": np.full((n, 2), seed)}
        return Rows(curves.max(axis=1), curves, np.tile(200.0 * np.arange(k), (n, 1)), actors), None

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)
    monkeypatch.setattr(stop, "now", clock)
    return clock, calls


def _job(clock, capsys, *args):
    """One job: a fresh process's clock (it compiles again), the command, (rc, stderr)."""
    from evojax_morph.cli import train as cli

    clock.fresh = True
    rc = cli.main(list(args))
    return rc, capsys.readouterr().err


def _files(run_dir):
    """Every file of the run that does not hold a wall time or a picture: {path: bytes}."""
    out = {}
    for root, _, files in os.walk(run_dir):
        for f in files:
            rel = os.path.relpath(os.path.join(root, f), run_dir)
            if f.endswith(".png") or f in (".lock", "max_wall.json") or rel.startswith("tb"):
                continue
            data = open(os.path.join(root, f), "rb").read()
            if f == "metrics.csv":  # wall_s differs; every other column must not
                rows = [line.split(",") for line in data.decode().splitlines()]
                data = [r[:4] + r[5:] for r in rows]
            out[rel] = data
    return out


def test_a_run_split_by_max_wall_ends_as_the_unsplit_one(tmp_path, stubbed, capsys):
    """50 s jobs: each completes one generation and stops one chunk into the next (trained
    again by the next job); exit 3 with one line naming the resume command each time, exit 0
    at the end, and the same checkpoint and generation files as a run in one go."""
    clock, calls = stubbed
    whole, split = str(tmp_path / "whole"), str(tmp_path / "split")
    assert _job(clock, capsys, "--run-dir", whole, "--run.generations", "4")[0] == 0
    rc, err = _job(clock, capsys, "--run-dir", split, "--run.generations", "4", "--max-wall", "50")
    lines = [err]
    while rc == 3:
        assert err.count("\n") == 1 and err.startswith("budget reached (--max-wall 50 s, 45 s used): "), err
        assert err.rstrip().endswith(f"continue with python -m evojax_morph.train --resume {split} --max-wall 50")
        rc, err = _job(clock, capsys, "--resume", split, "--max-wall", "50")
        lines.append(err)
    assert rc == 0 and len(lines) == 4, lines
    assert "1/4 generations are saved; generation 1 stopped after 1 of its 3 evaluation chunks and is " \
           "trained again from its start" in lines[0]
    assert "3/4 generations are saved; generation 3 stopped" in lines[2]
    assert calls == [5, 3, 3, 3] + [5, 3] + [3, 3] + [3, 3] + [3]  # whole; then each job's generations
    a, b = _files(whole), _files(split)
    assert sorted(a) == sorted(b) and "checkpoint.json" in a and "gen_003/actors.npz" in a
    assert [k for k in a if a[k] != b[k]] == []
    record = json.load(open(os.path.join(split, "max_wall.json")))
    assert (record["generation"], record["strikes"], record["max_wall_s"]) == (3, 1, 50.0)


def test_a_stop_inside_generation_0_leaves_its_evaluations_so_far_and_the_report_says_them(tmp_path, stubbed,
                                                                                          capsys):
    """A 30 s job stops generation 0 after 2 of its 3 chunks: gen_000/so_far.csv holds the
    evaluations that ended (t = 0 and one a chunk), and the report prints generation 0's verdict
    of them before it refuses the run (no complete generation: exit 2). Once the generation is
    written, its curves.csv holds it all and so_far.csv is gone."""
    from evojax_morph.cli import report
    from evojax_morph.store import generation

    clock, _ = stubbed
    d = str(tmp_path / "run")
    assert _job(clock, capsys, "--run-dir", d, "--max-wall", "30")[0] == 3
    so_far = generation.load_so_far(d, 0)
    assert so_far.individuals == list(range(5)) and so_far.roles[-1] == "baseline:ant"
    assert so_far.curves.shape == (5, 2) and list(so_far.env_steps[0]) == [0.0, 200.0]
    assert np.allclose(so_far.train_curves, so_far.curves + 1000)
    assert report.main([d, "--no-render"]) == 2
    out, err = capsys.readouterr()
    assert out.startswith("generation 0 stopped before its end; its evaluations so far, to 200 env steps a body")
    assert "0 of 4 evolved bodies learned" in out and "baseline:ant" in out and "no complete generation" in err
    assert _job(clock, capsys, "--resume", d)[0] == 0
    assert generation.load_so_far(d, 0) is None and generation.load_so_far(d, 1) is None


def test_a_generation_longer_than_the_budget_is_said_once_and_not_retried(tmp_path, stubbed, capsys):
    """30 s jobs for a 35 s generation: the first job stops in it (exit 3, with a note and a
    budget it fits, not its own), the second as well (exit 4: it cannot finish), a third is
    refused before training anything; a larger budget goes on, and stops before a generation
    whose first chunk would not fit."""
    clock, calls = stubbed
    d = str(tmp_path / "run")
    rc, err = _job(clock, capsys, "--run-dir", d, "--max-wall", "30")
    assert rc == 3 and err.count("\n") == 1, err
    assert "generation 0 stopped after 2 of its 3 evaluation chunks" in err
    assert "it needs about 35 s in one job, more than the budget" in err
    assert err.endswith(f"; continue with python -m evojax_morph.train --resume {d} --max-wall 50 (a budget it fits, "
                        "from this job's estimate)\n"), err  # 35 s and a quarter more, rounded up to 10 s
    rc, err = _job(clock, capsys, "--resume", d, "--max-wall", "30")
    assert rc == 4 and err == ("error: generation 0 cannot finish within --max-wall 30 s: 2 jobs in a row "
                               "stopped in it (one job needs about 35 s for it); no generation was completed yet; give "
                               "--max-wall 50 or more (a budget it fits) or more --devices\n"), err
    assert len(calls) == 2
    rc, err = _job(clock, capsys, "--resume", d, "--max-wall", "25")
    assert rc == 4 and err.startswith("error: generation 0 cannot finish within --max-wall 25 s: 2 jobs in "
                                      "a row stopped in it") and len(calls) == 2, err  # refused at once
    assert "give --max-wall 50 or more (a budget it fits), more --devices, or no --max-wall" in err
    rc, err = _job(clock, capsys, "--resume", d, "--max-wall", "40")
    assert rc == 3 and err.startswith("budget reached: 1/2 generations are saved; the next generation's first "
                                      "evaluation chunk (about 15 s) would end past --max-wall 40 s (35 s used); "
                                      f"continue with python -m evojax_morph.train --resume {d} --max-wall 40"), err
    assert _job(clock, capsys, "--resume", d, "--max-wall", "40")[0] == 0
    from evojax_morph.store import checkpoint

    assert checkpoint.completed(d) == 2


def test_the_advised_budget_fits_the_generation(tmp_path, stubbed, capsys):
    """What a budget stop advises works: a job given it completes the generation the
    first job stopped in (a job that completed none is never advised its own budget, which
    would stop it at the same point and then exit 4)."""
    clock, _ = stubbed
    d = str(tmp_path / "run")
    rc, err = _job(clock, capsys, "--run-dir", d, "--max-wall", "20")  # 15 s in: the second chunk would not fit
    assert rc == 3 and ": no generation was completed yet; generation 0 stopped after 1 of its 3" in err, err
    advised = re.search(rf"continue with python -m evojax_morph.train --resume {re.escape(d)} --max-wall (\d+) ", err)
    assert advised and float(advised.group(1)) > 20, err
    rc, err = _job(clock, capsys, "--resume", d, "--max-wall", advised.group(1))
    from evojax_morph.store import checkpoint

    assert rc in (0, 3) and checkpoint.completed(d) >= 1, err
    from evojax_morph.stop import advised as advise

    assert [advise(s) for s in (8, 35, 40, 480, 481, 1000)] == [10, 50, 50, 600, 660, 1260]


def test_budget_estimates():
    """The next chunk: the longest later chunk (the first one, compile included, while there
    is none), plus the longest writing before a generation's last chunk; before a generation:
    the longest first chunk. What a generation needs in one job."""
    from evojax_morph.stop import Budget

    t = [0.0]
    b = Budget(100, clock=lambda: t[0])
    assert b.begin(0) is False  # the job's first generation always starts
    t[0] = 30.0
    assert b.chunk_done(0, 1, 4) is False and b.generation_s() is None  # 30 + 30 <= 100
    t[0] = 40.0
    assert b.chunk_done(0, 2, 4) is False
    t[0] = 52.0
    assert b.chunk_done(0, 3, 4) is False  # 52 + 12 (no writing seen yet)
    t[0] = 62.0
    assert b.chunk_done(0, 4, 4) is False  # the last: never a stop
    assert b.generation_s() == pytest.approx(30 + 3 * 32 / 3)
    t[0] = 75.0
    assert b.begin(1) is True and b.next_s == 30.0  # 75 + the longest first chunk > 100
    b2 = Budget(100, clock=lambda: t[0], start=0.0)
    t[0] = 0.0
    b2.begin(0)
    for k, at in enumerate([30.0, 40.0, 50.0, 60.0], start=1):
        t[0] = at
        b2.chunk_done(0, k, 4)
    t[0] = 63.0
    assert b2.begin(1) is False  # 3 s of writing; 63 + 30
    t[0] = 75.0
    assert b2.chunk_done(1, 1, 3) is False  # 75 + 10
    t[0] = 88.0
    assert b2.chunk_done(1, 2, 3) is True and b2.next_s == 16.0  # the last chunk (13 s) + writing: 88 + 16 > 100


def test_the_watchdog_ends_a_job_whose_chunk_outlasts_the_budget(tmp_path):
    """No chunk ends before the budget is spent: the process leaves at the budget (exit 3,
    one line), but never while the run directory is being written."""
    code = textwrap.dedent(f"""
        import time
        from evojax_morph.cli import ctrl_c
        from evojax_morph import stop
        c = ctrl_c.CtrlC({str(tmp_path)!r}, 2, budget=stop.Budget(0.5))
        c.install()
        c.boundary(0)
        with c.writing():
            time.sleep(1.5)
        time.sleep(20)
    """)
    t = time.time()
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 3 and 1.5 <= time.time() - t < 15, out
    pattern = (r"budget reached \(--max-wall 0.5 s, \d+ s used\): nothing of the run was saved; generation 0 "
               r"stopped before its first evaluation chunk ended and is trained again from its start; "
               r"it needs more than \d+ s in one job, more than the budget, so a job no faster than this one never "
               rf"finishes it; continue with python -m evojax_morph.train --resume {re.escape(str(tmp_path))} "
               r"--max-wall 10 \(more than twice this budget: how long the generation needs is not known yet\)\n")
    assert re.fullmatch(pattern, out.stderr), out.stderr


def test_max_wall_is_an_option_of_the_job_not_a_field_of_the_run(tmp_path, stubbed, capsys):
    """--max-wall is not written into config.json (each job gives its own), may be given on
    any --resume, and is checked before anything starts."""
    clock, _ = stubbed
    d = str(tmp_path / "run")
    assert _job(clock, capsys, "--run-dir", d, "--run.generations", "1", "--max-wall", "500")[0] == 0
    assert "max_wall" not in json.dumps(json.load(open(os.path.join(d, "config.json"))))
    assert _job(clock, capsys, "--resume", d, "--run.generations", "2", "--max-wall", "400")[0] == 0
    for value in ("0", "-5", "inf"):
        rc, err = _job(clock, capsys, "--resume", d, "--max-wall", value)
        assert rc == 2 and err.startswith("error: --max-wall: must be a number of seconds > 0"), err
