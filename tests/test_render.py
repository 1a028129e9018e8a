"""Run directory round trip, plots and the render CLI on a tiny fake (untrained) run."""

from __future__ import annotations

import ctypes.util
import os
import re
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evojax_morph import genome as G
from evojax_morph import mjcf, plots, render
from evojax_morph import rundir as R
from evojax_morph.env import EnvConfig
from evojax_morph.td3 import TD3Config
from evojax_morph.td3.networks import make_networks

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CAP = G.Capacity(max_legs=4, max_segments=2)
ENV = EnvConfig(capacity=CAP, episode_length=40)
TD3 = TD3Config(hidden=(16, 16), eval_episodes=2, episode_length=40, buffer_size=1000, warmup_steps=0)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def small_genome() -> G.Genome:
    hinge = G.Segment(length=0.2, radius=0.05, joint="hinge", axis=(0.0, 0.0, 1.0), range=(-30.0, 30.0))
    ball = G.Segment(length=0.15, radius=0.04, joint="ball", range=(0.0, 45.0))
    return G.Genome(
        body=G.Body(shape="capsule", radius=0.1, length=0.3),
        legs=(G.Leg(attach=(0.1, 0.12, 0.0), segments=(hinge, ball)), G.Leg(attach=(0.1, -0.12, 0.0), segments=(hinge,))),
    )


def init_actors(n: int):
    """n randomly initialised actors stacked on a leading axis (td3's actor init)."""
    slots = CAP.slots
    nets = make_networks(TD3, slots)
    obs = jnp.zeros((1, render.obs_size(ENV)))
    keys = jax.random.split(jax.random.key(0), n)
    return jax.vmap(lambda k: nets.actor.init(k, obs, jnp.ones((slots,))))(keys)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = str(tmp_path_factory.mktemp("run"))
    R.write_config(d, {"env": ENV, "td3": TD3, "evolve": {}, "run": {"seed": 0}})
    genomes = [G.ant(), small_genome()]
    curves = np.array([[0.0, 5.0, 12.5], [1.0, np.nan, -3.0]])
    lineage = [{"index": 0, "parents": [], "ops": []}, {"index": 1, "parents": [0, 1], "ops": ["breed"]}]
    actors = init_actors(2)
    for gen in (0, 1):
        R.write_generation(d, gen, genomes, [12.5 + gen, -3.0], curves, [0, 100, 200], lineage, actors,
                           roles=[R.ROLE_ANT, R.ROLE_EVOLVED], physics=ENV.physics if gen == 0 else None)
        R.write_metrics(d, gen, -3.0, -3.0, 12.5 + gen, 1.5, 400 * (gen + 1))
    return d, genomes, curves, actors


def test_round_trip(run):
    d, genomes, curves, actors = run
    assert R.generations(d) == [0, 1] and R.last_generation(d) == 1
    g = R.load_generation(d, 0)
    assert g.genomes == genomes and g.roles == [R.ROLE_ANT, R.ROLE_EVOLVED]
    np.testing.assert_array_equal(g.fitness, [12.5, -3.0])
    np.testing.assert_array_equal(g.curves, curves)
    np.testing.assert_array_equal(g.env_steps, [[0, 100, 200]] * 2)
    assert g.lineage[1] == {"index": 1, "parents": [0, 1], "ops": ["breed"]}
    assert g.best() == 0 and g.best(R.ROLE_EVOLVED) == 1
    assert g.latest_eval(1) == (200.0, -3.0)
    assert R.env_config(R.read_config(d)) == ENV and R.td3_config(R.read_config(d)) == TD3
    template = render.actor_template(TD3, ENV)
    for ind in (0, 1):
        p = R.load_actor(d, 0, ind, template)
        assert jax.tree.structure(p) == jax.tree.structure(template)
        jax.tree.map(lambda a, b: np.testing.assert_array_equal(a, np.asarray(b)[ind]), p, actors)
    with np.load(os.path.join(d, "gen_000", "actors.npz"), allow_pickle=False) as z:
        assert "ind_01/params/mlp/hidden_0/kernel" in z.files
    for gen in (0, 1):  # gen 1 took its physics from config.json
        xml = open(os.path.join(d, f"gen_{gen:03d}", "ind_01.xml")).read()
        assert xml == mjcf.to_mjcf(genomes[1], ENV.physics)
    assert [r["generation"] for r in R.read_metrics(d)] == [0, 1]
    assert not [f for f in os.listdir(os.path.join(d, "gen_000")) if ".tmp" in f]


def test_damaged_files(run, tmp_path):
    d = run[0]
    with pytest.raises(R.RunDirError, match="not a run directory"):
        R.read_config(tmp_path)
    with pytest.raises(R.RunDirError, match="no such generation"):
        R.load_generation(d, 5)
    bad = tmp_path / "bad"
    os.makedirs(bad / "gen_000")
    (bad / "config.json").write_text(open(os.path.join(d, "config.json")).read())
    for name in os.listdir(os.path.join(d, "gen_000")):
        (bad / "gen_000" / name).write_bytes(open(os.path.join(d, "gen_000", name), "rb").read())
    (bad / "gen_000" / "actors.npz").write_bytes(b"not a zip")
    with pytest.raises(R.RunDirError, match=r"actors\.npz: cannot read") as e:
        R.load_actor(bad, 0, 0, render.actor_template(TD3, ENV))
    assert "\n" not in str(e.value)
    (bad / "gen_000" / "curves.csv").write_text("individual,eval_index,env_steps,eval_return\n0,0,zero,1\n")
    with pytest.raises(R.RunDirError, match=r"curves\.csv: row 2: not a number"):
        R.load_generation(bad, 0)
    (bad / "gen_000" / "fitness.csv").write_text("who,what\n")
    with pytest.raises(R.RunDirError, match=r"fitness\.csv: header"):
        R.load_generation(bad, 0)
    with pytest.raises(R.RunDirError, match="different|another network|shape"):
        R.load_actor(d, 0, 0, render.actor_template(TD3.replace(hidden=(8,)), ENV))


def test_plots(run):
    d = run[0]
    for path in (plots.fitness_curves(d, 1), plots.best_vs_ant(d)):
        assert os.path.isfile(path)
        with open(path, "rb") as f:
            assert f.read(8) == PNG_MAGIC
    assert os.path.isfile(os.path.join(d, "gen_001", "fitness_curves.png"))
    assert os.path.isfile(os.path.join(d, "best_vs_ant.png"))


def _cli(*args):
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "osmesa" if ctypes.util.find_library("OSMesa") else "egl")
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env["JAX_PLATFORMS"] = "cpu"
    return subprocess.run([sys.executable, "-m", "evojax_morph.render", *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120)


def test_render_cli(run, tmp_path):
    d = run[0]
    out = tmp_path / "out"
    p = _cli(d, "--individual", "1", "--out", str(out), "--frames", "4", "--seed", "3")
    assert p.returncode == 0, p.stderr
    still, gif = out / "gen_001_ind_01.png", out / "gen_001_ind_01.gif"
    assert still.read_bytes()[:8] == PNG_MAGIC
    import imageio.v3 as iio

    frames = iio.imread(gif, index=None)
    assert frames.shape[0] == 4 and frames.shape[1:3] == (240, 320)
    assert frames.std() > 0  # not a blank image
    m = re.search(r"replayed return (-?[\d.]+) vs batch eval return (-?[\d.]+) .* agree: (yes|no)$", p.stdout, re.M)
    assert m, p.stdout
    assert float(m.group(2)) == -3.0
    r_cpu = float(m.group(1))
    assert m.group(3) == ("yes" if abs(r_cpu + 3.0) <= 10 else "no")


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
        assert render.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and msg in err and err.count("\n") == 1, err
    p = _cli(str(tmp_path / "nope"))  # and through the real command line
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "no such directory" in p.stderr
