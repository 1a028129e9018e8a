"""The README's figures are generated (``benchmarks/results_doc.py``) from the data committed
beside it, so that they agree everywhere; this fails when one differs from its data, and keeps
the README's first screen, its task list and its words (the project's, not its tracker's) as a
newcomer needs them."""

import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import results_doc as figures  # noqa: E402


def _readme() -> str:
    with open(figures.README, encoding="utf-8") as f:
        return f.read()


def test_every_block_is_what_its_data_gives():
    text = _readme()
    names = [m["name"] for m in figures.README_BLOCK.finditer(text)]
    assert sorted(names) == sorted(figures.BLOCKS), names  # each block once
    stale = figures.stale(text, figures.README)
    assert not stale, f"README.md blocks differ from their data (python benchmarks/results_doc.py): {stale}"
    assert os.path.isfile(figures.PLOT)  # the plot the learning block links to


def test_a_block_that_drifted_is_named_and_rewritten():
    text = _readme()
    m = next(m for m in figures.README_BLOCK.finditer(text) if m["name"] == "speed")
    drifted = text.replace(m["body"], m["body"].replace("|", "| 1 |", 1))
    assert figures.stale(drifted, figures.README) == ["speed"]
    assert figures.rewrite(drifted, figures.README) == text


def test_a_new_run_is_a_row_of_the_table(monkeypatch):
    """What the lead does when new curves land: a line in RUNS, and the table has its row."""
    run = figures.Curves("walk", "parity/walk-fast", "ours-fast", "ours, fast recipe, CPU")
    monkeypatch.setattr(figures, "RUNS", figures.RUNS + (run,))
    rows = figures.learning_block().splitlines()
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
    assert len(table) == len(figures.RUNS), first  # the whole learning table, not its start
    # the learned Ant, a GIF small enough for git (python -m evojax_morph render), with its caption
    gif = re.search(r"^!\[[^]]*\]\((docs/img/[\w.-]+\.gif)\) *\n\*The learned Ant: `walk-ant-v4`, seed \d+ .*return "
                    r"[\d,]+.*\*$", text, re.M)
    assert gif, first
    assert 0 < os.path.getsize(os.path.join(ROOT, gif[1])) < 2_000_000


def test_no_measured_figure_is_written_outside_a_block():
    """Speeds, hours and measured seconds only in the generated blocks (settings such as the
    5 s grace period are not measurements)."""
    text = figures.README_BLOCK.sub("", _readme())
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    found = re.findall(r"\d[\d,.]*k?\s*(?:agent-steps/s|steps/s|hours?\b|h\b)|\d+ s measured|\d+(?:\.\d+)?x\b", text)
    assert not found, found


def test_the_task_list_names_every_task():
    from evojax_morph import tasks

    section = _readme().split("### Tasks", 1)[1].split("###", 1)[0]
    assert [t for t in tasks.names() if not re.search(rf"(?<![\w-]){re.escape(t)}(?![\w-])", section)] == []


def test_the_readme_and_docs_speak_of_the_project_not_its_tracker():
    paths = [figures.README] + [os.path.join(ROOT, "docs", f) for f in sorted(os.listdir(os.path.join(ROOT, "docs")))
                                       if f.endswith(".md")] + [os.path.join(ROOT, "benchmarks", "README.md")]
    found = []
    for path in paths:
        with open(path, encoding="utf-8") as f:
            found += [f"{os.path.relpath(path, ROOT)}: {m}" for m in re.findall(r"\bissues? \d+", f.read(), re.I)]
    assert not found, found
