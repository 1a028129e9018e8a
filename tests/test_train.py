"""``python -m evojax_morph.train`` end to end on the smoke preset: artifacts, resume after
kill -9, Ctrl-C, bad input, and the render command on a trained body."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}  # MUJOCO_GL as tests/conftest.py chose it


def _train(*args, **kw):
    return subprocess.run([sys.executable, "-m", "evojax_morph.train", *args], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, **kw)


def _start(*args):
    return subprocess.Popen([sys.executable, "-m", "evojax_morph.train", *args], cwd=ROOT, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


# smoke_run: the session's one smoke run (tests/conftest.py), shared with other files


def _checkpoint(run_dir):
    with open(os.path.join(run_dir, "checkpoint.json")) as f:
        return json.load(f)


def test_smoke_run_leaves_every_artifact(smoke_run):
    run_dir, out = smoke_run.run_dir, smoke_run
    for name in ("config.json", "checkpoint.json", "metrics.csv", "best_vs_ant.png"):
        assert os.path.isfile(os.path.join(run_dir, name)), name
    for gen in (0, 1):
        g = os.path.join(run_dir, f"gen_{gen:03d}")
        for name in ("fitness.csv", "curves.csv", "lineage.json", "actors.npz", "fitness_curves.png",
                     "ind_00.json", "ind_00.xml", "ind_04.json"):  # ind_04 = the Ant baseline
            assert os.path.isfile(os.path.join(g, name)), (gen, name)
    from evojax_morph.store import generation

    gen1 = generation.load_generation(run_dir, 1)
    assert len(gen1.genomes) == 5 and np.isfinite(gen1.fitness[-1])
    assert _checkpoint(run_dir)["generation"] == 2
    with np.load(os.path.join(run_dir, "gen_001", "actors.npz"), allow_pickle=False) as z:
        assert len(z.files) > 0
    # one numbering: generation G is gen_GGG; a count is a count
    assert "gen 1 (2 of 2): " in out.stdout and "gen 1 (2 of 2): best" in out.stdout and "gen_0" not in out.stdout
    assert "(first generation)..." in out.stdout  # generation 0 does not look hung (compiling, or loading from the cache)
    assert "NaN or Inf" not in out.stdout + out.stderr  # nothing undefined goes to TensorBoard
    assert out.stdout.splitlines()[-4:] == [
        f"done: 2 generations (gen 0 to gen 1) in {run_dir}",
        out.stdout.splitlines()[-3],
        f"next: python -m evojax_morph.report {run_dir}    # the run as one HTML page ({run_dir}/report.html)",
        f"      python -m evojax_morph.render {run_dir}    # the best body of gen 1: a still, a video and its replay "
        "check"], out.stdout[-2000:]
    assert out.stdout.splitlines()[-3].startswith("gen 1: best evolved ")
    assert "Failed to import" not in out.stdout + out.stderr  # mujoco-mjx's warp lines are silenced
    # keep mode: a survivor is not trained again; its row in gen_001 is what earned its fitness
    gen0 = generation.load_generation(run_dir, 0)
    survivors = [e["index"] for e in gen1.lineage if e["ops"] == ["survivor"]]
    assert survivors and all(gen1.lineage[i]["trained_in"] == 0 for i in survivors)
    assert "survivor (trained in gen 0)" in out.stdout
    with np.load(os.path.join(run_dir, "gen_000", "actors.npz"), allow_pickle=False) as z0, \
            np.load(os.path.join(run_dir, "gen_001", "actors.npz"), allow_pickle=False) as z1:
        for i in survivors:
            assert gen1.fitness[i] == gen0.fitness[i]
            np.testing.assert_array_equal(gen1.curves[i], gen0.curves[i])
            names = [f for f in z0.files if f.startswith(f"ind_{i:02d}/")]
            assert names and all(np.array_equal(z0[f], z1[f]) for f in names)


def test_kill_9_then_resume_reproduces_the_run(smoke_run, tmp_path):
    """kill -9 during generation 1, then --resume: the run ends exactly as the uninterrupted
    smoke run did. It starts from the smoke run's copy at the end of generation 0, and the
    kill comes while generation 1 compiles, holding the run's lock: nothing of a generation
    is written before it ends, so a kill anywhere in it leaves this on disk (a kill after
    its first evaluation chunk would only cost another trace of the training programs)."""
    from evojax_morph.store import rundir

    run_dir = smoke_run.run_dir
    other = smoke_run.copy("gen0", tmp_path / "killed")
    lines = _Lines(_start("--resume", other))
    lines.wait_for("compiling")  # generation 1's (generation 0 is done): the lock is held
    lines.proc.send_signal(signal.SIGKILL)
    lines.finish(timeout=60)
    assert lines.proc.returncode == -signal.SIGKILL
    assert _checkpoint(other)["generation"] == 1 and rundir.generations(other) == [0]  # nothing of 1 kept
    out = _train("--resume", other, timeout=1500)
    assert out.returncode == 0, out.stderr[-3000:]
    a, b = _checkpoint(run_dir), _checkpoint(other)
    assert a["population"] == b["population"]
    assert a["fitness"] == b["fitness"]
    for gen in (0, 1):
        fa = open(os.path.join(run_dir, f"gen_{gen:03d}", "fitness.csv")).read()
        fb = open(os.path.join(other, f"gen_{gen:03d}", "fitness.csv")).read()
        assert fa == fb


class _Lines:
    """A child's stdout and stderr, read line by line by threads (so a pipe never fills)."""

    def __init__(self, proc):
        self.proc, self.lines, self.threads = proc, [], []
        for stream in (proc.stdout, proc.stderr):
            t = threading.Thread(target=self._read, args=(stream,), daemon=True)
            t.start()
            self.threads.append(t)

    def _read(self, stream):
        for line in stream:
            self.lines.append(line)

    def wait_for(self, text, timeout=900):
        t = time.time()
        while not any(text in line for line in self.lines):
            assert self.proc.poll() is None, "".join(self.lines)[-3000:]
            assert time.time() - t < timeout, f"{text!r} never appeared"
            time.sleep(0.1)

    def finish(self, timeout):
        self.proc.wait(timeout=timeout)
        for t in self.threads:
            t.join(timeout=10)
        return "".join(self.lines)


def _interrupted_cleanly(run_dir, text):
    assert "--resume" in text and "Traceback" not in text and "Fatal Python error" not in text, text[-3000:]
    assert _checkpoint(run_dir)["generation"] == 0  # complete and loadable
    from evojax_morph.store import rundir

    assert rundir.generations(run_dir) == []  # nothing of the unfinished generation looks complete


def test_ctrl_c_stops_cleanly_and_keeps_the_checkpoint(tmp_path, smoke_run):
    """Ctrl-C while XLA compiles generation 0 (the bar says so): rc 130 within the grace
    period, nothing half-written; a second Ctrl-C quits at once; and Ctrl-C between chunks
    (the programs cached by smoke_run) returns from the loop. No segfault, no hang."""
    from evojax_morph.cli.ctrl_c import STOP_GRACE_S

    # once, while compiling: the first evaluation chunk cannot end, so the grace period does
    run_dir = str(tmp_path / "once")
    out = _Lines(_start("--preset", "smoke", "--run-dir", run_dir))
    out.wait_for("(first generation)...")  # compiling, or with the programs in the cache tracing and loading them
    time.sleep(1)
    t = time.time()
    out.proc.send_signal(signal.SIGINT)
    text = out.finish(timeout=STOP_GRACE_S + 30)
    assert out.proc.returncode == 130, text[-3000:]
    assert time.time() - t < STOP_GRACE_S + 15, text[-3000:]
    assert "stopping after the current evaluation chunk" in text and "Ctrl-C again" in text
    _interrupted_cleanly(run_dir, text)

    # twice: the second one quits at once
    run_dir = str(tmp_path / "twice")
    out = _Lines(_start("--preset", "smoke", "--run-dir", run_dir))
    out.wait_for("(first generation)...")
    out.proc.send_signal(signal.SIGINT)
    out.wait_for("Ctrl-C again", timeout=30)
    t = time.time()
    out.proc.send_signal(signal.SIGINT)
    text = out.finish(timeout=30)
    assert out.proc.returncode == 130 and time.time() - t < 3, text[-3000:]
    _interrupted_cleanly(run_dir, text)

    # once, mid-generation after the first evaluation chunk
    run_dir = str(tmp_path / "mid")
    out = _Lines(_start("--preset", "smoke", "--run-dir", run_dir))
    out.wait_for("gen 0 (1 of 2): evaluation 1/3")
    out.proc.send_signal(signal.SIGINT)
    text = out.finish(timeout=STOP_GRACE_S + 30)
    assert out.proc.returncode == 130, text[-3000:]
    _interrupted_cleanly(run_dir, text)
    # the run stopped after a chunk: its own line alone, never the grace period's as well
    assert "quitting now" not in text and (f"interrupted: no generation was completed yet; continue with python -m "
                                           f"evojax_morph.train --resume {run_dir}") in text, text[-3000:]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--td3.batch_size", "0"], "td3.batch_size"),
        (["--preset", "nope"], "--preset"),
        (["--env.physics.integrator", "Leapfrog"], "physics.integrator"),
        (["--resume", "/nonexistent/run"], "not a run directory"),
        (["--config", "/nonexistent.json"], "/nonexistent.json"),
        (["--td3.batchsize", "5"], "unknown option --td3.batchsize (did you mean --td3.batch_size?)"),
        (["--td3.batch_size"], "--td3.batch_size: expected one argument"),
    ],
)
def test_bad_input_is_one_line_exit_2(args, needle):
    out = _train(*args, timeout=120)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("error:"), out.stderr


def test_damaged_checkpoint_is_refused_and_kept(tmp_path, smoke_run):
    run_dir = smoke_run.run_dir
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "config.json").write_text(open(os.path.join(run_dir, "config.json")).read())
    (damaged / "checkpoint.json").write_text('{"format": "evojax-morph/checkpoint@1", "generation": ')
    before = (damaged / "checkpoint.json").read_text()
    out = _train("--resume", str(damaged), timeout=300)
    assert out.returncode == 2 and "damaged checkpoint" in out.stderr
    assert (damaged / "checkpoint.json").read_text() == before


def test_help_is_short_and_help_all_documents_every_field(capsys, monkeypatch):
    """--help: the main options, every preset with what it is, how to list fields. --help-all:
    every field once, with its description, default and allowed values; the shortcuts are
    not listed as knobs of their own."""
    from evojax_morph.cli import train as cli
    from evojax_morph import config as C
    from evojax_morph import fields
    from evojax_morph.evolve import config as evolve_config
    from evojax_morph import tasks

    monkeypatch.setenv("COLUMNS", "80")  # the help wraps to the terminal: a narrow one
    assert cli.main(["--help"]) == 0
    assert len(capsys.readouterr().out.splitlines()) <= 69  # a line per preset (paper-micro: the 69th)
    monkeypatch.setenv("COLUMNS", "100")
    assert cli.main(["--help"]) == 0
    short = capsys.readouterr().out
    assert len(short.splitlines()) <= 55
    for opt in ("--preset", "--config", "--resume", "--run-dir", "--devices", "--baseline", "--help-all",
                "--max-wall", "--run.survivors {keep,retrain,continue}", "--run.inherit {none,parent}",
                "--run.fitness {max,max-trained,mean-last}",
                "--env.task {" + ",".join(tasks.names()) + "}",
                "--evolve.selection {" + ",".join(evolve_config.SELECTIONS) + "}"):
        assert opt in short, opt
    for name, text in C.PRESET_HELP.items():
        assert f"    {name}" in short and text in short
    assert "(default: None)" not in short and "(default: 2) (default" not in short

    assert cli.main(["--help-all"]) == 0
    full = capsys.readouterr().out
    entries = [line.split()[0] for line in full.splitlines() if line.startswith("  --")]
    assert len(entries) == len(set(entries))  # nothing twice
    paths = [p for p, _, _ in fields.leaf_fields(C.preset("smoke"))]
    described = fields.field_help(C.preset("smoke"))  # each field's own text (fields.setting)
    assert not [p for p in paths if not described[p][0]]  # every field has a description
    assert sorted(entries) == sorted(f"--{p}" for p in paths)
    flat = " ".join(full.split())
    for p in paths:
        assert described[p][0] in flat, p
        assert described[p][1] is None or described[p][1] in " ".join(short.split()), p  # --help's shorter text
    for name in tasks.names():  # env.task's text lists every task by its own summary
        assert f"{name} = {tasks.get(name).summary}" in flat, name
    for p, choices in C.choices().items():
        assert f"--{p} {{{','.join(choices)}}}" in full, p
    assert "(default keep)" in flat and "(default 64; paper 32768)" in flat


def test_choices_are_what_the_config_accepts():
    from evojax_morph import config as C
    from evojax_morph import fields
    from evojax_morph import errors

    for path, choices in C.choices().items():
        for value in choices:
            assert fields.get_path(C.resolve("smoke", None, {path: value}), path) == value
        with pytest.raises(errors.ConfigError, match=path.split(".")[-1]):
            C.resolve("smoke", None, {path: "no-such-value"})


def test_choices_are_declared_once_with_their_fields():
    """The allowed values come from the fields' declarations (fields.setting), the module
    tuples they name, not from a second list."""
    from evojax_morph import config as C
    from evojax_morph.body import mjcf
    from evojax_morph.td3 import config as td3_config

    got = C.choices()
    assert got["env.physics.integrator"] is mjcf.INTEGRATORS and got["td3.activation"] is td3_config.ACTIVATIONS
    assert got["run.survivors"] is C.SURVIVORS and set(got) >= {"env.physics.solver", "env.physics.cone",
                                                                 "env.healthy_z_mode", "evolve.selection", "env.task"}


def test_a_setting_checks_its_type_bounds_and_rule():
    """fields.check_fields: one generic check of every field from its type hint and its
    setting's rule, each error naming the field."""
    from dataclasses import dataclass
    from typing import Optional
    from evojax_morph import errors, fields

    @dataclass(frozen=True)
    class Section:
        n: int = fields.setting(1, "", ge=1)
        p: float = fields.setting(0.5, "", ge=0, le=1)
        rate: Optional[float] = fields.setting(None, "", gt=0)
        widths: tuple[int, ...] = fields.setting((4,), "", ge=1, nonempty=True)
        span: tuple[float, float] = fields.setting((0.0, 1.0), "", order="<")
        mode: str = fields.setting("a", "", choices=("a", "b"))
        pair: int = fields.setting(2, "", ge=2, why="it takes two")

        def __post_init__(self):
            fields.check_fields(self, "s")

    assert Section(widths=[2, 3]).widths == (2, 3)  # a list, as JSON gives, becomes a tuple
    assert Section(rate=0.1).rate == 0.1 and Section(n=5).n == 5
    for kw, message in [
        (dict(n=True), "s.n: must be an integer, got True"),
        (dict(n=0), "s.n: must be >= 1, got 0"),
        (dict(p=1.5), "s.p: must be in [0, 1], got 1.5"),
        (dict(p=float("nan")), "s.p: must be in [0, 1], got nan"),
        (dict(rate=float("inf")), "s.rate: must be finite, got inf"),
        (dict(rate=0), "s.rate: must be > 0, got 0"),
        (dict(widths=()), "s.widths: must not be empty, got ()"),
        (dict(widths=(4, 0)), "s.widths[1]: must be >= 1, got 0"),
        (dict(widths=(4, "8")), "s.widths[1]: must be an integer, got '8'"),
        (dict(span=(1.0, 1.0)), "s.span: must satisfy low < high, got (1.0, 1.0)"),
        (dict(span=(1.0,)), "s.span: must be a list of 2 values, got 1: [1.0]"),
        (dict(mode="c"), "s.mode: must be 'a' or 'b', got 'c'"),
        (dict(pair=1), "s.pair: must be >= 2 (it takes two), got 1"),
    ]:
        with pytest.raises(errors.ConfigError) as e:
            Section(**kw)
        assert str(e.value) == message
    assert fields.field_choices(Section()) == {"mode": ("a", "b")}


def test_a_named_task_brings_its_defaults_under_the_preset_and_overrides():
    """--env.task jump gets jump's healthy reward and height limit, keeps what the preset set
    (smoke's template and episode length), and an explicit field still wins."""
    from evojax_morph import tasks
    from evojax_morph import config as C

    assert C.choices()["env.task"] == tasks.names()
    cfg = C.resolve("smoke", None, {"env.task": "jump"})
    jump, smoke = tasks.get("jump").default_config(), C.preset("smoke")
    assert (cfg.env.healthy_reward, cfg.env.healthy_z) == (jump.healthy_reward, jump.healthy_z)
    assert (cfg.env.capacity, cfg.env.episode_length) == (smoke.env.capacity, smoke.env.episode_length)
    assert C.resolve("smoke", None, {"env.task": "jump", "env.healthy_reward": 0.25}).env.healthy_reward == 0.25
    from_file = C.resolve("paper", {"env": {"task": "walk-ant-v5"}}, {})
    assert from_file.env.ctrl_cost_weight == tasks.get("walk-ant-v5").default_config().ctrl_cost_weight


def test_cli_errors_come_before_jax_is_imported():
    """Arguments are parsed and checked first: a typo or a bad value is one line in well
    under a second, without importing jax (or mujoco)."""
    code = textwrap.dedent("""
        import json, sys, time
        t = time.time()
        from evojax_morph.cli import train as cli
        rcs = [cli.main(["--td3.batchsize", "5"]), cli.main(["--td3.batch_size", "0"]),
               cli.main(["--resume", "/nonexistent/run"])]
        print(json.dumps([rcs, "jax" in sys.modules, "mujoco" in sys.modules, time.time() - t]))
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=ENV, capture_output=True, text=True,
                         timeout=120)
    rcs, jax_imported, mujoco_imported, seconds = json.loads(out.stdout.splitlines()[-1])
    assert rcs == [2, 2, 2] and not jax_imported and not mujoco_imported, out
    assert seconds < 2.0, out
    assert out.stderr.splitlines() == [
        "error: unknown option --td3.batchsize (did you mean --td3.batch_size?)",
        "error: td3.batch_size: must be >= 1, got 0",
        "error: /nonexistent/run: not a run directory (no config.json)",
    ], out.stderr


def test_render_replays_a_trained_smoke_body(gl, smoke_run, tmp_path):
    run_dir = smoke_run.run_dir
    out = subprocess.run([sys.executable, "-m", "evojax_morph.render", run_dir, "--generation", "1",
                          "--individual", "4", "--out", str(tmp_path), "--frames", "20"],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    files = os.listdir(tmp_path)
    assert any(f.endswith(".png") for f in files) and any(f.endswith(".gif") for f in files)
    assert "same body and physics: yes" in out.stdout, out.stdout


@pytest.mark.parametrize("process", [0, 1])
def test_only_process_0_writes_the_run_directory(tmp_path, monkeypatch, process):
    """Multi-host: every process runs the loop; only process 0 writes. Training is stubbed
    (same shapes as train_cohort's results) so no MJX program is compiled."""
    import jax

    from evojax_morph import config as C
    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n = len(cohort.trained)
        fitness = np.arange(n, dtype=np.float64)
        curves, curve_steps = np.zeros((n, 2)), np.tile([0.0, steps], (n, 1))
        return Rows(fitness, curves, curve_steps, {"w": np.zeros((n, 3))}), None

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)
    monkeypatch.setattr(jax, "process_index", lambda: process)
    run_dir = tmp_path / "run"
    assert evolution.run(C.preset("smoke"), str(run_dir)) == 0
    written = sorted(p.name for p in run_dir.iterdir())
    if process == 0:
        assert {"config.json", "checkpoint.json", "metrics.csv", "gen_000", "gen_001"} <= set(written)
    else:
        assert written == [], written


def test_continue_mode_resume_reloads_the_carried_rows(tmp_path, monkeypatch):
    """--run.survivors continue + --resume: the rows saved after generation 0 are what
    generation 1 starts from after a restart (training stubbed: no MJX compile)."""
    import dataclasses

    import jax
    import jax.numpy as jnp
    from flax import struct

    from evojax_morph import config as C
    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows

    @struct.dataclass
    class FakeState:
        agent: dict
        buffer: tuple
        key: jax.Array

    seen = []

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n = len(cohort.trained)
        g = len(seen)
        state = FakeState(agent={"w": jnp.full((n, 2), float(g)) + jnp.arange(n)[:, None]},
                          buffer=(jnp.arange(n) * 10 + g,), key=jax.random.split(jax.random.key(g), n))
        seen.append(carried(state) if callable(carried) else carried)
        fitness = np.arange(n, dtype=np.float64)
        return Rows(fitness, np.zeros((n, 1)), np.zeros((n, 1)), {"w": np.zeros((n, 3))}), state

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)
    cfg = C.preset("smoke")
    one = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, generations=1, survivors="continue"))
    run_dir = str(tmp_path / "run")
    assert evolution.run(one, run_dir) == 0
    assert os.path.isfile(os.path.join(run_dir, "survivors_gen001.npz"))
    two = dataclasses.replace(one, run=dataclasses.replace(one.run, generations=2))
    assert evolution.run(two, run_dir, resume=True) == 0
    assert seen[0] is None and seen[1]  # a fresh start carries nothing; the resumed one does
    gen1 = json.load(open(os.path.join(run_dir, "gen_001", "lineage.json")))
    survivors = sorted(e["index"] for e in gen1 if not e["parents"])  # the Ant included
    assert sorted(seen[1]) == survivors
    for i in survivors:  # generation 0's rows, as the stub built them
        agent, buffer, _ = seen[1][i]
        np.testing.assert_array_equal(agent["w"], np.full(2, float(i)))
        np.testing.assert_array_equal(buffer[0], i * 10)


def test_the_learner_and_the_evolver_take_the_env_values():
    """No mirrored fields: the learner's evaluations last the env's episodes, the evolver
    keeps genomes in the env's capacity; a config still giving the retired fields must agree
    with the env's (one line naming both otherwise)."""
    from evojax_morph import config as C
    from evojax_morph import errors
    from evojax_morph.sim.env import make_env
    from evojax_morph.evolve.evolver import Evolver
    from evojax_morph.td3 import learner

    cfg = C.resolve("smoke", None, {"env.episode_length": 50, "env.capacity.max_legs": 5})
    assert not hasattr(cfg.td3, "episode_length") and not hasattr(cfg.evolve, "capacity")
    assert learner.episode_length(make_env(cfg.env)) == 50
    assert Evolver(cfg.evolve, cfg.env.capacity).capacity.max_legs == 5
    old = {"env": {"episode_length": 70}, "td3": {"episode_length": 70}, "evolve": {"capacity": {"max_legs": 4}}}
    assert C.resolve("smoke", old, {}) == C.resolve("smoke", {"env": {"episode_length": 70}}, {})
    with pytest.raises(errors.ConfigError, match=r"^td3.episode_length: no longer a field \(env.episode_length is used\); "
                                            r"this config has 60, but env.episode_length is 50"):
        C.resolve("smoke", {"env": {"episode_length": 50}, "td3": {"episode_length": 60}}, {})


def _stub_training(monkeypatch, calls, stop_at=None):
    """train_cohort stubbed (no MJX compile): records the genomes it trains. Every
    row's curve is distinct ((generation, row) readable from it), its fitness is the
    curve's max and its actor's first weight is the curve's first value, so a row's files
    can be traced back to the training that made them. ``stop_at`` = (generation,
    StopRequest): that generation asks for a stop after its first evaluation chunk."""
    from evojax_morph.body import genome as G
    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n, gen = len(cohort.trained), len(calls)
        calls.append([G.to_dict(cohort.genomes[i]) for i in cohort.trained])
        k = max(1, steps // 200)
        curves = 100.0 * gen + np.arange(n)[:, None] + np.arange(k)[None] / 10
        curve_steps = np.tile(200.0 * np.arange(k), (n, 1))
        fitness = curves.max(axis=1)
        if stop_at is not None and stop_at[0] == gen:
            stop_at[1].request()
        if progress is not None:
            progress(1, 200, fitness)
        actors = {"layer/w": curves[:, :1] * np.ones((n, 3)), "layer/b": np.full((n, 2), float(gen))}
        return Rows(fitness, curves, curve_steps, actors), None

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)


def _actors(run_dir, gen):
    with np.load(os.path.join(run_dir, f"gen_{gen:03d}", "actors.npz"), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _earned(g, i):
    ok = ~np.isnan(g.env_steps[i])
    return g.curves[i][ok], g.env_steps[i][ok]


def test_keep_survivors_are_not_trained_again_and_keep_what_earned_their_fitness(tmp_path, monkeypatch, capsys):
    """--run.survivors keep: only the children and the Ant train after generation 0; a kept
    survivor's row (fitness, curves, actor) in every later generation is the one that earned
    its fitness, its lineage says so; a resumed run (read back from disk) writes the same."""
    from evojax_morph import config as C
    from evojax_morph.body import genome as G
    from evojax_morph.store import rundir
    from evojax_morph.store import generation
    from evojax_morph.loop import evolution

    cfg = C.resolve("smoke", None, {"run.generations": 3, "run.budget": "linear"})  # curves grow per generation
    calls = []
    _stub_training(monkeypatch, calls)
    a = str(tmp_path / "a")
    assert evolution.run(cfg, a) == 0
    assert "survivor (trained in gen 0)" in capsys.readouterr().out
    gens = [generation.load_generation(a, g) for g in range(3)]
    assert [len(c) for c in calls] == [5, 3, 3]  # 4 bodies + the Ant; then 2 children + the Ant
    for g in range(3):
        cur, actors = gens[g], _actors(a, g)
        for i in range(cur.size):  # every row: curve, fitness and actor from one training
            curve, _ = _earned(cur, i)
            assert cur.fitness[i] == curve.max() and actors[f"ind_{i:02d}/layer/w"][0] == curve[0]
        if g == 0:
            continue
        prev, prev_actors = gens[g - 1], _actors(a, g - 1)
        survivors = [e["index"] for e in cur.lineage if e["ops"] == ["survivor"]]
        children = [e["index"] for e in cur.lineage if e["parents"] and e["index"] < 4]
        assert len(survivors) == 2 and len(children) == 2
        assert calls[g] == [G.to_dict(cur.genomes[i]) for i in children + [4]]
        for i in survivors:
            assert cur.fitness[i] == prev.fitness[i]
            for x, y in zip(_earned(cur, i), _earned(prev, i)):
                np.testing.assert_array_equal(x, y)
            for name in ("layer/w", "layer/b"):
                np.testing.assert_array_equal(actors[f"ind_{i:02d}/{name}"], prev_actors[f"ind_{i:02d}/{name}"])
            was_survivor = prev.lineage[i]["ops"] == ["survivor"]
            assert cur.lineage[i]["trained_in"] == (prev.lineage[i]["trained_in"] if was_survivor else g - 1)
        best = cur.best(rundir.ROLE_EVOLVED)  # what render replays by default: the actor of its curves
        assert actors[f"ind_{best:02d}/layer/w"][0] == _earned(cur, best)[0][0]

    # the same run, resumed after every generation: the kept rows come back from the files
    b = str(tmp_path / "b")
    calls.clear()
    for n in (1, 2, 3):
        assert evolution.run(dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, generations=n)), b,
                         resume=n > 1) == 0
    for g in range(3):
        for name in ("fitness.csv", "curves.csv", "lineage.json"):
            assert open(os.path.join(a, f"gen_{g:03d}", name)).read() == \
                open(os.path.join(b, f"gen_{g:03d}", name)).read(), (g, name)
        x, y = _actors(a, g), _actors(b, g)
        assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)


@pytest.mark.parametrize("mode, sizes", [("exact", [5, 3, 3]), ("first", [5, 5, 5])])
def test_run_batch_first_keeps_generation_0s_batch_size(tmp_path, monkeypatch, mode, sizes):
    """--run.batch first: every generation's batch has generation 0's size (one compile), the
    same rows training as with exact; exact: kept survivors leave the batch."""
    from evojax_morph import config as C
    from evojax_morph.loop import evolution

    cfg = C.resolve("smoke", None, {"run.generations": 3, "run.batch": mode})
    calls, batches = [], []
    _stub_training(monkeypatch, calls)
    stub = evolution.train_cohort

    def recording(trainer, env, cohort, *a, **kw):
        batches.append(len(cohort.order))
        return stub(trainer, env, cohort, *a, **kw)

    monkeypatch.setattr(evolution, "train_cohort", recording)
    assert evolution.run(cfg, str(tmp_path / "run")) == 0
    assert batches == sizes and [len(c) for c in calls] == [5, 3, 3]


def _listing(run_dir):
    out = {}
    for root, _, files in os.walk(run_dir):
        for f in files:
            st = os.stat(os.path.join(root, f))
            out[os.path.relpath(os.path.join(root, f), run_dir)] = (st.st_size, st.st_mtime_ns)
    return out


def test_resume_changes_only_what_may_change(tmp_path, monkeypatch, capsys):
    """--resume takes --run.generations and --devices (written into config.json), refuses
    any other change, --preset and --config with one line each (exit 2); a complete run
    says so and is left exactly as it was (no new files in tb/)."""
    from evojax_morph.cli import train as cli

    _stub_training(monkeypatch, [])
    d = str(tmp_path / "run")
    assert cli.main(["--run-dir", d, "--run.generations", "1"]) == 0
    config_file = tmp_path / "c.json"
    config_file.write_text('{"run": {"generations": 3}}')
    capsys.readouterr()
    before = _listing(d)
    for args, start in [
        (["--td3.batch_size", "5"], "error: --td3.batch_size: cannot change on --resume (the run was trained with 64"),
        (["--baseline", "none"], "error: --baseline: cannot change on --resume (the run was trained with ant"),
        (["--run.survivors", "retrain"], "error: --run.survivors: cannot change on --resume (the run was trained "
                                         "with keep"),
        (["--env.episode_length", "50"], "error: --env.episode_length: cannot change on --resume"),
        (["--preset", "paper"], "error: --preset: cannot be used with --resume"),
        (["--config", str(config_file)], "error: --config: cannot be used with --resume"),
        (["--run-dir", str(tmp_path / "elsewhere")], "error: --run-dir: cannot be used with --resume"),
    ]:
        assert cli.main(["--resume", d, *args]) == 2, args
        captured = capsys.readouterr()
        assert captured.err.startswith(start) and captured.err.count("\n") == 1, captured.err
    assert cli.main(["--resume", d]) == 0
    assert capsys.readouterr().out == f"{d}: complete (1/1 generations); add --run.generations N to extend it\n"
    assert cli.main(["--resume", d, "--td3.batch_size", "64"]) == 0  # an unchanged value is no change
    capsys.readouterr()
    assert _listing(d) == before  # nothing created or rewritten
    assert cli.main(["--resume", d, "--run.generations", "2", "--devices", "1"]) == 0
    run_fields = json.load(open(os.path.join(d, "config.json")))["run"]
    assert (run_fields["generations"], run_fields["devices"]) == (2, 1)
    assert _checkpoint(d)["generation"] == 2
    out = capsys.readouterr().out
    assert "gen 1 (2 of 2): " in out and "gen_001" not in out
    assert "(resumed: this process's first compile)..." in out  # not "first generation"
    assert f"done: 2 generations (gen 0 to gen 1) in {d}" in out
    assert cli.main(["--resume", d, "--run.generations", "1"]) == 2
    assert "the run already has 2 generations" in capsys.readouterr().err


def test_a_stop_between_chunks_writes_nothing_of_the_generation(tmp_path, monkeypatch):
    """What the first Ctrl-C asks for: run() returns 130 after the current evaluation chunk;
    the unfinished generation leaves no directory that looks complete (at most its paused
    state, which the stub here has none of), no temporary file, and the checkpoint stays at the
    last completed generation."""
    from evojax_morph import config as C
    from evojax_morph.store import rundir
    from evojax_morph.loop import evolution
    from evojax_morph.stop import StopRequest

    stop = StopRequest()
    _stub_training(monkeypatch, [], stop_at=(1, stop))
    d = str(tmp_path / "run")
    assert evolution.run(C.resolve("smoke", None, {"run.generations": 3}), d, stop=stop) == 130
    assert rundir.generations(d) == [0] and not os.path.exists(os.path.join(d, "gen_001"))
    assert _checkpoint(d)["generation"] == 1
    assert not [f for f in _listing(d) if ".tmp" in f]


def test_readme_starts_with_a_venv_and_a_test_command_that_prints_its_counts():
    import re
    import tomllib

    readme = open(os.path.join(ROOT, "README.md")).read()
    first = re.search(r"```bash\n(.*?)```", readme, re.S).group(1).strip().splitlines()
    assert len(first) == 2  # the two commands: install + run, test
    assert first[0].startswith("python3 -m venv .venv && . .venv/bin/activate && pip install -e '.[test]' && ")
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        addopts = tomllib.load(f)["tool"]["pytest"]["ini_options"]["addopts"].split()
    test = first[1].split("#")[0].split()
    assert test[:3] == ["python", "-m", "pytest"]
    assert (test + addopts).count("-q") <= 1  # -qq would drop the "N passed, M skipped" line


def test_a_second_run_on_a_directory_is_refused(tmp_path, monkeypatch, capsys):
    """While a run holds its directory, another one started or resumed there is refused
    with one line (exit 2) and changes nothing; the line names the process running it and
    what to do, never "use --resume" (which would be refused the same way)."""
    from evojax_morph.cli import train as cli
    from evojax_morph.store import rundir
    from evojax_morph.store import lock as run_lock

    _stub_training(monkeypatch, [])
    d = str(tmp_path / "run")
    assert cli.main(["--run-dir", d, "--run.generations", "1"]) == 0
    capsys.readouterr()
    assert run_lock.holder(d) is False  # its lock file is there, held by no one
    busy = (f"error: {d}: another process (pid {os.getpid()}) is running this run (or packing it); wait for it to "
            f"end or stop it (Ctrl-C where it runs, or kill -INT {os.getpid()}), or give another --run-dir\n")
    with run_lock.lock(d):  # as a running run holds it
        assert run_lock.holder(d) == os.getpid()
        before = _listing(d)
        for args in (["--resume", d, "--run.generations", "2"], ["--run-dir", d]):
            assert cli.main(args) == 2, args
            assert capsys.readouterr().err == busy, args
        fresh = str(tmp_path / "fresh")
        with run_lock.lock(fresh):
            out = _train("--run-dir", fresh, timeout=300)  # another process, a new run
        assert out.returncode == 2 and out.stderr.splitlines()[-1].startswith(
            f"error: {fresh}: another process (pid {os.getpid()}) is running this run"), out.stderr
        assert _listing(d) == before and os.listdir(fresh) == [rundir.LOCK]
    assert cli.main(["--resume", d, "--run.generations", "2"]) == 0  # released: it goes on


def test_a_full_disk_at_a_checkpoint_keeps_the_previous_one(tmp_path, monkeypatch, capsys):
    """The checkpoint after generation 0 fails midway (ENOSPC): one line, exit 1, the
    generation-0 checkpoint still loads, no temporary file; once there is room again,
    --resume finishes the run as if nothing happened."""
    import errno

    from evojax_morph.store import checkpoint
    from evojax_morph.cli import train as cli
    from evojax_morph import files as evojax_morph_files
    from evojax_morph import config as C

    calls = []
    _stub_training(monkeypatch, calls)
    real, failed = evojax_morph_files._write_all, []

    def write_all(fd, data):
        name = os.readlink(f"/proc/self/fd/{fd}")
        if "checkpoint.json" in os.path.basename(name) and len(calls) == 1 and not failed:
            failed.append(name)
            real(fd, data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd, data)

    monkeypatch.setattr(evojax_morph_files, "_write_all", write_all)
    d = str(tmp_path / "run")
    assert cli.main(["--run-dir", d, "--run.generations", "2"]) == 1
    err = capsys.readouterr().err
    assert failed and err.count("\n") == 1 and err.startswith("error: ") and "No space left on device" in err
    assert f"--resume {d}" in err
    assert checkpoint.load(d, C.preset("smoke").env.capacity).generation == 0
    assert not [f for f in _listing(d) if ".tmp" in f]
    calls.clear()  # the stub's curves count generations by its calls
    assert cli.main(["--resume", d]) == 0
    calls.clear()
    clean = str(tmp_path / "clean")
    assert cli.main(["--run-dir", clean, "--run.generations", "2"]) == 0
    assert _checkpoint(d) == _checkpoint(clean)


def test_train_runs_without_opengl_when_mujoco_gl_is_unusable(monkeypatch, capsys):
    """MUJOCO_GL=osmesa without libOSMesa: importing mujoco would fail with PyOpenGL's
    traceback, but training renders nothing: one note, and OpenGL is turned off."""
    from evojax_morph.cli import train as cli
    from evojax_morph.view import gl

    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)  # mujoco sets it to the backend it was imported with
    monkeypatch.setattr(gl, "_loadable", lambda name: False)
    cli.gl_off_if_unusable()
    assert os.environ["MUJOCO_GL"] == "disable"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "apt-get install libosmesa6" in err and "MUJOCO_GL=disable" in err
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setattr(gl, "_loadable", lambda name: True)
    cli.gl_off_if_unusable()  # usable: left alone
    assert os.environ["MUJOCO_GL"] == "osmesa" and capsys.readouterr().err == ""
    out = subprocess.run([sys.executable, "-c", "import mujoco"], env={**ENV, "MUJOCO_GL": "disable"},
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


def test_one_command_for_every_tool():
    """python -m evojax_morph {train,render,report,mjcf}: each module's command, one-line
    errors (exit 2, no traceback) for all of them, nothing heavy imported to say so."""
    def cmd(*args):
        return subprocess.run([sys.executable, "-m", "evojax_morph", *args], cwd=ROOT, env=ENV,
                              capture_output=True, text=True, timeout=120)

    out = cmd()
    assert out.returncode == 0 and all(c in out.stdout for c in ("train", "render", "report", "mjcf"))
    out = cmd("mjcf", os.path.join(ROOT, "evojax_morph", "assets", "ant.json"))
    assert out.returncode == 0 and out.stdout.startswith("<mujoco")
    for args, needle in [(["trian"], "unknown command 'trian' (did you mean train?)"),
                         (["train", "--td3.batchsize", "5"], "did you mean --td3.batch_size?"),
                         (["train", "--resume", "/nonexistent/run"], "not a run directory"),
                         (["render", "/nonexistent/run"], "not a run directory"),
                         (["report", "/nonexistent/run", "--frames", "x"], "--frames: invalid int value"),
                         (["mjcf", "/nonexistent.json"], "/nonexistent.json")]:
        out = cmd(*args)
        lines = out.stderr.strip().splitlines()
        assert out.returncode == 2 and len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], \
            (args, out.stderr)
    code = ("import json, sys\nfrom evojax_morph.cli.main import main\n"
            "rc = main(['train', '--td3.batch_size', '0'])\nprint(json.dumps([rc, 'jax' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=120)
    assert json.loads(out.stdout.splitlines()[-1]) == [2, False], out


def test_tensorboard_best_over_ant_is_left_out_where_a_ratio_means_nothing(tmp_path):
    """generation/best_over_ant is plots.best_over_ant: left out when the Ant's fitness is
    <= 0 (a raw ratio went negative there; a NaN made tensorboardX warn after every
    generation), the ratio otherwise; no scalar is ever NaN or infinite."""
    from rich.console import Console

    from evojax_morph.body import genome as G
    from evojax_morph.loop import progress
    from evojax_morph.store.generation import GenerationRecord

    scalars = {}

    class Writer:
        def add_scalar(self, name, value, step):
            scalars[(name, step)] = value

        def flush(self):
            pass

    report = progress.Reporter(str(tmp_path), 2, Console(file=open(os.devnull, "w")))
    report._tb = Writer()
    roles, lineage = ["evolved", "evolved", "baseline:ant"], [{"parents": [], "ops": ["init"]}] * 3
    for gen, ant in ((0, -5.0), (1, 4.0), (2, float("nan"))):
        report.start_generation(gen, 1, 3)
        report.eval_done(1, 100, np.array([2.0, -np.inf if gen == 2 else 8.0, ant]), 2)
        fitness = [-np.inf, -np.inf, ant] if gen == 2 else [2.0, 8.0, ant]
        report.end_generation(GenerationRecord(gen, [G.ant()] * 3, fitness, roles, np.zeros((3, 0)), np.zeros((3, 0)),
                                               lineage), 1.0, 100)
    assert ("generation/best_over_ant", 0) not in scalars and scalars[("generation/best_over_ant", 1)] == 2.0
    assert ("generation/ant", 2) not in scalars and ("generation/best", 2) not in scalars  # NaN, -inf: left out
    assert ("generation/wall_s", 2) in scalars and ("train/best_fitness", 300) in scalars
    assert all(np.isfinite(v) for v in scalars.values()), scalars


def test_config_json_from_before_the_mirrored_fields_went_still_resumes(tmp_path, monkeypatch, capsys):
    """A run started when evolve.capacity and td3.episode_length mirrored env.capacity and
    env.episode_length wrote both into config.json: it still resumes (the retired fields
    agree, so they are dropped); a file where one disagrees is refused with one line naming
    both; the command line no longer takes them."""
    from evojax_morph.cli import train as cli
    from evojax_morph.store import run_config
    from evojax_morph import config as C

    _stub_training(monkeypatch, [])
    d = str(tmp_path / "old")
    assert cli.main(["--run-dir", d, "--run.generations", "1"]) == 0
    path = os.path.join(d, "config.json")
    data = json.load(open(path))
    data["evolve"]["capacity"] = dict(data["env"]["capacity"])  # as runs before the change wrote it
    data["td3"]["episode_length"] = data["env"]["episode_length"]
    open(path, "w").write(json.dumps(data))
    assert run_config.load_config(d) == C.resolve("smoke", None, {"run.generations": 1})
    capsys.readouterr()
    assert cli.main(["--resume", d, "--run.generations", "2"]) == 0
    assert _checkpoint(d)["generation"] == 2 and "capacity" not in json.load(open(path))["evolve"]
    assert "episode_length" not in json.load(open(path))["td3"]
    data["evolve"]["capacity"] = {"max_legs": 6, "max_segments": 4}
    data["run"]["generations"] = 2
    open(path, "w").write(json.dumps(data))
    capsys.readouterr()
    assert cli.main(["--resume", d, "--run.generations", "3"]) == 2
    assert capsys.readouterr().err == (
        f"error: {path}: evolve.capacity: no longer a field (env.capacity is used); this config has "
        '{"max_legs": 6, "max_segments": 4}, but env.capacity is {"max_legs": 4, "max_segments": 3}: '
        "set env.capacity instead\n")
    assert cli.main(["--evolve.capacity.max_legs", "5"]) == 2
    assert "unknown option --evolve.capacity.max_legs (did you mean --env.capacity.max_legs?)" in capsys.readouterr().err
    assert cli.main(["--td3.episode_length", "5"]) == 2
    assert "unknown option --td3.episode_length (did you mean --env.episode_length?)" in capsys.readouterr().err


@pytest.mark.parametrize("overrides, path", [
    ({"td3.batch_size": 0}, "td3.batch_size"),
    ({"env.physics.iterations": 0}, "env.physics.iterations"),
    ({"env.physics.integrator": "Leapfrog"}, "env.physics.integrator"),
    ({"env.frame_skip": 0}, "env.frame_skip"),
    ({"env.capacity.max_legs": 0}, "env.capacity.max_legs"),
    ({"env.capacity.max_legs": 3}, "evolve.init_legs"),
    ({"evolve.p_add_leg": 2.0}, "evolve.p_add_leg"),
    ({"run.survivors": "all"}, "run.survivors"),
    ({"td3.hidden": "wide"}, "td3.hidden"),
    ({"env.healthy_z": [1.0]}, "env.healthy_z"),  # a pair of one or three: the pair named, not "env"
    ({"evolve.init_legs": [1, 2, 3]}, "evolve.init_legs"),
])
def test_every_config_error_is_one_type_with_the_field_path(overrides, path):
    """Whatever section refuses a value, the error is config.ConfigError (a ValueError)
    whose ``path`` is the field's dotted path as the config nests it."""
    from evojax_morph import config as C
    from evojax_morph import errors

    with pytest.raises(errors.ConfigError) as e:
        C.resolve("smoke", None, overrides)
    assert e.value.path == path and str(e.value).startswith(f"{path}: ") and str(e.value).count(f"{path}:") == 1


@pytest.mark.parametrize("mode, steps, fitness", [
    ("max", [600, 0, 0, 0, 0], [50.0, -1.0, -2.0, -3.0, -4.0]),
    ("max-trained", [600, 400, 400, 400, 400], [50.0, -3.0, -4.0, -5.0, -6.0]),
    ("mean-last", [400, 400, 400, 400, 400], [24.0, -3.5, -4.5, -5.5, -6.5]),
])
def test_run_fitness_reaches_the_learner_fitness_csv_and_the_log(tmp_path, monkeypatch, capsys, mode, steps, fitness):
    """--run.fitness is the learner's rule (train_cohort gets a trainer built with it); each
    row of fitness.csv says which evaluation gave its fitness and what its t = 0 evaluation
    was; the log notes that most bodies never beat their t = 0 score. Training stubbed: every
    body's evaluations fall from t = 0 on, but body 0's last one (smoke: evaluations at 0,
    200, 400, 600 env steps, warm-up 200)."""
    from evojax_morph.cli import train as cli
    from evojax_morph.store import generation
    from evojax_morph.store import run_config
    from evojax_morph.loop import evolution
    from evojax_morph.td3 import fitness as F
    from evojax_morph.loop.cohort import Rows

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n, k = len(cohort.trained), steps // 200 + 1
        at = np.tile(200.0 * np.arange(k), (n, 1))
        curves = -np.arange(k)[None] - np.arange(n)[:, None] - 0.0
        curves[0, -1] = 50.0
        f, _ = F.of_curves(curves, at, trainer.rule)  # what the learner's fitness_fn computes
        return Rows(f, curves, at, {"layer/w": np.zeros((n, 3))}), None

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)
    d = str(tmp_path / "run")
    args = ["--run-dir", d, "--run.generations", "1", "--run.fitness", mode, "--run.fitness_last", "2"]
    assert cli.main(args) == 0
    out = capsys.readouterr().out
    g = generation.load_generation(d, 0)
    np.testing.assert_allclose(g.fitness, fitness)
    np.testing.assert_array_equal(g.fitness_step, steps)
    np.testing.assert_array_equal(g.t0_return, [0.0, -1.0, -2.0, -3.0, -4.0])
    note = [line for line in out.splitlines() if line.startswith("note: gen 0")]
    assert len(note) == 1 and "4 of 5 bodies trained never beat their t = 0 evaluation" in note[0], out
    assert ("under run.fitness max that t = 0 score is their fitness" in note[0]) == (mode == "max")
    assert run_config.read_config(d)["run"]["fitness"] == mode and "fitness" not in run_config.read_config(d)["td3"]


def test_a_run_from_before_run_fitness_resumes(tmp_path, monkeypatch):
    """A config.json with td3.fitness (and a fitness.csv of three columns) resumes, under the
    rule it was trained with; a resume cannot change the rule."""
    from evojax_morph.cli import train as cli
    from evojax_morph.store import generation
    from evojax_morph.store import run_config

    _stub_training(monkeypatch, [])
    d = str(tmp_path / "old")
    assert cli.main(["--run-dir", d, "--run.generations", "1"]) == 0
    path = os.path.join(d, "config.json")
    data = json.load(open(path))
    del data["run"]["fitness"], data["run"]["fitness_last"]
    data["td3"].update(fitness="mean_last_k", fitness_k=2)
    open(path, "w").write(json.dumps(data))
    csv_path = os.path.join(d, "gen_000", "fitness.csv")
    rows = [line.split(",")[:3] for line in open(csv_path).read().splitlines()]
    open(csv_path, "w").write("\n".join(",".join(r) for r in rows) + "\n")
    assert cli.main(["--resume", d, "--run.fitness", "max"]) == 2
    assert cli.main(["--resume", d, "--run.generations", "2"]) == 0
    assert _checkpoint(d)["generation"] == 2
    cfg = run_config.load_config(d)
    assert (cfg.run.fitness, cfg.run.fitness_last) == ("mean-last", 2) and "fitness" not in json.load(open(path))["td3"]
    assert np.all(np.isfinite(generation.load_generation(d, 0).fitness_step))  # read off its curves
