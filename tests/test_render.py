"""Run directory round trip, plots and the render CLI on a tiny fake (untrained) run."""

from __future__ import annotations

import dataclasses
import os
import re
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evojax_morph.body import genome as G
from evojax_morph import tasks
from evojax_morph.body import mjcf
from evojax_morph.store import figures
from evojax_morph.view import render
from evojax_morph.cli import render as cli_render
from evojax_morph.view import replay
from evojax_morph.view import gl
from evojax_morph.store import rundir as R
from evojax_morph.store import metrics
from evojax_morph import files
from evojax_morph.store import generation
from evojax_morph.store import run_config
from evojax_morph.tasks.config import EnvConfig
from evojax_morph.td3.config import TD3Config
from evojax_morph.td3.networks import make_networks

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CAP = G.Capacity(max_legs=4, max_segments=2)
ENV = EnvConfig(capacity=CAP, episode_length=40)
TD3 = TD3Config(hidden=(16, 16), eval_episodes=2, buffer_size=1000, warmup_steps=0)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def small_genome() -> G.Genome:
    hinge = G.Segment(length=0.2, radius=0.05, joint="hinge", axis=(0.0, 0.0, 1.0), range=(-30.0, 30.0))
    ball = G.Segment(length=0.15, radius=0.04, joint="ball", range=(0.0, 45.0))
    return G.Genome(
        body=G.Body(shape="capsule", radius=0.1, length=0.3),
        legs=(G.Leg(attach=(0.1, 0.12, 0.0), segments=(hinge, ball)), G.Leg(attach=(0.1, -0.12, 0.0), segments=(hinge,))),
    )


def init_actors(n: int, spec=None):
    """n randomly initialised actors stacked on a leading axis (td3's actor init), in template
    ``spec``'s layout (default: the full template of CAP)."""
    slots = (spec or CAP).slots
    nets = make_networks(TD3, slots)
    obs = jnp.zeros((1, tasks.get(ENV.task).observation_size(ENV, spec)))
    keys = jax.random.split(jax.random.key(0), n)
    return jax.vmap(lambda k: nets.actor.init(k, obs, jnp.ones((slots,))))(keys)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = str(tmp_path_factory.mktemp("run"))
    run_config.write_config(d, {"env": ENV, "td3": TD3, "evolve": {}, "run": {"seed": 0}})
    genomes = [G.ant(), small_genome()]
    curves = np.array([[0.0, 5.0, 12.5], [1.0, np.nan, -3.0]])
    lineage = [{"index": 0, "parents": [], "ops": []}, {"index": 1, "parents": [0, 1], "ops": ["breed"]}]
    actors = init_actors(2)
    for gen in (0, 1):
        record = generation.GenerationRecord(gen, genomes, [12.5 + gen, -3.0], [R.ROLE_ANT, R.ROLE_EVOLVED], curves,
                                             [0, 100, 200], lineage, actors=actors)
        generation.write_generation(d, record, ENV.physics)
        metrics.write_metrics(d, gen, -3.0, -3.0, 12.5 + gen, 1.5, 400 * (gen + 1))
    return d, genomes, curves, actors


def test_round_trip(run):
    d, genomes, curves, actors = run
    assert R.generations(d) == [0, 1] and R.last_generation(d) == 1
    g = generation.load_generation(d, 0)
    assert g.genomes == genomes and g.roles == [R.ROLE_ANT, R.ROLE_EVOLVED]
    np.testing.assert_array_equal(g.fitness, [12.5, -3.0])
    np.testing.assert_array_equal(g.curves, curves)
    np.testing.assert_array_equal(g.env_steps, [[0, 100, 200]] * 2)
    assert g.lineage[1] == {"index": 1, "parents": [0, 1], "ops": ["breed"]}
    assert g.best() == 0 and g.best(R.ROLE_EVOLVED) == 1
    assert g.latest_eval(1) == (200.0, -3.0)
    assert run_config.env_config(run_config.read_config(d)) == ENV and run_config.td3_config(run_config.read_config(d)) == TD3
    template = replay.SavedActor(TD3, ENV).template()
    for ind in (0, 1):
        p = generation.load_actor(d, 0, ind, template)
        assert jax.tree.structure(p) == jax.tree.structure(template)
        jax.tree.map(lambda a, b: np.testing.assert_array_equal(a, np.asarray(b)[ind]), p, actors)
    with np.load(os.path.join(d, "gen_000", "actors.npz"), allow_pickle=False) as z:
        assert "ind_01/params/mlp/hidden_0/kernel" in z.files
    for gen in (0, 1):  # gen 1 took its physics from config.json
        xml = open(os.path.join(d, f"gen_{gen:03d}", "ind_01.xml")).read()
        assert xml == mjcf.to_mjcf(genomes[1], ENV.physics)
    assert [r["generation"] for r in metrics.read_metrics(d)] == [0, 1]
    assert not [f for f in os.listdir(os.path.join(d, "gen_000")) if ".tmp" in f]


def test_damaged_files(run, tmp_path):
    d = run[0]
    with pytest.raises(R.RunDirError, match="not a run directory"):
        run_config.read_config(tmp_path)
    with pytest.raises(R.RunDirError, match="no such generation"):
        generation.load_generation(d, 5)
    bad = tmp_path / "bad"
    os.makedirs(bad / "gen_000")
    (bad / "config.json").write_text(open(os.path.join(d, "config.json")).read())
    for name in os.listdir(os.path.join(d, "gen_000")):
        (bad / "gen_000" / name).write_bytes(open(os.path.join(d, "gen_000", name), "rb").read())
    (bad / "gen_000" / "actors.npz").write_bytes(b"not a zip")
    with pytest.raises(R.RunDirError, match=r"actors\.npz: cannot read") as e:
        generation.load_actor(bad, 0, 0, replay.SavedActor(TD3, ENV).template())
    assert "\n" not in str(e.value)
    (bad / "gen_000" / "curves.csv").write_text("individual,eval_index,env_steps,eval_return\n0,0,zero,1\n")
    with pytest.raises(R.RunDirError, match=r"curves\.csv: row 2: not a number"):
        generation.load_generation(bad, 0)
    (bad / "gen_000" / "fitness.csv").write_text("who,what\n")
    with pytest.raises(R.RunDirError, match=r"fitness\.csv: header"):
        generation.load_generation(bad, 0)
    with pytest.raises(R.RunDirError, match="different|another network|shape"):
        generation.load_actor(d, 0, 0, replay.SavedActor(TD3.replace(hidden=(8,)), ENV).template())


def test_plots(run):
    d = run[0]
    for path in (figures.fitness_curves(d, 1), figures.best_vs_ant(d)):
        assert os.path.isfile(path)
        with open(path, "rb") as f:
            assert f.read(8) == PNG_MAGIC
    assert os.path.isfile(os.path.join(d, "gen_001", "fitness_curves.png"))
    assert os.path.isfile(os.path.join(d, "best_vs_ant.png"))


def _cli(*args):
    env = dict(os.environ)  # MUJOCO_GL as tests/conftest.py chose it
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env["JAX_PLATFORMS"] = "cpu"
    # 600 s: the replay check compiles its program (a minute on 2 idle cores; much more on a loaded machine)
    return subprocess.run([sys.executable, "-m", "evojax_morph.render", *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=600)


def test_render_cli(gl, run, tmp_path):
    d = run[0]
    out = tmp_path / "out"
    p = _cli(d, "--individual", "1", "--out", str(out), "--frames", "4", "--seed", "3")
    still, gif = out / "gen_001_ind_01.png", out / "gen_001_ind_01.gif"
    assert still.read_bytes()[:8] == PNG_MAGIC
    import imageio.v3 as iio

    frames = iio.imread(gif, index=None)
    assert frames.shape[0] == 4 and frames.shape[1:3] == (240, 320)
    assert frames.std() > 0  # not a blank image
    assert re.search(r"^replay check, open loop \(the policy's actions from the start pose, 0\.5 s, through the "
                     r"batch's MJX and CPU MuJoCo\): torso [\d.]+ mm apart \(allowed 20\), observations \S+ apart "
                     r"\(allowed 0\.01\); same body and physics: yes$", p.stdout, re.M), p.stdout
    m = re.search(r"^replay check, returns: CPU MuJoCo (-?[\d.]+), the mean of 10 episodes \(sd [\d.]+\) vs batch "
                  r"evaluation (-?[\d.]+) \(its latest, at 200 env steps, a mean of 2 episodes\): (inside|outside) "
                  r"the 95% interval \[(-?[\d.]+), (-?[\d.]+)\] of a 2-episode mean", p.stdout, re.M)
    assert m, p.stdout
    assert float(m.group(2)) == -3.0
    lo, hi = float(m.group(4)), float(m.group(5))
    assert m.group(3) == ("inside" if lo <= -3.0 <= hi else "outside")
    assert p.returncode == 0, p.stderr  # the open loop decides; the returns are said


def test_render_bad_inputs(run, tmp_path, capsys):
    d = run[0]
    cases = [
        ([str(tmp_path / "nope")], "no such directory"),
        ([str(tmp_path)], "not a run directory"),
        ([d, "--generation", "7"], "no such generation"),
        ([d, "--individual", "9"], "no individual 9"),
        ([d, "--individual", "-1"], "no individual -1"),
    ]
    for argv, msg in cases:
        assert cli_render.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and msg in err and err.count("\n") == 1, err
    p = _cli(str(tmp_path / "nope"))  # and through the real command line
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "no such directory" in p.stderr


def test_a_generation_trained_in_a_fitted_template_replays_in_its_layout(gl, run, tmp_path, capsys):
    """gen_GGG/template.json names the template a generation trained in (here the Ant's and a
    two-legged hinge body's: 4 x 2 hinges, a sphere, no ball entries): render builds the
    actor and the CPU replay's observations in that layout; the full template's would not
    fit the saved actors. A run without template.json (the ``run`` fixture) is the full one."""
    from evojax_morph.body import template

    hinges = G.Genome(G.Body("sphere", 0.2), tuple(G.Leg((0.25 * sx, 0.0, 0.0), (
        G.Segment(0.2, 0.05, "hinge", (0.0, 0.0, 1.0), (-30.0, 30.0)),)) for sx in (1, -1)))
    genomes = [G.ant(), hinges]
    spec = template.fit(genomes, CAP)
    assert spec == template.TemplateSpec(4, 2, hinge=True, ball=False, sphere=True, capsule=False,
                                       pattern=("hh", "hh", "hh", "hh"))
    d = str(tmp_path / "fitted")
    run_config.write_config(d, {"env": ENV, "td3": TD3, "evolve": {}, "run": {"seed": 0}})
    lineage = [{"index": 0, "parents": [], "ops": []}, {"index": 1, "parents": [], "ops": ["init"]}]
    generation.write_generation(d, generation.GenerationRecord(
        0, genomes, [1.0, -3.0], [R.ROLE_ANT, R.ROLE_EVOLVED], np.array([[1.0], [-3.0]]), [100], lineage,
        template=spec, actors=init_actors(2, spec)), ENV.physics)
    assert generation.load_template(d, 0) == spec and generation.load_template(run[0], 0) == template.TemplateSpec.full(CAP)
    with pytest.raises(R.RunDirError, match="shape"):
        generation.load_actor(d, 0, 1, replay.SavedActor(TD3, ENV).template())
    for ind in (0, 1):
        assert cli_render.main([d, "--individual", str(ind), "--out", str(tmp_path / "out"), "--frames", "2",
                            "--size", "32x24", "--episodes", "1"]) == 0
    assert "same body and physics: yes" in capsys.readouterr().out  # the fitted layout, in both simulators
    files.write_json(os.path.join(R.gen_dir(d, 0), R.TEMPLATE), template.TemplateSpec.full(CAP).to_dict())
    assert cli_render.main([d, "--individual", "1", "--out", str(tmp_path / "out")]) == 2  # not the layout it trained in
    assert "shape" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------
# The replay check, the GL backend check, and a body that falls


def _small_render_args(d, out):
    return [d, "--individual", "1", "--out", str(out), "--frames", "2", "--size", "32x24", "--episodes", "3"]


def _policy(actors, i, genome, spec):
    from evojax_morph.body.template import action_mask

    return replay.SavedActor(TD3, ENV, spec).policy(jax.tree.map(lambda x: x[i], actors), action_mask(genome, spec))


def test_open_loop_fails_on_a_wrong_model_and_passes_on_the_right_one(run):
    """The replay check's deciding part (view/fidelity.py): the saved policy's actions through
    the batch's simulator (MJX, the padded template) and CPU MuJoCo on the body's own MJCF.
    The right model agrees to float32 rounding; the CPU model made wrong (a gear 20% larger,
    the torso twice as heavy, the joints more damped) is told apart, on the observations of
    the first steps, for the Ant and the small body. (One program for all: the template's.)"""
    from evojax_morph.body.template import TemplateSpec
    from evojax_morph.sim.cpu import CpuEnv
    from evojax_morph.view import fidelity

    spec = TemplateSpec.full(CAP)
    wrong = {
        "gear x 1.2": lambda m: m.actuator_gear.__setitem__((slice(None), 0), m.actuator_gear[:, 0] * 1.2),
        "torso mass x 2": lambda m: m.body_mass.__setitem__(1, m.body_mass[1] * 2),
        "damping x 1.5": lambda m: m.dof_damping.__setitem__(slice(None), m.dof_damping * 1.5),
    }
    for i, genome in enumerate(run[1]):
        policy = _policy(run[3], i, genome, spec)
        right = fidelity.open_loop(CpuEnv(genome, ENV, spec), policy, spec)
        assert right.agree and right.steps == 10 and right.seconds == pytest.approx(0.5), right
        assert right.torso_mm < 1 and right.obs_gap < 1e-3 and right.mismatch() == "", right
        assert right.line().endswith("same body and physics: yes")
        # a run trained under MJX's Warp impl replays through the JAX impl (float64), warp-lang or not
        warp_cfg = dataclasses.replace(ENV, physics=dataclasses.replace(ENV.physics, impl="warp"))
        assert fidelity.open_loop(CpuEnv(genome, warp_cfg, spec), policy, spec) == right
        short = fidelity.open_loop(CpuEnv(genome, dataclasses.replace(ENV, episode_length=4), spec), policy, spec)
        assert short.agree and short.steps == 4 and short.seconds == pytest.approx(0.2), short  # ended early
        for name, change in wrong.items():
            walker = CpuEnv(genome, ENV, spec)
            change(walker.model)
            f = fidelity.open_loop(walker, policy, spec)
            assert not f.agree and f.obs_gap > fidelity.OBS_GAP, (i, name, f)
            assert f.line().endswith("same body and physics: no")
            assert f.mismatch().startswith("the batch's MJX and CPU MuJoCo simulate this body differently under "
                                           "the same actions: "), f.mismatch()
            assert f"in the first {fidelity.OBS_STEPS} steps (allowed {fidelity.OBS_GAP:g})" in f.mismatch()


# A body of the smoke run (seed 0, generation 0, individual 3: one leg, hinge / ball / hinge)
# and its trained policy's first 10 actions (its 3 slots, to 3 decimals). Within 0.5 s its
# second hinge reaches its limit (0.34 s) and its foot's floor contact comes and goes at
# the margin's edge (0.43 s): float32 MJX against float64 MuJoCo C put the torso 20.4 mm
# apart there, on the body's own model as in any template; float64 MJX 0.0001 mm.
EDGE_GENOME = G.Genome(G.Body("sphere", 0.3002682849874866), (G.Leg((-0.03715649754942951, -0.24297595303701422,
                                                                       0.1974452602857215), (
    G.Segment(0.4655086579905775, 0.08, "hinge", (2.196018586969682, 1.84311974084699, 0.08509609534056317)),
    G.Segment(0.02, 0.08, "ball"),
    G.Segment(0.4645521103985031, 0.08, "hinge", (2.52395183883715, 0.20007002630130422, 1.0329299364123754),
              (89.0, 119.0)))),))
EDGE_ACTIONS = ((-0.921, 0.907, 0.781), (-0.963, 0.79, 0.695), (-0.99, 0.601, 0.587), (-0.993, 0.181, 0.229),
                (-0.997, -0.693, -0.403), (-0.995, -0.992, -0.927), (-0.993, -1.0, -0.988), (-0.997, -1.0, -0.997),
                (-0.999, -1.0, -0.999), (-1.0, -1.0, -1.0))


def test_open_loop_agrees_through_a_joint_limit_and_a_contact_at_the_margin():
    """A correct body whose first 0.5 s cross a joint limit and a contact's margin (where
    float32 rounding decides the step a constraint starts on) agrees in the open loop: the
    batch's MJX side runs in float64, so the check compares models and physics, not
    float32's rounding against float64's."""
    from evojax_morph import config as C
    from evojax_morph.body import template
    from evojax_morph.sim.cpu import CpuEnv
    from evojax_morph.view import fidelity

    env = C.preset("smoke").env
    spec = template.fit([EDGE_GENOME], env.capacity)
    rows = iter(np.pad(np.asarray(EDGE_ACTIONS, np.float32), ((0, 0), (0, spec.slots - 3))))
    f = fidelity.open_loop(CpuEnv(EDGE_GENOME, env, spec), lambda obs: next(rows), spec)
    assert f.steps == 10 and f.agree and f.torso_mm < 0.1, f


def _failing_open_loop(walker, policy, spec, seconds=0.5):
    from evojax_morph.view import fidelity

    return fidelity.Fidelity(torso_mm=55.0, obs_gap=0.5, seconds=0.5, steps=10)


def test_render_fails_when_the_open_loop_disagrees(gl, run, tmp_path, monkeypatch, capsys):
    """An open-loop comparison that finds the two simulators apart: exit 1, the check's lines
    on stdout and one ``error:`` line on stderr naming what disagrees; --allow-mismatch exits 0
    with a warning instead."""
    monkeypatch.setattr(render.fidelity, "open_loop", _failing_open_loop)
    d = run[0]
    assert cli_render.main(_small_render_args(d, tmp_path)) == 1
    cap = capsys.readouterr()
    assert re.search(r"^replay check, open loop .*: torso 55\.00 mm apart \(allowed 20\), observations 0\.5 apart "
                     r"\(allowed 0\.01\); same body and physics: no$", cap.out, re.M), cap.out
    assert cap.err == ("error: the batch's MJX and CPU MuJoCo simulate this body differently under the same actions: "
                       "the torso 55.0 mm apart within 0.5 s (allowed 20) and observations 0.5 apart in the first 3 "
                       "steps (allowed 0.01): the replay does not show what the batch trained; pass --allow-mismatch "
                       "to accept\n"), cap.err

    assert cli_render.main(_small_render_args(d, tmp_path) + ["--allow-mismatch"]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    assert "warning: the batch's MJX and CPU MuJoCo simulate this body differently" in cap.out
    assert "(allowed by --allow-mismatch)" in cap.out


def test_returns_outside_their_interval_are_said_not_failed(gl, run, tmp_path, monkeypatch, capsys):
    """A batch return far from anything the replay gives (500): the returns' line says it is
    outside the interval and why that is not a failure; the open loop agrees, so exit 0."""
    d = run[0]
    monkeypatch.setattr(generation.GenerationRecord, "latest_eval", lambda self, ind: (200.0, 500.0))
    assert cli_render.main(_small_render_args(d, tmp_path)) == 0
    cap = capsys.readouterr()
    assert re.search(r"^replay check, returns: CPU MuJoCo -?[\d.]+, the mean of 3 episodes \(sd [\d.]+\) vs batch "
                     r"evaluation 500\.0 \(its latest, at 200 env steps, a mean of 2 episodes\): outside the 95% "
                     r"interval \[-?[\d.]+, -?[\d.]+\] of a 2-episode mean \(closed-loop returns are chaotic: said, "
                     r"not failed\)$", cap.out, re.M), cap.out
    assert "same body and physics: yes" in cap.out and cap.err == ""


def test_one_replay_check_one_rule_one_wording():
    """ReplayCheck: the open loop decides (agree); the replayed returns give a t interval for
    a mean of the batch's episodes, inside or outside, said in one line, rounded to 0.1."""
    from evojax_morph.view.fidelity import Fidelity

    ok, bad = Fidelity(0.06, 6.1e-05, 0.5, 10), Fidelity(30.0, 0.002, 0.5, 10)
    c = replay.ReplayCheck((21.43, 31.33, 26.0), 34.0021, 400.0, 2, ok)
    assert c.cpu_return == pytest.approx(26.2533, abs=1e-4) and c.agree is True and c.mismatch() == ""
    lo, hi = c.interval()  # mean +- t(0.975, 2) sd sqrt(1/2 + 1/3)
    assert (lo + hi) / 2 == pytest.approx(26.2533, abs=1e-4) and (hi - lo) / 2 == pytest.approx(
        4.302653 * np.std(c.cpu_returns, ddof=1) * (1 / 2 + 1 / 3) ** 0.5, rel=1e-5)
    assert c.consistent is True
    assert c.lines() == [
        "replay check, open loop (the policy's actions from the start pose, 0.5 s, through the batch's MJX and CPU "
        "MuJoCo): torso 0.06 mm apart (allowed 20), observations 6.1e-05 apart (allowed 0.01); same body and "
        "physics: yes",
        f"replay check, returns: CPU MuJoCo 26.3, the mean of 3 episodes (sd 5.0) vs batch evaluation 34.0 (its "
        f"latest, at 400 env steps, a mean of 2 episodes): inside the 95% interval [{lo:.1f}, {hi:.1f}] of a "
        f"2-episode mean"]
    assert c.line() == "; ".join(c.lines())
    far = replay.ReplayCheck((21.43, 31.33, 26.0), 500.0, 1000.0, 2, ok)
    assert far.agree is True and far.consistent is False and far.lines()[1].endswith(
        "(closed-loop returns are chaotic: said, not failed)") and "at 1,000 env steps" in far.lines()[1]
    wrong = replay.ReplayCheck((21.43, 31.33), 26.0, 400.0, 2, bad)
    assert wrong.agree is False and wrong.consistent is True
    assert wrong.mismatch() == ("the batch's MJX and CPU MuJoCo simulate this body differently under the same "
                                "actions: the torso 30.0 mm apart within 0.5 s (allowed 20): the replay does not "
                                "show what the batch trained")
    one = replay.ReplayCheck((21.43,), 34.0, 400.0, 2, ok)
    assert one.interval() is None and one.consistent is None
    assert one.lines()[1] == ("replay check, returns: CPU MuJoCo 21.4, the mean of 1 episode vs batch evaluation "
                              "34.0 (its latest, at 400 env steps, a mean of 2 episodes); no interval from one "
                              "episode (--episodes 10 gives one)")
    none = replay.ReplayCheck((5.0, 6.0), None)
    assert none.agree is None and none.mismatch() == "" and none.consistent is None
    assert none.lines() == ["replay check, open loop: not compared",
                            "replay check, returns: CPU MuJoCo 5.5, the mean of 2 episodes (sd 0.7); batch "
                            "evaluation: none in curves.csv"]
    assert replay.ReplayCheck((5.0, 6.0), float("nan")).consistent is None


def test_gl_backend_is_not_chosen_on_import():
    """Importing render / query / draw / report leaves MUJOCO_GL alone (issue 13): the CLIs and the
    rendering functions choose it by calling gl.setup_gl()."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "PYOPENGL_PLATFORM")}
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    code = ("import os, sys; from evojax_morph.view import draw, query, render, report; "
            "print(repr(os.environ.get('MUJOCO_GL')), 'mujoco' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split()[-2:] == ["None", "False"], p.stdout


def test_missing_gl_library_is_one_line(run, tmp_path, monkeypatch, capsys):
    """MUJOCO_GL=osmesa without libOSMesa (a library name that does not exist stands in for
    it): render and report exit 2 with the fix in one line, no traceback."""
    d = run[0]
    monkeypatch.setitem(gl.GL_LIBRARIES, "osmesa", "NoSuchGLLibraryForTests")
    monkeypatch.setitem(gl.GL_LIBRARIES, "egl", "NoSuchGLLibraryForTests")
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    fix = ("MUJOCO_GL=osmesa needs libOSMesa: apt-get install libosmesa6 "
           "(or MUJOCO_GL=egl with libegl1 and libgl1-mesa-dri: Mesa's EGL renders on a CPU too)")
    with pytest.raises(gl.RenderError) as e:
        gl.check_gl()
    assert str(e.value) == fix
    assert cli_render.main([d]) == 2
    assert capsys.readouterr().err == f"error: {fix}\n"
    from evojax_morph.cli import report

    assert report.main([d, "-o", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {fix}") and "--no-render" in err and err.count("\n") == 1
    with pytest.raises(gl.RenderError, match=r"^MUJOCO_GL=egl needs libEGL: apt-get install libegl1"):
        gl.check_gl("egl")
    monkeypatch.setenv("PYOPENGL_PLATFORM", "egl")
    monkeypatch.setitem(gl.GL_LIBRARIES, "osmesa", "OSMesa")
    with pytest.raises(gl.RenderError, match="PYOPENGL_PLATFORM"):
        gl.check_gl("osmesa")


def test_missing_gl_library_checked_before_mujoco_import(run):
    """The same through a fresh interpreter: the check runs before mujoco is imported (whose
    import is what raised PyOpenGL's traceback)."""
    env = {**os.environ, "MUJOCO_GL": "osmesa", "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("PYOPENGL_PLATFORM", None)
    code = ("import sys; from evojax_morph.cli import render as cli_render; from evojax_morph.view import gl; "
            "gl.GL_LIBRARIES['osmesa'] = 'NoSuchGLLibraryForTests'; rc = cli_render.main([sys.argv[1]]); print(rc, 'mujoco' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code, run[0]], capture_output=True, text=True, env=env, cwd=ROOT,
                       timeout=120)
    assert p.stdout.split() == ["2", "False"], (p.stdout, p.stderr)
    assert p.stderr.count("\n") == 1 and "apt-get install libosmesa6" in p.stderr and "Traceback" not in p.stderr


def test_glfw_without_a_display_is_one_line_and_makes_no_folder(run, tmp_path):
    """MUJOCO_GL=glfw with no display: glfw's warnings and MuJoCo's error become one line that
    says glfw needs a display and what renders headless (exit 2); the output folder (by
    default RUN_DIR/renders) is not made, and report writes nothing either."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")}
    env.update(MUJOCO_GL="glfw", JAX_PLATFORMS="cpu", PYTHONPATH=ROOT + os.pathsep + env.get("PYTHONPATH", ""))
    out = tmp_path / "renders"
    for argv in (["evojax_morph.render", run[0], "--out", str(out)],
                 ["evojax_morph.report", run[0], "-o", str(tmp_path / "r.html")]):
        p = subprocess.run([sys.executable, "-m", *argv], capture_output=True, text=True, env=env, cwd=ROOT,
                           timeout=300)
        assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
        assert p.stderr.startswith("error: cannot create a MuJoCo renderer with MUJOCO_GL=glfw: "), p.stderr
        assert "(glfw needs a display; headless: MUJOCO_GL=egl with libegl1 and libgl1-mesa-dri, or MUJOCO_GL=osmesa " \
               "with libosmesa6; both render on a CPU)" in p.stderr, p.stderr
    assert not out.exists() and not (tmp_path / "r.html").exists() and not os.path.exists(os.path.join(run[0], "renders"))


FALL_ENV = dataclasses.replace(ENV, healthy_z=(0.6, 2.0))  # the small body starts at 0.75 and drops below 0.6


@pytest.fixture(scope="module")
def falling_run(tmp_path_factory):
    d = str(tmp_path_factory.mktemp("falling_run"))
    run_config.write_config(d, {"env": FALL_ENV, "td3": TD3, "evolve": {}, "run": {"seed": 0}})
    generation.write_generation(d, generation.GenerationRecord(
        0, [G.ant(), small_genome()], [1.0, -3.0], [R.ROLE_ANT, R.ROLE_EVOLVED], np.array([[1.0], [-3.0]]), [100],
        [{"index": 0, "parents": [], "ops": []}, {"index": 1, "parents": [], "ops": ["init"]}],
        actors=init_actors(2)), FALL_ENV.physics)
    return d


def test_termination_reason_matches_step(falling_run):
    from evojax_morph.sim.cpu import CpuEnv

    walker = CpuEnv(small_genome(), FALL_ENV)
    walker.reset(np.random.default_rng(0))
    assert walker.termination() is None
    for _ in range(FALL_ENV.episode_length):
        terminated = walker.step(np.zeros(CAP.slots))[2]
        assert terminated == (walker.termination() is not None)
        if terminated:
            break
    assert terminated and re.fullmatch(r"torso height z = 0\.\d+ m outside env\.healthy_z \[0\.6, 2\]",
                                       walker.termination()), walker.termination()


def test_fallen_body_video_goes_on_and_says_why(gl, falling_run, tmp_path, monkeypatch, capsys):
    """The episode ends within a few steps: the video still lasts --min-seconds (0.5 s = 10
    frames at one frame per 0.05 s step), the frames past the end have a red border, and
    the command says when and why the episode ended."""
    out = tmp_path / "out"
    # the open loop stubbed: FALL_ENV's health range would be one more program to compile
    monkeypatch.setattr(render.fidelity, "open_loop", lambda walker, policy, spec: None)
    rc = cli_render.main([falling_run, "--individual", "1", "--out", str(out), "--frames", "50", "--every", "1",
                      "--size", "32x24", "--episodes", "1", "--min-seconds", "0.5"])
    assert rc == 0
    stdout = capsys.readouterr().out
    assert "(10 frames)" in stdout, stdout
    m = re.search(r"^the episode ended at t = ([\d.]+) s \(step (\d+)\): torso height z = 0\.\d+ m outside "
                  r"env\.healthy_z \[0\.6, 2\]; the video goes on (\d+) frames \(([\d.]+) s\) past the end, "
                  r"red border$", stdout, re.M)
    assert m, stdout
    t, steps, after = float(m.group(1)), int(m.group(2)), int(m.group(3))
    assert 0 < steps < 10 and t == pytest.approx(steps * FALL_ENV.dt) and after == 10 - steps
    assert float(m.group(4)) == pytest.approx(after * FALL_ENV.dt, abs=0.05)
    import imageio.v3 as iio

    frames = iio.imread(out / "gen_000_ind_01.gif", index=None)[..., :3].astype(int)
    assert frames.shape[:3] == (10, 24, 32)
    red = np.array([220, 30, 30])
    assert np.abs(frames[-1, 0, 0] - red).max() < 40 and np.abs(frames[-1, 12, 0] - red).max() < 40
    assert np.abs(frames[0, 0, 0] - red).max() > 60  # frames of the episode itself are unmarked


# ---------------------------------------------------------------------------------------
# td3.obs_norm: the statistics saved beside the actor, and the replay through them


NORM_TD3 = dataclasses.replace(TD3, obs_norm=True)


def _norm_agent(n: int, spec=None):
    """A population's agent as train_cohort holds it (AgentState's two fields it saves): n
    actors and observation statistics far from the identity (mean ~ 0.5, std 0.2-0.5)."""
    from types import SimpleNamespace

    from evojax_morph.td3 import obsnorm

    size = tasks.get(ENV.task).observation_size(ENV, spec)
    rng = np.random.default_rng(1)
    stats = jax.vmap(lambda _: obsnorm.init(size))(jnp.arange(n))
    stats = stats.replace(mean=jnp.asarray(rng.normal(0.5, 0.3, (n, size)), jnp.float32),
                          std=jnp.asarray(rng.uniform(0.2, 0.5, (n, size)), jnp.float32))
    return SimpleNamespace(actor_params=init_actors(n, spec), obs_stats=stats)


@pytest.fixture(scope="module")
def norm_run(tmp_path_factory):
    """A run trained with td3.obs_norm, its actors.npz written from the agent as the loop writes it."""
    from evojax_morph.loop.evolution import acting_arrays

    d = str(tmp_path_factory.mktemp("norm_run"))
    run_config.write_config(d, {"env": ENV, "td3": NORM_TD3, "evolve": {}, "run": {"seed": 0}})
    agent = _norm_agent(2)
    generation.write_generation(d, generation.GenerationRecord(
        0, [G.ant(), small_genome()], [1.0, -3.0], [R.ROLE_ANT, R.ROLE_EVOLVED], np.array([[1.0], [-3.0]]), [100],
        [{"index": 0, "parents": [], "ops": []}, {"index": 1, "parents": [], "ops": ["init"]}],
        actors=acting_arrays(agent, 2)), ENV.physics)
    return d, agent


def test_the_loop_saves_the_observation_statistics_beside_the_actors(norm_run, run):
    from evojax_morph.loop.evolution import acting_arrays

    d, agent = norm_run
    for ind in (0, 1):
        mean, std = generation.load_obs_stats(d, 0, ind)
        np.testing.assert_array_equal(mean, np.asarray(agent.obs_stats.mean)[ind])
        np.testing.assert_array_equal(std, np.asarray(agent.obs_stats.std)[ind])
        p = generation.load_actor(d, 0, ind, replay.SavedActor(NORM_TD3, ENV).template())  # the stats are no param
        jax.tree.map(lambda a, b: np.testing.assert_array_equal(a, np.asarray(b)[ind]), p, agent.actor_params)
    assert generation.load_obs_stats(run[0], 0, 0) is None  # obs_norm off, or a run from before: none
    no_norm = acting_arrays(type(agent)(actor_params=agent.actor_params, obs_stats=None), 2)
    assert not set(generation.OBS_STATS) & set(no_norm)


def _episodes(genome, policy, seed: int, n: int) -> list[float]:
    from evojax_morph.sim.cpu import CpuEnv

    walker, rng = CpuEnv(genome, ENV), np.random.default_rng(seed)
    return [walker.episode(policy, rng) for _ in range(n)]


def test_render_replays_an_obs_norm_actor_through_its_statistics(gl, norm_run, tmp_path, monkeypatch, capsys):
    """The saved policy acts as the learner does (``Learner.act``: the actor on (obs - mean) /
    std), not on raw observations, and render's replayed returns are that policy's, episode
    for episode; fed raw observations (the statistics ignored) they are other returns."""
    from evojax_morph.body.template import action_mask
    from evojax_morph.td3 import obsnorm

    d, agent = norm_run
    genome, nets = G.ant(), make_networks(NORM_TD3, CAP.slots)
    params = jax.tree.map(lambda x: x[0], agent.actor_params)
    norm = obsnorm.MeanStd(mean=agent.obs_stats.mean[0], std=agent.obs_stats.std[0])
    mask = jnp.asarray(action_mask(genome, CAP), jnp.float32)

    # Learner.act for one body, and the same actor fed raw observations; jitted as the saved
    # policy is, so that the two replays below take the same float32 actions step for step
    act = jax.jit(lambda o: nets.actor.apply(params, obsnorm.normalize(norm, o), mask))
    raw = jax.jit(lambda o: nets.actor.apply(params, o, mask))
    learner_act = lambda obs: np.asarray(act(jnp.asarray(obs, jnp.float32)))  # noqa: E731
    raw_act = lambda obs: np.asarray(raw(jnp.asarray(obs, jnp.float32)))  # noqa: E731

    saved = replay.SavedActor(NORM_TD3, ENV).policy(params, action_mask(genome, CAP), generation.load_obs_stats(d, 0, 0))
    obs = np.random.default_rng(2).normal(size=(5, tasks.get(ENV.task).observation_size(ENV, None)))
    for o in obs:
        np.testing.assert_allclose(saved(o), learner_act(o), atol=1e-6)
        assert np.abs(saved(o) - raw_act(o)).max() > 0.05

    monkeypatch.setattr(render.fidelity, "open_loop", lambda walker, policy, spec: None)  # no MJX compile
    res = render.render_individual(d, 0, 0, str(tmp_path), render.Video(frames=2, size=(32, 24), episodes=3, seed=4))
    want = _episodes(genome, learner_act, 4, 3)
    np.testing.assert_allclose(res.cpu_returns, want, rtol=1e-6)
    ignored = _episodes(genome, raw_act, 4, 3)
    assert np.abs(np.subtract(res.cpu_returns, ignored)).max() > 1.0, (res.cpu_returns, ignored)

    # a run from before the statistics were saved still renders, on raw observations, and says so
    old = str(tmp_path / "old")
    run_config.write_config(old, {"env": ENV, "td3": NORM_TD3, "evolve": {}, "run": {"seed": 0}})
    generation.write_generation(old, generation.GenerationRecord(
        0, [genome], [1.0], [R.ROLE_ANT], np.array([[1.0]]), [100], [{"index": 0, "parents": [], "ops": []}],
        actors=jax.tree.map(lambda x: x[:1], agent.actor_params)), ENV.physics)
    said = []
    res = render.render_individual(old, 0, 0, str(tmp_path), render.Video(frames=2, size=(32, 24), episodes=3, seed=4),
                                   progress=said.append)
    np.testing.assert_allclose(res.cpu_returns, ignored, rtol=1e-6)
    assert any(m.startswith("note: td3.obs_norm is on but ") and "holds no observation statistics" in m
               for m in said), said
