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
    """--cost: the bare sides priced, the plain Ant the ratios' 1, the full template dearer than
    the fitted one; one program is the fitted template, two programs cost no more."""
    rows = {}
    for template in ("full", "fit"):
        out = tmp_path / f"{template}.json"
        p = script("physics.py", "--cost", "--lowered", "--pop", "3", "--programs", "1", "2",
                   "--template", template, "--json", str(out))
        assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
        d = json.loads(out.read_text())
        rows |= {(template, r["population"], r.get("programs")): r
                 for r in d["plain_rows"] + d["program_rows"]}
        ratios = {(q.get("programs"), *(k for k in q if k.endswith("_over_ant"))) for q in
                  d["plain_ratios"] + d["program_ratios"]}
        assert ratios == {(k, f"{c}_over_ant") for k in (None, 1, 2) for c in ("flops", "bytes")}, ratios
    assert list(rows)[:4] == [("full", "mixed-padded", None), ("full", "plain-ant", None),
                              ("full", "mixed-programs", 1), ("full", "mixed-programs", 2)], list(rows)
    ant, full = rows["fit", "plain-ant", None], rows["full", "mixed-padded", None]
    fit = rows["fit", "mixed-padded", None]
    assert ant == {**rows["full", "plain-ant", None], "template": ant["template"]} and ant["nv"] == 14
    assert full["nv"] == 102 and full["flops"] > fit["flops"] > ant["flops"]
    one, two = rows["fit", "mixed-programs", 1], rows["fit", "mixed-programs", 2]
    assert one["flops"] == fit["flops"] >= two["flops"] > ant["flops"] and one["P"] == 4  # 3 and the Ant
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
