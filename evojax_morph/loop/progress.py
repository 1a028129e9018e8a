"""What a run shows while it goes: a live progress bar, a table per generation, TensorBoard,
and the lines that close a run.

A generation is named by its directory's index everywhere (``gen_001`` is generation 1);
where a count helps it comes as a count: ``gen 1 (2 of 9)``. The bar (rich) shows that,
env steps per body, agent-steps/s, the best fitness so far and the ETA of the generation,
or "compiling (...)" with the elapsed time while XLA compiles (where the persistent cache may
hold the programs, that they are traced, then compiled or loaded; the first chunk's line and the
log's heartbeat say how the time went: ``loop/xla_time.py``); after each generation a
summary table lists every body: its fitness, the env step of the evaluation that gave it and
its t = 0 evaluation (the policy it started with), and a note when most bodies trained never
beat that t = 0 score (``fitness.t0_note``). Without a terminal (a log file) the bar is replaced by one
line per evaluation chunk, lines are never wrapped, and while XLA compiles or a chunk runs
a line says so every ``HEARTBEAT_S`` seconds (a log must not look hung for minutes).
Scalars go to ``RUN/tb`` for TensorBoard (tensorboardX) when it is installed, finite ones
only (the best/Ant ratio is left out where it means nothing); the writer is created at the
first scalar, so a run that trains nothing leaves nothing there. :func:`closing_lines` is
what the command line says when a run is done.
"""

from __future__ import annotations

import math
import os
import shlex
import threading
import time

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from evojax_morph.loop import xla_time
from evojax_morph.stop import StopRequest
from evojax_morph.store import metrics, rundir, run_config, summary, tensorboard
from evojax_morph.store.generation import GenerationRecord
from evojax_morph.td3 import fitness as F

HEARTBEAT_S = 30.0  # without a terminal: the longest silence while a generation trains
LOG_WIDTH = 200  # without a terminal: rich's width (tables); text lines are not wrapped at all


def label(gen: int, generations: int) -> str:
    """A generation as every progress line names it: ``gen 1 (2 of 9)``."""
    return f"gen {gen} ({gen + 1} of {generations})"


def _console(quiet: bool) -> Console:
    console = Console(quiet=quiet, soft_wrap=True)
    return console if console.is_terminal else Console(quiet=quiet, soft_wrap=True, width=LOG_WIDTH)


class Reporter:
    """``quiet``: show and write nothing (the processes other than 0 of a multi-host run);
    ``stop``: the run's StopRequest, which takes the bar down before the process
    leaves from one of its threads."""

    def __init__(self, run_dir: str, generations: int, console: Console | None = None, quiet: bool = False,
                 stop: StopRequest | None = None):
        self.console = console or _console(quiet)
        self.stop = stop or StopRequest()
        self.generations = generations
        self.progress = Progress(
            TextColumn("gen {task.fields[gen]} ({task.fields[count]} of {task.fields[gens]})"),
            BarColumn(),
            TextColumn("{task.fields[status]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=self.console,
            transient=True,
        )
        self.quiet = quiet
        self._run_dir, self._tb = run_dir, None
        self.total_steps = 0
        self.note = None  # "compiling (...)" until the generation's first evaluation chunk is back
        self._xla = self._xla_before = None  # where the compile time goes (xla_time), from the note on
        self.gen = None  # the generation in progress (None between generations)
        self.evals = self.n_evals = 0  # its evaluation chunks done, of how many
        self._said = time.monotonic()  # when the last line went out (the heartbeat's clock)
        self._quit = threading.Event()  # ends the heartbeat
        self._bar = False  # whether the bar is drawn (set on entering)

    @property
    def tb(self):
        """The TensorBoard writer, created on first use (None when quiet or not installed)."""
        if self._tb is None and not self.quiet:
            self._tb = tensorboard.writer(self._run_dir) or False
        return self._tb or None

    @property
    def live(self) -> bool:
        """Whether the bar is drawn (a terminal); otherwise progress goes out as lines."""
        return self.console.is_terminal and not self.console.quiet

    def __enter__(self):
        self._bar = self.live  # a log has its lines instead (rich's stop() would end it with an empty line)
        if self._bar:
            self.progress.start()
            # A process that leaves from a thread (Ctrl-C's grace period, a second Ctrl-C, the
            # --max-wall watchdog) never reaches __exit__: the bar is taken down first, so the
            # last line and the shell's prompt start on lines of their own.
            self.stop.on_leave(self.progress.stop)
        elif not self.console.quiet:
            threading.Thread(target=self._heartbeat, name="progress-heartbeat", daemon=True).start()
        return self

    def __exit__(self, *exc):
        self._quit.set()
        if self._bar:
            self.stop.forget(self.progress.stop)
            self.progress.stop()
        if self._tb:
            self._tb.close()

    def print(self, *args):
        self.console.print(*args)
        self._said = time.monotonic()

    def _line(self, text: str) -> None:
        """A line of the log (no terminal): never wrapped."""
        self.console.print(text, soft_wrap=True, markup=False, highlight=False)
        self._said = time.monotonic()

    def _gen(self, gen: int) -> str:
        return label(gen, self.generations)

    def _heartbeat(self) -> None:
        """Without a terminal: a line every HEARTBEAT_S seconds of silence while a generation
        trains (XLA compiling, a long evaluation chunk)."""
        while not self._quit.wait(min(HEARTBEAT_S, 1.0)):
            gen, quiet_s = self.gen, time.monotonic() - self._said
            if gen is None or quiet_s < HEARTBEAT_S:
                continue
            elapsed = time.time() - self.t0
            doing = (self._first_chunk() if self.note else "writing the generation"
                     if self.evals >= self.n_evals else f"evaluation chunk {self.evals + 1}/{self.n_evals} under way")
            spent = self._spent()
            self._line(f"{self._gen(gen)}: {doing}, {elapsed:.0f} s so far" + (f" ({spent})" if spent else ""))

    def _first_chunk(self) -> str:
        """What the generation's first chunk is doing now: JAX's account where it has one
        (compiling, tracing, or neither: the chunk runs), else the note."""
        busy = self._xla.totals().busy if self._xla is not None else None
        if busy is None:
            return f"still {self.note.rstrip('.')}"
        doing = f"still {busy}" if busy else f"evaluation chunk 1/{self.n_evals} under way"
        return f"{doing} ({self._why})"

    def _spent(self) -> str:
        """Since the note: what JAX spent the time on (tracing, compiling, loading), '' if nothing yet."""
        if self._xla is None or self.note is None:
            return ""
        words = self._xla.totals().since(self._xla_before).words()
        return f"of it {words}; the rest building and training" if words else ""

    def start_generation(self, gen: int, n_evals: int, n_bodies: int) -> None:
        """``n_bodies``: the bodies trained in this generation (kept survivors are not)."""
        self.t0, self.n_bodies, self.n_evals, self.evals, self.note = time.time(), n_bodies, n_evals, 0, None
        self.task = self.progress.add_task("train", total=n_evals, gen=gen, count=gen + 1, gens=self.generations,
                                           status=f"{0:>9,} steps/body")
        self._said, self.gen = time.monotonic(), gen

    def compiling(self, why: str, cached: bool | None = None) -> None:
        """XLA compiles this generation's programs before its first evaluation chunk ends, or
        loads them from the persistent cache where it may hold them (``cached``; default: it
        holds any program, xla_time.cache_has_programs)."""
        cached = xla_time.cache_has_programs() if cached is None else cached
        doing = "tracing its programs, then compiling them or loading them from the XLA cache" if cached else "compiling"
        self.note, self._why = f"{doing} ({why})...", why
        self._xla = xla_time.watch()
        self._xla_before = self._xla.totals() if self._xla else None
        self.progress.update(self.task, status=self.note)
        if not self.live:
            self._line(f"{self._gen(self.gen)}: {self.note}")

    def eval_done(self, evals: int, env_steps: int, fitness: np.ndarray, n_evolved: int) -> None:
        """After each evaluation chunk: fitness (P,) so far, env_steps per body so far."""
        elapsed = max(time.time() - self.t0, 1e-9)
        rate = self.n_bodies * env_steps / elapsed
        best = float(np.max(fitness[:n_evolved]))
        # -inf: nothing counts yet (run.fitness max-trained during the warm-up)
        shown = f"{best:>8.1f}" if math.isfinite(best) else f"{'n/a':>8}"
        status = f"{env_steps:>9,} steps/body {rate:>9,.0f} agent-steps/s best {shown}"
        self.progress.update(self.task, completed=evals, status=status)
        self.evals = evals
        if not self.live:
            done = (f" ({self._spent() or 'compiling included'})" if self.note else "")
            self._line(f"{self._gen(self.gen)}: evaluation {evals}/{self.n_evals}, {env_steps:,} steps/body, "
                       f"{rate:,.0f} agent-steps/s, best {shown.strip()}, {elapsed:.0f} s{done}")
        self.note = None
        self._scalar("train/best_fitness", best, self.total_steps + env_steps)
        self._scalar("train/agent_steps_per_s", rate, self.total_steps + env_steps)

    def _scalar(self, name: str, value, step: int) -> None:
        """One TensorBoard scalar, when it is a finite number (tensorboardX warns on every
        NaN or inf it is given, and a curve has no point to draw there)."""
        if value is not None and math.isfinite(float(value)) and self.tb is not None:
            self.tb.add_scalar(name, float(value), step)

    def end_generation(self, record: GenerationRecord, wall_s: float, env_steps: int,
                       diversity: dict | None = None, trained=None, rule: str | None = None) -> None:
        """The generation's table and line; ``diversity``: evolve.diversity of its evolved
        bodies (a line of its own, and diversity/* in TensorBoard); ``trained``: the rows
        trained in this generation (default all; kept survivors are not), which the t = 0 note
        counts; ``rule``: run.fitness."""
        self.progress.remove_task(self.task)
        self.gen = None  # the heartbeat has nothing to say until the next generation starts
        self.total_steps += env_steps
        gen, fitness = record.generation, record.fitness
        s = summary.summarize(fitness, record.roles)
        table = Table(title=f"{self._gen(gen)}: {wall_s:.0f} s, {env_steps:,} env steps per body")
        # env.fitness scores the episodes otherwise: the training return of the same evaluation beside it
        trained_col = ("training",) if record.scored else ()
        for col in ("body", "role", "fitness", *trained_col, "at step", "t = 0", "parents", "operators"):
            table.add_column(col)
        order = np.argsort(-np.where(np.isfinite(fitness), fitness, -np.inf), kind="stable")
        for i in order:
            info = record.lineage[i]
            train = (_value(record.train_return(i)),) if record.scored else ()
            table.add_row(str(i), record.roles[i], f"{fitness[i]:.1f}", *train, _step(record.fitness_step[i]),
                          _value(record.t0_return[i]), ", ".join(map(str, info.get("parents", []))), _operators(info))
        self.print(table)
        rows = range(record.size) if trained is None else list(trained)
        note = F.t0_note(F.no_better_than_t0(fitness[rows], record.t0_return[rows]), self._gen(gen), rule)
        if note:
            self._text(note)
        self._text(f"{self._gen(gen)}: best {s.best:.1f}  ant {s.ant:.1f}  {s.versus}")
        if diversity:
            self._text(f"{self._gen(gen)}: diversity {diversity['distinct_legs']} leg counts, "
                       f"{diversity['distinct_joints']} joint patterns, mean genome distance "
                       f"{diversity['genome_distance']:.2f}")
        if self.tb is not None:  # s.ratio: None where a ratio means nothing (the Ant's fitness <= 0)
            for name, value in (("best", s.best), ("mean", s.mean), ("ant", s.ant), ("best_over_ant", s.ratio),
                                ("wall_s", wall_s)):
                self._scalar(f"generation/{name}", value, gen)
            for name, value in (diversity or {}).items():
                self._scalar(f"diversity/{name}", value, gen)
            self.tb.flush()

    def _text(self, text: str) -> None:
        """A line for either: the terminal's (wrapped at its width) or the log's (not wrapped)."""
        if self.live:
            self.print(text)
        else:
            self._line(text)


def _step(x) -> str:
    """An env step of the table ("-" where there is none)."""
    return f"{int(x):,}" if np.isfinite(x) else "-"


def _value(x) -> str:
    """A return of the table ("-" where there is none)."""
    return "-" if np.isnan(x) else f"{x:.1f}"


def _operators(entry: dict) -> str:
    """The table's operators cell: a survivor says so (and, kept with its fitness, where it
    was trained); others list their lineage ops."""
    ops = list(entry.get("ops", []))
    if ops == ["survivor"] or (not ops and not entry.get("parents")):
        trained = entry.get("trained_in")
        return "survivor" + (f" (trained in gen {trained})" if isinstance(trained, int) else "")
    return ", ".join(ops)


def closing_lines(run_dir: str, prog: str = "python -m evojax_morph") -> list[str]:
    """What the command line says when a run is done: how many generations and where, the
    last generation's best evolved body against the Ant (summary.ant_comparison: a ratio only
    where it means something), and the commands that show it."""
    rows = metrics.read_metrics(run_dir) if os.path.isfile(rundir.run_file(run_dir, rundir.METRICS)) else []
    if not rows:
        return []
    last = rows[-1]
    gen, best, ant = last["generation"], last["best_fitness"], last["ant_fitness"]
    if math.isfinite(ant):
        versus = f"the Ant {ant:.1f}: {summary.ant_comparison(best, ant)}"
    else:
        try:
            baseline = run_config.read_config(run_dir).get("run", {}).get("baseline")
        except (rundir.RunDirError, AttributeError):
            baseline = None
        versus = "no Ant in this run (--baseline none)" if baseline == "none" else "the Ant n/a (no finite fitness)"
    quoted = shlex.quote(run_dir)
    span = f"gen {rows[0]['generation']}" + (f" to gen {gen}" if len(rows) > 1 else "")
    return [f"done: {len(rows)} generation{'s' if len(rows) != 1 else ''} ({span}) in {run_dir}",
            f"gen {gen}: best evolved {best:.1f}, {versus}",
            f"next: {prog}.report {quoted}    # the run as one HTML page ({rundir.run_file(run_dir, 'report.html')})",
            f"      {prog}.render {quoted}    # the best body of gen {gen}: a still, a video and its replay check"]
