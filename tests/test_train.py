"""``python -m evojax_morph.train`` end to end on the smoke preset: artifacts, resume after
kill -9, Ctrl-C, bad input, and the render command on a trained body."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")}


def _train(*args, **kw):
    return subprocess.run([sys.executable, "-m", "evojax_morph.train", *args], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, **kw)


def _start(*args):
    return subprocess.Popen([sys.executable, "-m", "evojax_morph.train", *args], cwd=ROOT, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(path, proc, timeout=900):
    t = time.time()
    while not os.path.exists(path):
        assert proc.poll() is None, proc.communicate()
        assert time.time() - t < timeout, f"{path} never appeared"
        time.sleep(0.5)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    run_dir = str(tmp_path_factory.mktemp("smoke") / "run")
    out = _train("--preset", "smoke", "--run-dir", run_dir, timeout=1500)
    assert out.returncode == 0, out.stderr[-3000:]
    return run_dir, out


def _checkpoint(run_dir):
    with open(os.path.join(run_dir, "checkpoint.json")) as f:
        return json.load(f)


def test_smoke_run_leaves_every_artifact(smoke_run):
    run_dir, out = smoke_run
    for name in ("config.json", "checkpoint.json", "metrics.csv", "best_vs_ant.png"):
        assert os.path.isfile(os.path.join(run_dir, name)), name
    for gen in (0, 1):
        g = os.path.join(run_dir, f"gen_{gen:03d}")
        for name in ("fitness.csv", "curves.csv", "lineage.json", "actors.npz", "fitness_curves.png",
                     "ind_00.json", "ind_00.xml", "ind_04.json"):  # ind_04 = the Ant baseline
            assert os.path.isfile(os.path.join(g, name)), (gen, name)
    from evojax_morph import rundir

    gen1 = rundir.load_generation(run_dir, 1)
    assert len(gen1.genomes) == 5 and np.isfinite(gen1.fitness[-1])
    assert _checkpoint(run_dir)["generation"] == 2
    with np.load(os.path.join(run_dir, "gen_001", "actors.npz"), allow_pickle=False) as z:
        assert len(z.files) > 0
    assert "generation 1:" in out.stdout and "best/ant" in out.stdout


def test_kill_9_then_resume_reproduces_the_run(smoke_run, tmp_path):
    run_dir, _ = smoke_run
    other = str(tmp_path / "killed")
    proc = _start("--preset", "smoke", "--run-dir", other)
    _wait_for(os.path.join(other, "gen_000", "lineage.json"), proc)
    # wait until generation 1 started (checkpoint of gen 1 written), then kill mid-generation
    t = time.time()
    while _checkpoint(other)["generation"] < 1 and time.time() - t < 300:
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    out = _train("--resume", other, timeout=1500)
    assert out.returncode == 0, out.stderr[-3000:]
    a, b = _checkpoint(run_dir), _checkpoint(other)
    assert a["population"] == b["population"]
    assert a["fitness"] == b["fitness"]
    for gen in (0, 1):
        fa = open(os.path.join(run_dir, f"gen_{gen:03d}", "fitness.csv")).read()
        fb = open(os.path.join(other, f"gen_{gen:03d}", "fitness.csv")).read()
        assert fa == fb


def test_ctrl_c_stops_cleanly_and_keeps_the_checkpoint(tmp_path):
    run_dir = str(tmp_path / "interrupted")
    proc = _start("--preset", "smoke", "--run-dir", run_dir)
    _wait_for(os.path.join(run_dir, "checkpoint.json"), proc)
    time.sleep(3)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=600)  # a signal lands once XLA compilation returns
    assert proc.returncode == 130, stderr[-2000:]
    assert "--resume" in stderr and "Traceback" not in stderr
    assert _checkpoint(run_dir)["generation"] == 0


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--td3.batch_size", "0"], "td3.batch_size"),
        (["--preset", "nope"], "--preset"),
        (["--env.physics.integrator", "Leapfrog"], "physics.integrator"),
        (["--resume", "/nonexistent/run"], "not a run directory"),
        (["--config", "/nonexistent.json"], "/nonexistent.json"),
    ],
)
def test_bad_input_is_one_line_exit_2(args, needle):
    out = _train(*args, timeout=120)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("error:"), out.stderr


def test_damaged_checkpoint_is_refused_and_kept(tmp_path, smoke_run):
    run_dir, _ = smoke_run
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "config.json").write_text(open(os.path.join(run_dir, "config.json")).read())
    (damaged / "checkpoint.json").write_text('{"format": "evojax-morph/checkpoint@1", "generation": ')
    before = (damaged / "checkpoint.json").read_text()
    out = _train("--resume", str(damaged), timeout=300)
    assert out.returncode == 2 and "damaged checkpoint" in out.stderr
    assert (damaged / "checkpoint.json").read_text() == before


def test_help_documents_every_option():
    out = _train("--help", timeout=120)
    assert out.returncode == 0
    for opt in ("--preset", "--resume", "--run-dir", "--td3.batch_size", "--env.physics.integrator",
                "--evolve.p_add_leg", "--run.survivors"):
        assert opt in out.stdout


def test_render_replays_a_trained_smoke_body(smoke_run, tmp_path):
    run_dir, _ = smoke_run
    out = subprocess.run([sys.executable, "-m", "evojax_morph.render", run_dir, "--generation", "1",
                          "--individual", "4", "--out", str(tmp_path), "--frames", "20"],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    files = os.listdir(tmp_path)
    assert any(f.endswith(".png") for f in files) and any(f.endswith(".gif") for f in files)
    assert "agree: yes" in out.stdout, out.stdout


def test_survivors_continue_training(tmp_path):
    """--run.survivors continue: a survivor's first evaluation of generation 1 is its
    carried agent's (equal to its last of generation 0); children start afresh."""
    run_dir = str(tmp_path / "continue")
    # 400 steps (2 evaluations) instead of 600: same compiled programs, a third less time
    out = _train("--preset", "smoke", "--run-dir", run_dir, "--run.survivors", "continue",
                 "--run.steps_per_generation", "400", timeout=1500)
    assert out.returncode == 0, out.stderr[-3000:]
    from evojax_morph import rundir

    g0, g1 = rundir.load_generation(run_dir, 0), rundir.load_generation(run_dir, 1)
    last0 = np.array([row[np.isfinite(row)][-1] for row in g0.curves])
    survivors = [e["index"] for e in g1.lineage if not e["parents"]]  # the Ant included
    children = [e["index"] for e in g1.lineage if e["parents"]]
    assert survivors and children
    np.testing.assert_allclose(g1.curves[survivors, 0], last0[survivors], rtol=1e-4, atol=1e-3)
    # a survivor's fitness is from this generation's evaluations, not copied over
    assert all(g1.fitness[i] == np.nanmax(g1.curves[i]) for i in survivors)
    # only the rows the next generation (2) would continue from are kept on disk
    assert sorted(f for f in os.listdir(run_dir) if f.startswith("survivors_")) == ["survivors_gen002.npz"]


@pytest.mark.parametrize("process", [0, 1])
def test_only_process_0_writes_the_run_directory(tmp_path, monkeypatch, process):
    """Multi-host: every process runs the loop; only process 0 writes. Training is stubbed
    (same shapes as train_generation's results) so no MJX program is compiled."""
    import jax

    from evojax_morph import config as C
    from evojax_morph import train

    def fake_generation(trainer, env, genomes, steps, key, progress=None, carried=None):
        n = len(genomes)
        fitness = np.arange(n, dtype=np.float64)
        curves, curve_steps = np.zeros((n, 2)), np.tile([0.0, steps], (n, 1))
        return fitness, curves, curve_steps, {"w": np.zeros((n, 3))}, {}, None

    monkeypatch.setattr(train, "train_generation", fake_generation)
    monkeypatch.setattr(jax, "process_index", lambda: process)
    run_dir = tmp_path / "run"
    assert train.run(C.preset("smoke"), str(run_dir)) == 0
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
    from evojax_morph import train

    @struct.dataclass
    class FakeState:
        agent: dict
        buffer: tuple
        key: jax.Array

    seen = []

    def fake_generation(trainer, env, genomes, steps, key, progress=None, carried=None):
        n = len(genomes)
        g = len(seen)
        state = FakeState(agent={"w": jnp.full((n, 2), float(g)) + jnp.arange(n)[:, None]},
                          buffer=(jnp.arange(n) * 10 + g,), key=jax.random.split(jax.random.key(g), n))
        seen.append(carried(state) if callable(carried) else carried)
        fitness = np.arange(n, dtype=np.float64)
        return fitness, np.zeros((n, 1)), np.zeros((n, 1)), {"w": np.zeros((n, 3))}, {}, state

    monkeypatch.setattr(train, "train_generation", fake_generation)
    cfg = C.preset("smoke")
    one = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, generations=1, survivors="continue"))
    run_dir = str(tmp_path / "run")
    assert train.run(one, run_dir) == 0
    assert os.path.isfile(os.path.join(run_dir, "survivors_gen001.npz"))
    two = dataclasses.replace(one, run=dataclasses.replace(one.run, generations=2))
    assert train.run(two, run_dir, resume=True) == 0
    assert seen[0] is None and seen[1]  # a fresh start carries nothing; the resumed one does
    gen1 = json.load(open(os.path.join(run_dir, "gen_001", "lineage.json")))
    survivors = sorted(e["index"] for e in gen1 if not e["parents"])  # the Ant included
    assert sorted(seen[1]) == survivors
    for i in survivors:  # generation 0's rows, as the stub built them
        agent, buffer, _ = seen[1][i]
        np.testing.assert_array_equal(agent["w"], np.full(2, float(i)))
        np.testing.assert_array_equal(buffer[0], i * 10)


def test_dependent_fields_follow_unless_given():
    """--env.episode_length alone sets td3's too; capacity likewise; an explicit conflict
    is still a one-line config error naming the field."""
    from evojax_morph import config as C

    cfg = C.resolve("smoke", None, {"env.episode_length": 50, "env.capacity.max_legs": 5})
    assert cfg.td3.episode_length == 50 and cfg.evolve.capacity.max_legs == 5
    cfg = C.resolve("smoke", {"env": {"episode_length": 70}}, {})
    assert cfg.td3.episode_length == 70
    with pytest.raises(C.ConfigError, match="td3.episode_length"):
        C.resolve("smoke", None, {"env.episode_length": 50, "td3.episode_length": 60})
