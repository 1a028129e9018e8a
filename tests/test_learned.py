"""Generation 0's verdict (``view/learned.py``): read off a synthetic curves.csv, said by the report.

The run directory is written without training: the smoke preset's config, six bodies and the Ant
with made-up actors, then a curves.csv written by hand, whose training returns (eval_return)
differ from its fitness returns (fitness_return), so that a verdict read off the wrong column fails.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from evojax_morph import config as C
from evojax_morph import fields
from evojax_morph.body import genome as G
from evojax_morph.cli import report as cli_report
from evojax_morph.store import generation, run_config
from evojax_morph.store import rundir as R
from evojax_morph.view import learned

M, LAST = learned.LEARN_MARGIN, learned.LAST
STEPS = [0, 100, 200, 300, 400]
# fitness returns per evaluation; each body's training return is its fitness + 1000 + 50 x k (it
# rises for every body, as standing up pays under walk-ant-v4): only the fitness decides
FITNESS = {
    0: [-5.0, -4.0, -6.0, -5.0, -5.0],  # flat: stays where it started
    1: [-20.0, 10.0, 40.0, 60.0, 80.0],  # rising: its last 3 mean 60 beats -20 by 80
    2: [0.0, 60.0, M - 1, M - 1, M - 1],  # rose, then fell back: its last 3 mean is under the margin
    3: [0.0, 0.0, M, M, M],  # exactly the margin: learned (>=)
    4: [0.0, 100.0],  # too few evaluations: the last 3 would hold t = 0
    5: [-60.0, -20.0, 5.0, 10.0, 10.0],  # thrashed at t = 0, then only stood: +68 on its t = 0, under the margin
    6: [-1.0, 500.0, 2000.0, 3100.0, 2900.0],  # the Ant: best 3100, last 3 mean 2666.7
}
N = len(FITNESS)


def _run(d, fitness=FITNESS) -> str:
    cfg = C.preset("smoke")
    run_config.write_config(d, fields.to_dict(cfg))
    genomes = [G.examples()[i % 4] for i in range(N - 1)] + [G.ant()]
    roles = [R.ROLE_EVOLVED] * (N - 1) + [R.ROLE_ANT]
    lineage = [{"index": i, "parents": [], "ops": ["init"]} for i in range(N - 1)] + [
        {"index": N - 1, "parents": [], "ops": ["baseline:ant"]}]
    curves = np.full((N, len(STEPS)), np.nan)
    for i, f in fitness.items():
        curves[i, :len(f)] = f
    steps = np.where(np.isfinite(curves), np.array(STEPS, float), np.nan)
    record = generation.GenerationRecord(0, genomes, np.nanmax(curves, axis=1), roles, curves, steps, lineage,
                                         actors={"w": np.zeros((N, 1), np.float32)})
    generation.write_generation(d, record, cfg.env.physics)
    lines = ["individual,eval_index,env_steps,eval_return,fitness_return"]
    for i, f in fitness.items():  # by hand, training returns rising above the fitness
        lines += [f"{i},{k},{STEPS[k]},{v + 1000 + 50 * k},{v}" for k, v in enumerate(f)]
    with open(os.path.join(R.gen_dir(d, 0), R.CURVES), "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    return str(d)


@pytest.fixture()
def run_dir(tmp_path):
    return _run(tmp_path)


def test_a_flat_body_fails_a_rising_one_passes(run_dir):
    rows = learned.verdict(generation.load_generation(run_dir, 0))
    by = {b.individual: b for b in rows}
    assert [b.individual for b in rows] == list(range(N))
    assert by[0].t0 == -5.0 and by[0].last == pytest.approx(-16 / 3) and not by[0].learned
    assert by[1].t0 == -20.0 and by[1].last == pytest.approx(60.0) and by[1].learned
    assert by[2].best == 60.0 and not by[2].learned  # its best beat the margin; its last 3 do not
    assert by[3].gain == pytest.approx(M) and by[3].learned
    assert by[4].evals == 2 and by[4].gain == pytest.approx(50.0 - 0.0) and not by[4].learned
    assert by[5].gain == pytest.approx(68.3, abs=0.1) and by[5].last < learned.STANDING + M and not by[5].learned
    assert by[6].best == 3100.0 and by[6].learned
    said = learned.summary_lines(rows)
    assert said[0].startswith(f"2 of 6 evolved bodies learned (the mean fitness of their last {LAST} evaluations")
    assert said[1].startswith("the Ant reached 3000: best evaluation 3100.0, last 3 mean 2666.7, t = 0 -1.0")


def test_the_ant_below_its_target_is_said(tmp_path):
    below = {**FITNESS, N - 1: [-1.0, 500.0, 2000.0, 2999.0, 2900.0]}
    rows = learned.verdict(generation.load_generation(_run(tmp_path, below), 0))
    assert learned.summary_lines(rows)[1].startswith("the Ant did not reach 3000: best evaluation 2999.0")


def test_the_report_prints_the_verdict_and_the_page_holds_it(run_dir, tmp_path, capsys):
    out = tmp_path / "r.html"
    assert cli_report.main([run_dir, "-o", str(out), "--no-render"]) == 0
    text = capsys.readouterr().out
    assert "generation 0, did it learn (fitness returns):" in text
    assert "2 of 6 evolved bodies learned" in text and "the Ant reached 3000" in text
    assert text.index("did it learn") < text.index("wrote ")  # before the page's slower parts
    page = out.read_text()
    assert 'id="learned"' in page and 'id="learned-table"' in page and "2 of 6 evolved bodies learned" in page
