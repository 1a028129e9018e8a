"""The options of the physics benchmark that its --size tiny run does not take: physics.py --cost
and --programs (each at a size of seconds on CPU)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCHMARKS = os.path.join(ROOT, "benchmarks")


def script(name: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": ROOT}
    return subprocess.run([sys.executable, os.path.join(BENCHMARKS, name), *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)


def test_physics_cost_prices_the_templates_and_programs(tmp_path):
    """--cost: the plain Ant first (the ratios' 1), the full template the dearest, the fitted one
    smaller; one program is the fitted template, two programs cost no more."""
    out = tmp_path / "cost.json"
    p = script("physics.py", "--cost", "--lowered", "--pop", "3", "--programs", "1", "2", "--json", str(out))
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    rows = {r["model"].split()[0] if "programs" not in r["model"] else r["model"]: r
            for r in json.loads(out.read_text())["cost_rows"]}
    assert list(rows) == ["plain", "full", "kinds", "fit", "1 programs", "2 programs"], list(rows)
    assert rows["plain"]["nv"] == 14 and rows["plain"]["flops_over_ant"] == 1.0
    assert rows["full"]["nv"] == 102 and rows["full"]["flops"] > rows["kinds"]["flops"] >= rows["fit"]["flops"]
    assert rows["1 programs"]["flops"] == rows["fit"]["flops"] >= rows["2 programs"]["flops"] > rows["plain"]["flops"]
    assert script("physics.py", "--lowered").returncode == 2  # --lowered goes with --cost


def test_physics_programs_time_the_groups_one_after_another(monkeypatch, tmp_path):
    """--plain-only --programs 1 2: a row per K, its groups the bodies partitioned as run.programs
    does, each in its own fitted template; walls and non-finite envs summed over the groups, and
    a ratio over the plain Ant. MJX's step is a stand-in (a padded step compiles for minutes on
    CPU) that makes every env of a template of nv >= 30 non-finite, the Ant's none."""
    monkeypatch.syspath_prepend(BENCHMARKS)
    import jax.numpy as jnp
    import physics
    from common import mixed_genomes
    from evojax_morph import EnvConfig
    from evojax_morph.body import template as T

    monkeypatch.setattr(physics.mjx, "forward", lambda m, d: d)
    monkeypatch.setattr(physics.mjx, "step", lambda m, d: d.replace(qvel=d.qvel + (jnp.nan if m.nv >= 30 else 1.0)))
    out = tmp_path / "programs.json"
    assert physics.main(["--plain-only", "--only", "ant", "--programs", "1", "2", "--pop", "4", "--envs", "2",
                         "--steps", "2", "--repeats", "1", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert [r["population"] for r in d["plain_rows"]] == ["plain-ant"]  # the existing rows, as before
    one, two = d["program_rows"]
    assert (one["programs"], two["programs"]) == (1, 2) and one["groups"] == [[0, 1, 2, 3]]
    assert sorted(i for g in two["groups"] for i in g) == [0, 1, 2, 3]
    assert two["groups"] == T.partition(mixed_genomes(4, 0), 2, EnvConfig().capacity)
    for r in (one, two):
        assert len(r["group_nv"]) == len(r["walls_s"]) == r["programs"] and r["wall_s"] == sum(r["walls_s"]) > 0
        assert r["physics_steps_per_s"] == 4 * 2 * 5 * 2 / r["wall_s"] and r["compile_s"] > 0
        assert r["nonfinite_envs_at_end"] == 2 * sum(len(g) for g, nv in zip(r["groups"], r["group_nv"]) if nv >= 30)
    assert 0 < two["nonfinite_envs_at_end"] < 8 == one["nonfinite_envs_at_end"], two  # counted over both groups
    assert [q["programs"] for q in d["program_ratios"]] == [1, 2] and all(q["ratio"] > 0 for q in d["program_ratios"])
    assert script("physics.py", "--programs", "2").returncode == 2  # --programs goes with --cost or the bare rows
