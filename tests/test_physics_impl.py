"""env.physics.impl: "auto" picks MJX's Warp impl on a GPU where warp-lang imports, else the
JAX impl; a run records the impl it used in config.json and a resume keeps it; "warp" where
warp-lang is absent is one line (exit 2). The machine is stood in for (mjx_warp._backend,
mjx_warp.available) and training is stubbed, so nothing here needs warp-lang or compiles MJX."""

import json
import os

import pytest

from evojax_morph.body import mjx_warp
from evojax_morph.errors import ConfigError

from test_train import _stub_training


def _machine(monkeypatch, backend: str, warp: bool):
    monkeypatch.setattr(mjx_warp, "_backend", lambda: backend)
    monkeypatch.setattr(mjx_warp, "available", lambda: warp)


@pytest.mark.parametrize("backend, warp, auto", [("cpu", False, "jax"), ("cpu", True, "jax"), ("gpu", False, "jax"),
                                                 ("gpu", True, "warp")])
def test_auto_is_warp_only_on_a_gpu_where_warp_imports(monkeypatch, backend, warp, auto):
    _machine(monkeypatch, backend, warp)
    assert mjx_warp.resolve("auto", "RK4") == auto
    assert mjx_warp.resolve("auto", "Euler") == "jax"  # Warp is not faithful under Euler at 4/8
    assert mjx_warp.resolve("jax", "RK4") == "jax"
    if warp:
        assert mjx_warp.resolve("warp", "Euler") == "warp"  # asked for by name: as asked
    else:
        with pytest.raises(ConfigError) as e:
            mjx_warp.resolve("warp", "RK4")
        assert str(e.value).startswith("env.physics.impl: warp needs warp-lang") and "\n" not in str(e.value)
        assert "pip install 'evojax-morph[warp]'" in str(e.value)


def _impl(run_dir: str) -> str:
    with open(os.path.join(run_dir, "config.json")) as f:
        return json.load(f)["env"]["physics"]["impl"]


def _stepped_with(monkeypatch) -> list:
    """The impl of every env the run builds, in order."""
    from evojax_morph.loop import evolution

    seen, make = [], evolution.make_env

    def spy(cfg, spec):
        env = make(cfg, spec)
        seen.append(env.cfg.physics.impl)
        return env

    monkeypatch.setattr(evolution, "make_env", spy)
    return seen


def test_a_run_records_the_impl_auto_chose_and_a_resume_keeps_it(tmp_path, monkeypatch, capsys):
    from evojax_morph.cli import train as cli

    _stub_training(monkeypatch, [])
    seen = _stepped_with(monkeypatch)
    cpu, gpu = str(tmp_path / "cpu"), str(tmp_path / "gpu")
    _machine(monkeypatch, "cpu", True)
    rk4 = ["--env.physics.impl", "auto", "--env.physics.integrator", "RK4"]  # auto picks warp under RK4 only
    assert cli.main(["--run-dir", cpu, "--run.generations", "1", *rk4]) == 0
    assert _impl(cpu) == "jax" and seen == ["jax"]
    _machine(monkeypatch, "gpu", True)  # where auto would now pick warp: the resume keeps jax
    assert cli.main(["--resume", cpu, "--run.generations", "2"]) == 0
    assert _impl(cpu) == "jax" and seen == ["jax", "jax"]
    assert cli.main(["--run-dir", gpu, "--run.generations", "1", *rk4]) == 0
    assert _impl(gpu) == "warp" and seen[2:] == ["warp"]
    capsys.readouterr()
    _machine(monkeypatch, "gpu", False)  # the Warp run resumed where warp-lang is absent: one line
    before = open(os.path.join(gpu, "checkpoint.json")).read()
    assert cli.main(["--resume", gpu, "--run.generations", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: env.physics.impl: warp needs warp-lang") and err.count("\n") == 1, err
    assert open(os.path.join(gpu, "checkpoint.json")).read() == before and _impl(gpu) == "warp"


def test_warp_asked_where_it_is_absent_is_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys):
    from evojax_morph.cli import train as cli

    _machine(monkeypatch, "cpu", False)
    d = str(tmp_path / "run")
    assert cli.main(["--run-dir", d, "--env.physics.impl", "warp"]) == 2
    err = capsys.readouterr().err
    assert err == ("error: env.physics.impl: warp needs warp-lang (NVIDIA Warp), which mujoco.mjx cannot import "
                   "here (pip install 'evojax-morph[warp]', or env.physics.impl jax)\n"), err
    assert not os.path.exists(d)
