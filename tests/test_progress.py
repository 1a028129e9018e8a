"""What a run shows while it goes, without training anything: the log's lines (one
numbering, not wrapped, a heartbeat while XLA compiles), the terminal's bar after a Ctrl-C
that leaves from a thread, and the lines that close a run."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from rich.console import Console

from evojax_morph.loop import progress
from evojax_morph.store import metrics
from evojax_morph.store import lock as run_lock
from evojax_morph.store import run_config

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROLES = ["evolved", "evolved", "baseline:ant"]
LINEAGE = [{"parents": [], "ops": ["init"]}] * 3


def record(gen, fitness, at=None, t0=None):
    """A generation of the three ROLES with ``fitness``, as the loop hands it to the reporter
    (no evaluations: where each fitness came from is ``at`` and ``t0``, NaN if not given)."""
    from evojax_morph.body import genome as G
    from evojax_morph.store.generation import GenerationRecord

    nan = [np.nan] * 3
    return GenerationRecord(gen, [G.ant()] * 3, fitness, ROLES, np.zeros((3, 0)), np.zeros((3, 0)), LINEAGE,
                            nan if at is None else at, nan if t0 is None else t0)


@pytest.fixture(autouse=True)
def no_jax_account(monkeypatch):
    """The lines as a process without JAX's compile events or a filled XLA cache writes them:
    whether another test in this worker imported JAX or filled the cache must not change
    them. A test that wants JAX's account installs its own fake ``xla_time.watch``."""
    from evojax_morph.loop import xla_time

    monkeypatch.setattr(xla_time, "watch", lambda: None)
    monkeypatch.setattr(xla_time, "cache_has_programs", lambda: False)


def _wait_for(buf: io.StringIO, text: str, timeout: float = 10.0) -> str:
    t = time.time()
    while text not in buf.getvalue():
        assert time.time() - t < timeout, f"{text!r} never appeared in {buf.getvalue()!r}"
        time.sleep(0.02)
    return buf.getvalue()


def test_a_log_names_generations_by_their_directory_and_never_wraps(tmp_path):
    """No terminal: generation G is "gen G (G+1 of N)" (its directory gen_GGG), and no line is
    broken at the console's width, however narrow."""
    buf = io.StringIO()
    with progress.Reporter(str(tmp_path), 2, Console(file=buf, width=40)) as report:
        for gen in (0, 1):
            report.start_generation(gen, 3, 3)
            if gen == 0:
                report.compiling("first generation")
            report.eval_done(1, 200, np.array([1.5, 2.5, 3.0]), 2)
            report.end_generation(record(gen, [1.5, 2.5, 3.0]), 12.0, 600)
    lines = buf.getvalue().splitlines()
    assert "gen 0 (1 of 2): compiling (first generation)..." in lines
    evals = [x for x in lines if ": evaluation 1/3" in x]
    assert [x.split(":")[0] for x in evals] == ["gen 0 (1 of 2)", "gen 1 (2 of 2)"], lines
    assert all(len(x) > 40 and x.endswith(" s") or x.endswith("(compiling included)") for x in evals), evals
    assert any(x.startswith("gen 1 (2 of 2): best 2.5  ant 3.0  best/ant 0.83") for x in lines), lines
    assert not [x for x in lines if "gen_0" in x or "/2" in x.split(":")[0]], lines  # no second numbering
    assert progress._console(False).width == progress.LOG_WIDTH  # not a terminal here (pytest captures)


def test_a_log_is_never_silent_for_long_while_compiling(tmp_path, monkeypatch):
    """No terminal: while XLA compiles (or a chunk runs) a line says so every HEARTBEAT_S
    seconds; nothing is said between generations."""
    monkeypatch.setattr(progress, "HEARTBEAT_S", 0.2)
    buf = io.StringIO()
    with progress.Reporter(str(tmp_path), 2, Console(file=buf, width=80)) as report:
        report.start_generation(1, 3, 3)
        report.compiling("resumed: this process's first compile")
        text = _wait_for(buf, "gen 1 (2 of 2): still compiling (resumed: this process's first compile), ")
        assert re.search(r"still compiling \(resumed: this process's first compile\), \d+ s so far\n", text), text
        report.eval_done(1, 200, np.array([1.0, 2.0, 3.0]), 2)
        _wait_for(buf, "gen 1 (2 of 2): evaluation chunk 2/3 under way, ")
        report.end_generation(record(1, [1.0, 2.0, 3.0]), 1.0, 600)
        n = buf.getvalue().count("so far")
        time.sleep(0.6)
        assert buf.getvalue().count("so far") == n  # between generations: quiet
    quiet = io.StringIO()
    with progress.Reporter(str(tmp_path), 2, Console(file=quiet, width=80, force_terminal=True)) as report:
        report.start_generation(0, 3, 3)
        report.compiling("first generation")
        time.sleep(0.6)
    assert "so far" not in quiet.getvalue()  # a terminal has the bar's clock instead


def test_after_ctrl_c_on_a_terminal_the_last_line_and_the_prompt_start_on_their_own_lines(tmp_path):
    """Two Ctrl-C while the bar is drawn (XLA compiling; the Reporter given the run's stop request, as
    evolution.run gives it): the process leaves from the
    watcher thread, never reaching the Reporter's exit. The bar is taken down first, so the
    output ends with the quit line and a newline, not with the bar's last frame."""
    code = textwrap.dedent(f"""
        import os, signal, time
        from rich.console import Console
        from evojax_morph.cli.ctrl_c import CtrlC
        from evojax_morph.loop import progress
        c = CtrlC({str(tmp_path)!r}, 2, grace=60)
        c.install()
        with progress.Reporter({str(tmp_path)!r}, 2, Console(force_terminal=True, width=100), stop=c) as r:
            r.start_generation(0, 3, 5)
            r.compiling("first generation")
            time.sleep(1.0)
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(30)
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         timeout=60, env={**os.environ, "PYTHONPATH": ROOT})
    text = out.stdout.decode()
    assert out.returncode == 130, text
    assert "gen 0 (1 of 2)" in text and "stopping after the current evaluation chunk" in text  # the bar was drawn
    plain = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", text)
    last = plain.rstrip("\n").split("\n")[-1].split("\r")[-1]
    assert text.endswith("\n") and last.startswith("quitting now: nothing of the run was saved"), repr(text[-400:])


def test_a_run_closes_with_a_summary_and_the_next_commands(tmp_path):
    """How many generations, where, best evolved vs the Ant (a ratio only where it means
    something) and the report and render commands with the run's directory."""
    d = str(tmp_path / "my run")
    metrics.write_metrics(d, 0, 10.0, 5.0, -2.0, 1.0, 200)
    metrics.write_metrics(d, 1, 12.5, 6.0, -3.0, 1.0, 400)
    lines = progress.closing_lines(d)
    assert lines == [
        f"done: 2 generations (gen 0 to gen 1) in {d}",
        "gen 1: best evolved 12.5, the Ant -3.0: best - ant = +15.5 (best/ant n/a: Ant <= 0)",
        f"next: python -m evojax_morph.report '{d}'    # the run as one HTML page ({d}/report.html)",
        f"      python -m evojax_morph.render '{d}'    # the best body of gen 1: a still, a video and its replay check",
    ]
    metrics.write_metrics(d, 2, 12.0, 6.0, 4.0, 1.0, 600)
    assert progress.closing_lines(d)[1] == "gen 2: best evolved 12.0, the Ant 4.0: best/ant 3.00"
    metrics.write_metrics(d, 3, 12.0, 6.0, float("nan"), 1.0, 800)
    assert progress.closing_lines(d)[1] == "gen 3: best evolved 12.0, the Ant n/a (no finite fitness)"
    run_config.write_config(d, {"run": {"baseline": "none"}})
    assert progress.closing_lines(d)[1] == "gen 3: best evolved 12.0, no Ant in this run (--baseline none)"
    assert progress.closing_lines(str(tmp_path / "nothing")) == []


@pytest.mark.parametrize("held", [False, True])
def test_the_lock_holder_is_found_without_creating_anything(tmp_path, held):
    d = str(tmp_path / "run")
    assert run_lock.holder(d) is False and not os.path.exists(d)
    os.makedirs(d)
    if held:
        with run_lock.lock(d):
            assert run_lock.holder(d) == os.getpid()
    assert run_lock.holder(d) is False  # released (or never held): a lock file left behind blocks nothing


def test_the_table_says_where_each_fitness_came_from_and_notes_untrained_winners(tmp_path):
    """After a generation: every body's fitness with the env step of the evaluation that gave
    it and its t = 0 evaluation; a note when most bodies trained never beat their t = 0 score
    (kept survivors, not trained, do not count), none otherwise."""
    def table(fitness, at, t0, trained=None, rule="max"):
        buf = io.StringIO()
        with progress.Reporter(str(tmp_path), 2, Console(file=buf, width=120)) as report:
            report.start_generation(0, 1, 3)
            report.end_generation(record(0, fitness, at, t0), 1.0, 600, trained=trained, rule=rule)
        return buf.getvalue()

    out = table([-8.8, -9.5, 3.0], [0, 0, 400], [-8.8, -9.5, -20.0])
    assert re.search(r"\bat step\b.*\bt = 0\b", out), out
    assert re.search(r"-8\.8 +│ +0 +│ +-8\.8", out) and re.search(r"3\.0 +│ +400 +│ +-20\.0", out), out
    note = [x for x in out.splitlines() if x.startswith("note:")]
    assert note == ["note: gen 0 (1 of 2): 2 of 3 bodies trained never beat their t = 0 evaluation (before "
                    "the generation's first update); under run.fitness max that t = 0 score is their fitness, so "
                    "selection ranks the policies they started with (run.fitness max-trained ranks what training "
                    "taught)"], out
    assert "note:" not in table([-8.8, -9.5, 3.0], [0, 0, 400], [-8.8, -9.5, -20.0], trained=[1, 2])  # 0 was kept
    assert "note:" not in table([-8.0, 2.0, 3.0], [200, 200, 400], [-8.8, -9.5, -20.0])
    other = table([-9.0, -9.6, 3.0], [200, 400, 400], [-8.8, -9.5, -20.0], rule="max-trained")
    assert "2 of 3 bodies trained never beat" in other and "under run.fitness max" not in other
    assert re.search(r"-inf +│ +- +│ +-", table([-np.inf, 1.0, 2.0], [np.nan, 0, 0], [np.nan, 1.0, 2.0])), "no step"


def test_with_programs_in_the_cache_the_log_does_not_say_compiling(tmp_path, monkeypatch):
    """Where the persistent cache may hold the programs, the note says they are traced, then
    compiled or loaded, and the heartbeat says what the time went on (a warm cache printed
    "still compiling (first generation), 31 s so far" where nothing compiled)."""
    from evojax_morph.loop import xla_time

    class Watch:  # what JAX reported since the note: tracing 12 s, 3 programs from the cache
        def __init__(self):
            self.now = xla_time.Totals()

        def totals(self):
            return self.now

    fake = Watch()
    monkeypatch.setattr(xla_time, "watch", lambda: fake)
    monkeypatch.setattr(progress, "HEARTBEAT_S", 0.2)
    buf = io.StringIO()
    with progress.Reporter(str(tmp_path), 2, Console(file=buf, width=80)) as report:
        report.start_generation(0, 3, 3)
        report.compiling("first generation", cached=True)
        fake.now = xla_time.Totals(tracing_s=12.2, loaded=3, loading_s=0.4)
        text = _wait_for(buf, "evaluation chunk 1/3 under way (first generation), ")  # neither tracing nor compiling now
        fake.now = xla_time.Totals(tracing_s=12.2, compile_s=3.0, loaded=3, loading_s=0.4, busy="compiling")
        _wait_for(buf, "gen 0 (1 of 2): still compiling (first generation), ")  # one the cache did not have
        fake.now = xla_time.Totals(tracing_s=12.2, loaded=3, loading_s=0.4)
        report.eval_done(1, 200, np.array([1.0, 2.0, 3.0]), 2)
    lines = buf.getvalue().splitlines()
    assert lines[0] == ("gen 0 (1 of 2): tracing its programs, then compiling them or loading them from the XLA cache "
                        "(first generation)..."), lines
    said = [x for x in lines if "compiling (" in x or "compiling included" in x]
    assert [x.split(", ")[0] for x in said] == ["gen 0 (1 of 2): still compiling (first generation)"], lines
    assert re.search(r"so far \(of it tracing 12 s, 3 programs loaded from the XLA cache \(0.4 s\); the rest "
                     r"building and training\)\n", text), text
    first = next(x for x in lines if ": evaluation 1/3, " in x)
    assert first.endswith(" s (of it tracing 12 s, 3 programs loaded from the XLA cache (0.4 s); the rest building "
                          "and training)"), lines
