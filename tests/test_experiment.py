"""``python -m evojax_morph experiment``: the paper's experiment's Results block and plot from its
run directories (``evojax_morph/view/experiment.py``), checked against what load_generation and
metrics.csv give on their own; bad input is one line and exit 2."""

import os

from evojax_morph.cli.main import main
from evojax_morph.view import experiment as X


def _best_of(run_dir, gen):
    """(fitness, index) of the fittest evolved body and the Ant's fitness, read back on their own."""
    import evojax_morph as em

    r = em.load_generation(run_dir, gen)
    b = r.best(role="evolved")
    return float(r.fitness[b]), b, float(r.fitness[r.roles.index("baseline:ant")])


def test_the_experiment_block_from_two_real_runs(smoke_run, tmp_path, capsys):
    """Two real smoke runs (2 generations; generation 0 only): a row each whose best body,
    Ant, ratio and wall are what load_generation and metrics.csv give, the plot, and the render
    command of each best body; a run with no complete generation, or no run at all, is one
    line and exit 2."""
    import csv

    import evojax_morph as em

    full, first = smoke_run.run_dir, smoke_run.gen0
    out = str(tmp_path / "out")
    rc = main(["experiment", full, first, "--label", "two gens", "--label", "gen 0", "--out", out])
    printed = capsys.readouterr().out
    assert rc == 0
    md = open(os.path.join(out, "experiment.md"), encoding="utf-8").read()
    assert md.startswith(X.BEGIN) and md.endswith(X.END)
    assert os.path.getsize(os.path.join(out, "experiment.png")) > 1000
    rows = [line for line in md.splitlines() if line.startswith("| two gens") or line.startswith("| gen 0")]
    assert len(rows) == 2, md
    for row, run_dir in zip(rows, (full, first)):
        gens = em.generations(run_dir)
        g = max(gens, key=lambda k: (_best_of(run_dir, k)[0], -k))
        best, b, ant = _best_of(run_dir, g)
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[1] == f"{len(gens)} of 2", cells
        assert cells[2] == f"**{X.num(best)}** (gen {g}, ind {b})", cells
        assert cells[3] == X.num(ant), cells
        ratio = f"{best / ant:.2f}x" if ant > 0 else "n/a (Ant <= 0)"
        assert cells[4] == f"**{ratio}**", cells
        with open(os.path.join(run_dir, "metrics.csv"), newline="") as f:
            wall = sum(float(r["wall_s"]) for r in csv.DictReader(f) if int(r["generation"]) in gens)
        assert cells[7] == f"{wall / 60:.1f} min" and cells[8] == "not recorded by the run", cells
        assert (f"python -m evojax_morph render {run_dir} --generation {g} --individual {b} --out " in printed
                and f"`python -m evojax_morph render {run_dir} --generation {g} --individual {b}" in md)
    assert [c.strip() for c in rows[1].strip("|").split("|")][6] == "n/a: only generation 0 is done"
    assert "Macro mutation: not compared" in md  # both runs are the smoke preset's: micro + macro
    assert "two gens: task `walk`, `run.fitness max` of episodes scored by its training reward;" in md, md

    broken = smoke_run.copy("gen0", tmp_path / "broken")
    os.remove(os.path.join(broken, "gen_000", "fitness.csv"))  # an interrupted write: nothing complete
    missing = str(tmp_path / "missing")
    for bad, says in ((broken, "no complete generation"), (str(tmp_path), "no config.json"),
                      (missing, "no such directory")):
        assert main(["experiment", full, bad, "--label", "x", "--label", "y", "--out", out]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith(f"error: {bad}: ") and says in err, err
    damaged = smoke_run.copy("gen0", tmp_path / "damaged")
    with open(os.path.join(damaged, "gen_000", "fitness.csv"), "w") as f:
        f.write("individual,fitness\n0,not a number\n")
    assert main(["experiment", damaged, "--label", "x", "--out", out]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {damaged}") and "fitness.csv" in err, err


def test_labels_not_one_per_run_dir_is_one_line_before_any_run_is_read(tmp_path, capsys):
    missing = str(tmp_path / "missing")  # not read: the labels are checked first
    for args in (["--label", "a", "--label", "b"], ["--label", "a", "--device", "H100", "--device", "H200"], []):
        assert main(["experiment", missing, *args]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("error: ") and "Traceback" not in err, err
        assert ("--label" in err) and missing not in err, err


def _arm(kind, best, ant, seed=0):
    evolve = {"p_macro": 0.0 if kind == "micro" else 1.0, "seed_genomes": ["ant"] if kind == "seeded" else []}
    env = {"task": "walk-ant-v4", "fitness": {"forward_weight": 1.0, "healthy_reward": 0.0, "ctrl_cost_weight": None}}
    G = X.Generation
    gens = (G(0, 0, best / 2, best / 4, ant), G(1, 3, best, best / 2, ant))
    config = {"run": {"generations": 9, "seed": seed, "fitness": "max"}, "evolve": evolve, "env": env}
    return X.Arm(kind, "/runs/" + kind, config, gens, None, "H100")


def test_the_macro_line_compares_the_two_arms_and_counts_their_seeds():
    micro, macro = _arm("micro", 1100, 3000), _arm("macro", 2100, 3000)
    line = X.macro_line([micro, macro, _arm("seeded", 5000, 3000)])
    assert line.startswith("Macro mutation helps here: best/Ant 0.70 with micro + macro against 0.37 with micro only")
    assert "on 1 seed of micro + macro and 1 seed of micro only" in line, line
    worse = X.macro_line([_arm("micro", 2500, 3000), macro, _arm("macro", 2100, 3000, seed=1)])
    assert worse.startswith("Macro mutation does not help here") and "2 seeds of micro + macro" in worse, worse
    assert "not compared" in X.macro_line([macro])
    assert "not compared" in X.macro_line([micro, _arm("macro", 2100, 0)])
    assert X.fitness_line([macro]) == (
        "The same fitness for both: each run's evolved bodies and its Ant train in one batch and are ranked by one "
        "rule (macro: task `walk-ant-v4`, `run.fitness max` of episodes scored by forward_weight 1, "
        "healthy_reward 0).\n")
    row = X.experiment_rows([macro])[-1]
    assert "| **0.70x** | 1.00 of it | yes: 2,100 in gen 1 against 1,050 in gen 0" in row and row.endswith(
        "| not recorded by the run | H100 |"), row


def test_a_rendered_best_body_is_linked_and_one_not_yet_rendered_is_its_command(tmp_path):
    """The render command's --out and the still and GIF the block links are the same files
    (render writes OUT/gen_GGG_ind_II.png and .gif)."""
    micro, macro = _arm("micro", 1100, 3000), _arm("macro", 2100, 3000)
    out = str(tmp_path)
    for ext in ("png", "gif"):
        (tmp_path / "micro").mkdir(exist_ok=True)
        (tmp_path / "micro" / f"gen_001_ind_03.{ext}").write_bytes(b"")
    block = X.experiment_block([micro, macro], out)
    stem = f"{out}/micro/gen_001_ind_03"
    assert f"![micro: the best body]({stem}.png) ![micro: its policy]({stem}.gif)" in block, block
    assert (f"macro: not rendered yet (`python -m evojax_morph render /runs/macro --generation 1 --individual 3 "
            f"--out {out}/macro`)") in block, block
