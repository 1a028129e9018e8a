"""Stopping a run: between evaluation chunks when asked, or when a wall-time budget
(``--max-wall``) would not cover the next chunk.

:class:`StopRequest` is what ``evolution.run`` checks; the command line's Ctrl-C
(``cli/ctrl_c.py``) is one; :class:`Budget` is ``--max-wall SECONDS`` (:func:`budget_reached`
says what a budget stop left and records it in ``RUN/max_wall.json``, ``store/max_wall.py``; :func:`refusal` refuses a job
that cannot finish its generation). :meth:`StopRequest.on_leave` registers what must happen
before the process leaves from a thread (the progress bar taken down).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import threading
import time

from evojax_morph.errors import EXIT_BUDGET, EXIT_TOO_LONG
from evojax_morph.store import checkpoint, max_wall, rundir

def now() -> float:
    """The clock a Budget reads (seconds; tests put a fake one here)."""
    return time.monotonic()


class Interrupted(Exception):
    """Raised between evaluation chunks once a stop was requested; ``evolution.run`` catches it."""


class Budget:
    """``--max-wall SECONDS``: when a run must stop so that its job ends within its wall time.

    The clock starts with the job (``start``: the command's first moment). ``evolution.run``
    reports every point where it can stop (:meth:`StopRequest.boundary`): a generation's start
    and the end of each of its evaluation chunks. The budget stops the run at the first such
    point where what comes next would end past the budget, estimated from this job's own
    chunks:

    * before another chunk of the generation: the longest chunk so far that was not a
      generation's first; while there is none, the first chunk itself, the job's start-up and
      XLA compile included; before the generation's last chunk, plus the longest writing of a
      generation so far;
    * before a generation starts (not the job's first): the longest first chunk so far, start-up
      and compile included (a new batch size or template compiles again).

    A generation stopped in is trained again from its start by the next job (the loop is
    deterministic given the checkpoint), so a split run ends as the unsplit one; a generation
    that needs more than the budget never finishes (:func:`budget_reached` then says so)."""

    def __init__(self, seconds: float, start: float | None = None, clock=None):
        self.seconds = float(seconds)
        self.clock = clock or now
        self.start = self.clock() if start is None else start
        self._last = self.start  # the last boundary (the job's start until the first chunk ends)
        self.generation = None  # the generation in progress (its index)
        self.chunk = self.chunks = 0  # its chunks done, of how many
        self.openings, self.steady, self.writes = [], [], []  # durations: first chunks, other chunks, writing
        self.completed = 0  # generations this job completed
        self.next_s = None  # once reached: the estimate of what would have come next

    def used(self) -> float:
        return self.clock() - self.start

    def begin(self, generation: int) -> bool:
        """Generation ``generation`` is about to start; True: stop here."""
        t = self.clock()
        first = self.generation is None
        if not first:  # the last one was written: the time since its last chunk
            self.writes.append(t - self._last)
            self.completed += 1
            self._last = t
        self.generation, self.chunk, self.chunks = generation, 0, 0
        return not first and self._over(max(self.openings, default=0.0))

    def chunk_done(self, generation: int, chunk: int, chunks: int) -> bool:
        """Evaluation chunk ``chunk`` of ``chunks`` of the generation has ended; True: stop here
        (never after the last: the generation is written next)."""
        t = self.clock()
        (self.openings if chunk == 1 else self.steady).append(t - self._last)
        self._last = t
        self.generation, self.chunk, self.chunks = generation, chunk, chunks
        if chunk >= chunks:
            return False
        nxt = max(self.steady) if self.steady else max(self.openings)
        if chunk + 1 == chunks:
            nxt += max(self.writes, default=0.0)
        return self._over(nxt)

    def _over(self, nxt: float) -> bool:
        if self.used() + nxt > self.seconds:
            self.next_s = nxt
            return True
        return False

    def generation_s(self) -> float | None:
        """What one job needs for the generation in progress, estimated from this job: its start
        to the end of its first chunk (start-up, compile), the other chunks at their mean, the
        longest writing; None while unknown."""
        if not self.openings or not self.chunks or (self.chunks > 1 and not self.steady):
            return None
        rest = (self.chunks - 1) * sum(self.steady) / len(self.steady) if self.chunks > 1 else 0.0
        return self.openings[0] + rest + max(self.writes, default=0.0)

    def fitting_s(self) -> float | None:
        """The budget under which a job like this one would not stop in the generation in
        progress: what :meth:`generation_s` counts, but every later chunk as long as the
        longest (what the stops look ahead by); None while unknown."""
        if self.generation_s() is None:
            return None
        rest = (self.chunks - 1) * max(self.steady) if self.chunks > 1 else 0.0
        return self.openings[0] + rest + max(self.writes, default=0.0)


def advised(need_s: float) -> int:
    """A --max-wall for a generation that needs about ``need_s`` s of a job: a quarter more
    (a job is not always as fast as the one measured), rounded up to 10 s (to a minute past
    ten minutes)."""
    step = 10 if 1.25 * need_s <= 600 else 60
    return int(math.ceil(1.25 * need_s / step) * step)


class StopRequest:
    """Asks ``evolution.run`` to stop: it calls :meth:`boundary` between evaluation chunks and
    before each generation, and then returns 130 without writing anything of the generation
    it was training. ``lock`` is held while the run directory is written. ``budget`` (a
    :class:`Budget`): also stop where the budget would not cover what comes next
    (``by_budget`` is then True)."""

    def __init__(self, budget: Budget | None = None):
        self._event = threading.Event()
        self.lock = threading.RLock()
        self.budget = budget
        self.by_budget = False
        self._leaving: list = []  # what must happen before the process leaves from a thread

    def on_leave(self, fn) -> None:
        """Call ``fn()`` before the process leaves from a thread of this request's (a second
        Ctrl-C, the grace period, the --max-wall watchdog), before their last line."""
        self._leaving.append(fn)

    def forget(self, fn) -> None:
        if fn in self._leaving:
            self._leaving.remove(fn)

    def before_leaving(self) -> None:
        """Each on_leave function once, each given at most 2 s (one stuck behind a lock held by
        the busy main thread must not keep the process from leaving)."""
        while self._leaving:
            t = threading.Thread(target=self._leaving.pop(), name="before-leaving", daemon=True)
            t.start()
            t.join(2.0)

    def request(self) -> None:
        self._event.set()

    def requested(self) -> bool:
        return self._event.is_set()

    def boundary(self, generation: int, chunk: int = 0, chunks: int = 0) -> bool:
        """Where ``evolution.run`` can stop: before generation ``generation`` (``chunk`` 0) or after
        its evaluation chunk ``chunk`` of ``chunks``. Returns whether to stop there."""
        if self.budget is not None:
            over = (self.budget.begin(generation) if chunk == 0 else
                    self.budget.chunk_done(generation, chunk, chunks))
            if over and not self.requested():
                self.by_budget = True
                self.request()
        return self.requested()

    @contextlib.contextmanager
    def writing(self):
        with self.lock:
            yield


def writes_run_dir() -> bool:
    """Whether this process writes the run directory (process 0 of a multi-host run)."""
    jax = sys.modules.get("jax")
    return jax is None or jax.process_index() == 0


def _needs(seconds) -> str:
    return "" if seconds is None else f" (one job needs about {seconds:.0f} s for it)"


def _larger(fits) -> str:
    return "a larger --max-wall" if fits is None else f"--max-wall {fits} or more (a budget it fits)"


def budget_reached(run_dir: str, budget: Budget, total, hint, in_chunk: bool = False) -> tuple[int, str]:
    """After a --max-wall stop (``in_chunk``: the watchdog's, in the middle of a chunk): the exit
    code and the one line to say; ``hint(max_wall)`` is the command that continues the run
    (``cli.ctrl_c.CtrlC.hint``). A stop inside a generation is recorded in ``RUN/max_wall.json``; when the
    last job with at least this budget stopped in the same generation too (so this one
    completed none), the generation cannot finish in such a job: EXIT_TOO_LONG.

    The command advised is one that can work: this budget, unless the generation stopped in
    does not fit it; then a budget it fits, from this job's estimate with a margin
    (:func:`advised`). A job that completed no generation stopped where a job as fast with
    the same budget would stop again, so it is always advised a larger one."""
    done, used, seconds = checkpoint.completed(run_dir), budget.used(), budget.seconds
    if budget.chunk == 0 and not in_chunk:  # before a generation started
        return EXIT_BUDGET, (f"budget reached: {done}/{total} generations are saved; the next generation's first "
                             f"evaluation chunk (about {budget.next_s:.0f} s) would end past --max-wall {seconds:g} s "
                             f"({used:.0f} s used); {hint(seconds)}")
    gen = f"generation {done}"
    est, worst = budget.generation_s(), budget.fitting_s()
    fits = advised(worst) if worst is not None and (worst > seconds or budget.completed == 0) else None
    fits = fits if fits is None or fits > seconds else advised(seconds)  # never the same or a smaller one
    last = max_wall.read(run_dir)
    again = last is not None and last["generation"] == done and last.get("max_wall_s", 0) >= seconds
    strikes = last["strikes"] + 1 if again else 1
    if writes_run_dir() and os.path.isfile(rundir.run_file(run_dir, rundir.CHECKPOINT)):
        max_wall.write(run_dir, {
            "generation": done, "max_wall_s": seconds, "strikes": strikes,
            "generation_s": est, "fits_max_wall_s": fits, "chunks_done": budget.chunk, "chunks": budget.chunks,
            "used_s": round(used, 3)})
    if strikes >= 2:
        return EXIT_TOO_LONG, (f"error: {gen} cannot finish within --max-wall {seconds:g} s: {strikes} jobs in a row "
                               f"stopped in it{_needs(est)}; {done}/{total} generations are saved; give "
                               f"{_larger(fits)} or more --devices")
    if in_chunk:
        where = (f"during its evaluation chunk {budget.chunk + 1} of {budget.chunks}" if budget.chunks else
                 "before its first evaluation chunk ended")
    else:
        where = f"after {budget.chunk} of its {budget.chunks} evaluation chunks"
    note, advice = "", hint(seconds)
    if budget.completed == 0 and (est is None or est > seconds):
        note = (f"; it needs {'more than' if est is None else 'about'} {max(est or 0, used):.0f} s in one job, "
                f"more than the budget, so a job no faster than this one never finishes it")
    if fits is not None:
        advice = f"{hint(fits)} (a budget it fits, from this job's estimate)"
    elif budget.completed == 0:  # how long it needs is unknown, but more than this budget
        advice = f"{hint(advised(2 * max(used, seconds)))} (more than twice this budget: how long the generation needs is not known yet)"
    return EXIT_BUDGET, (f"budget reached (--max-wall {seconds:g} s, {used:.0f} s used): {done}/{total} generations "
                         f"are saved; {gen} stopped {where} and is trained again from its start{note}; {advice}")


def refusal(run_dir: str, seconds: float) -> str | None:
    """The line refusing a resumed job of ``seconds`` at once: two jobs in a row with at least
    that budget stopped in the generation the checkpoint is at (RUN/max_wall.json)."""
    last, done = max_wall.read(run_dir), checkpoint.completed(run_dir)
    if last is None or last["generation"] != done or last["strikes"] < 2 or seconds > last.get("max_wall_s", 0):
        return None
    fits = last.get("fits_max_wall_s")
    fits = fits if isinstance(fits, int) and fits > seconds else None
    return (f"error: generation {done} cannot finish within --max-wall {seconds:g} s: "
            f"{last['strikes']} jobs in a row stopped in it{_needs(last.get('generation_s'))}; give "
            f"{_larger(fits)}, more --devices, or no --max-wall")
