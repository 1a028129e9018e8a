"""The README's figures are generated (``benchmarks/readme_figures.py``) from the data committed
beside it, so that they agree everywhere; this fails when one differs from its data, and keeps
the README's first screen, its task list and its words (the project's, not its tracker's) as a
newcomer needs them."""

import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import readme_figures  # noqa: E402


def _readme() -> str:
    with open(readme_figures.README, encoding="utf-8") as f:
        return f.read()


def test_every_block_is_what_its_data_gives():
    text = _readme()
    names = [m["name"] for m in readme_figures.BLOCK.finditer(text)]
    assert sorted(names) == sorted(readme_figures.BLOCKS), names  # each block once
    stale = readme_figures.stale(text)
    assert not stale, f"README.md blocks differ from their data (python benchmarks/readme_figures.py): {stale}"
    assert os.path.isfile(readme_figures.PLOT)  # the plot the learning block links to


def test_a_block_that_drifted_is_named_and_rewritten():
    text = _readme()
    m = next(m for m in readme_figures.BLOCK.finditer(text) if m["name"] == "speed")
    drifted = text.replace(m["body"], m["body"].replace("|", "| 1 |", 1))
    assert readme_figures.stale(drifted) == ["speed"]
    assert readme_figures.rewrite(drifted) == text


def test_a_new_run_is_a_row_of_the_table(monkeypatch):
    """What the lead does when new curves land: a line in RUNS, and the table has its row."""
    run = readme_figures.Curves("walk", "parity/walk", "ours-fast", "ours, fast recipe, CPU")
    monkeypatch.setattr(readme_figures, "RUNS", readme_figures.RUNS + (run,))
    rows = readme_figures.learning_block().splitlines()
    assert rows[-1].startswith("| `walk` (the paper's reward) | ours, fast recipe, CPU, 3 seeds | 200,960 | **"), rows


def test_the_first_screen_holds_what_it_is_the_two_commands_and_the_results():
    first = _readme().splitlines()[:40]
    text = "\n".join(first)
    assert text.startswith("# evojax-morph\n\nEvolves the bodies of walking robots")
    assert "python3 -m venv .venv && . .venv/bin/activate && pip install -e '.[test]' && python -m evojax_morph.train" \
        in text and "\npython -m pytest " in text
    assert "The first prints the run directory" in text  # what the commands print
    assert "<!-- readme_figures: learning -->" in text and "<!-- /readme_figures -->" in text
    table = [x for x in first if x.startswith("| `walk")]
    assert len(table) == len(readme_figures.RUNS), first  # the whole learning table, not its start
    # the learned Ant, a GIF small enough for git (benchmarks/parity.py render), with its caption
    gif = re.search(r"^!\[[^]]*\]\((docs/img/[\w.-]+\.gif)\) *\n\*The learned Ant: `walk-ant-v4`, seed \d+ .*return "
                    r"[\d,]+.*\*$", text, re.M)
    assert gif, first
    assert 0 < os.path.getsize(os.path.join(ROOT, gif[1])) < 2_000_000


def test_no_measured_figure_is_written_outside_a_block():
    """Speeds, hours and measured seconds only in the generated blocks (settings such as the
    5 s grace period are not measurements)."""
    text = readme_figures.BLOCK.sub("", _readme())
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    found = re.findall(r"\d[\d,.]*k?\s*(?:agent-steps/s|steps/s|hours?\b|h\b)|\d+ s measured|\d+(?:\.\d+)?x\b", text)
    assert not found, found


def test_the_task_list_names_every_task():
    from evojax_morph import tasks

    section = _readme().split("### Tasks", 1)[1].split("###", 1)[0]
    assert [t for t in tasks.names() if not re.search(rf"(?<![\w-]){re.escape(t)}(?![\w-])", section)] == []


def test_the_readme_and_docs_speak_of_the_project_not_its_tracker():
    paths = [readme_figures.README] + [os.path.join(ROOT, "docs", f) for f in sorted(os.listdir(os.path.join(ROOT, "docs")))
                                       if f.endswith(".md")] + [os.path.join(ROOT, "benchmarks", "README.md")]
    found = []
    for path in paths:
        with open(path, encoding="utf-8") as f:
            found += [f"{os.path.relpath(path, ROOT)}: {m}" for m in re.findall(r"\bissues? \d+", f.read(), re.I)]
    assert not found, found


# ---------------------------------------------------------------------------------------
# The paper's experiment: its Results block from run directories (readme_figures.py experiment)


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
    rc = readme_figures.main(["experiment", full, first, "--label", "two gens", "--label", "gen 0", "--out", out])
    printed = capsys.readouterr().out
    assert rc == 0
    md = open(os.path.join(out, "experiment.md"), encoding="utf-8").read()
    assert md.startswith("<!-- readme_figures: experiment -->\n") and md.endswith("<!-- /readme_figures -->\n")
    assert os.path.getsize(os.path.join(out, "experiment.png")) > 1000
    rows = [line for line in md.splitlines() if line.startswith("| two gens") or line.startswith("| gen 0")]
    assert len(rows) == 2, md
    for row, run_dir in zip(rows, (full, first)):
        gens = em.generations(run_dir)
        g = max(gens, key=lambda k: (_best_of(run_dir, k)[0], -k))
        best, b, ant = _best_of(run_dir, g)
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[1] == f"{len(gens)} of 2", cells
        assert cells[2] == f"**{readme_figures.num(best)}** (gen {g}, ind {b})", cells
        assert cells[3] == readme_figures.num(ant), cells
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
    for bad, says in ((broken, "no complete generation"), (str(tmp_path), "")):
        assert readme_figures.main(["experiment", bad, "--label", "x", "--out", out]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith(f"error: {bad}: ") and says in err, err


def _arm(kind, best, ant, seed=0):
    evolve = {"p_macro": 0.0 if kind == "micro" else 1.0, "seed_genomes": ["ant"] if kind == "seeded" else []}
    env = {"task": "walk-ant-v4", "fitness": {"forward_weight": 1.0, "healthy_reward": 0.0, "ctrl_cost_weight": None}}
    G = readme_figures.Generation
    gens = (G(0, 0, best / 2, best / 4, ant), G(1, 3, best, best / 2, ant))
    config = {"run": {"generations": 9, "seed": seed, "fitness": "max"}, "evolve": evolve, "env": env}
    return readme_figures.Arm(kind, "/runs/" + kind, config, gens, None, "H100")


def test_the_macro_line_compares_the_two_arms_and_counts_their_seeds():
    micro, macro = _arm("micro", 1100, 3000), _arm("macro", 2100, 3000)
    line = readme_figures.macro_line([micro, macro, _arm("seeded", 5000, 3000)])
    assert line.startswith("Macro mutation helps here: best/Ant 0.70 with micro + macro against 0.37 with micro only")
    assert "on 1 seed of micro + macro and 1 seed of micro only" in line, line
    worse = readme_figures.macro_line([_arm("micro", 2500, 3000), macro, _arm("macro", 2100, 3000, seed=1)])
    assert worse.startswith("Macro mutation does not help here") and "2 seeds of micro + macro" in worse, worse
    assert "not compared" in readme_figures.macro_line([macro])
    assert "not compared" in readme_figures.macro_line([micro, _arm("macro", 2100, 0)])
    assert readme_figures.fitness_line([macro]) == (
        "The same fitness for both: each run's evolved bodies and its Ant train in one batch and are ranked by one "
        "rule (macro: task `walk-ant-v4`, `run.fitness max` of episodes scored by forward_weight 1, "
        "healthy_reward 0).\n")
    row = readme_figures.experiment_rows([macro])[-1]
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
    block = readme_figures.experiment_block([micro, macro], out)
    stem = f"{out}/micro/gen_001_ind_03"
    assert f"![micro: the best body]({stem}.png) ![micro: its policy]({stem}.gif)" in block, block
    assert (f"macro: not rendered yet (`python -m evojax_morph render /runs/macro --generation 1 --individual 3 "
            f"--out {out}/macro`)") in block, block
