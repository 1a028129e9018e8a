"""The stop signal: a request to stop a run between evaluation chunks (:class:`StopRequest`,
which ``loop.evolution.run`` checks and the command line's Ctrl-C, ``cli/ctrl_c.py``, is one),
and ``--max-wall SECONDS`` (:class:`Budget`: when the next chunk would end past the budget).
At the bottom of the package beside ``errors`` (it imports none of it), so that the layers above
the loop and below it name the same signal; what a budget stop leaves in the run directory is
``loop/stopping.py``'s.
"""

from __future__ import annotations

import contextlib
import math
import sys
import threading
import time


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
        # a generation's first chunk in this job holds its compile, a resumed one's too (chunk > 1)
        (self.openings if self.chunk == 0 else self.steady).append(t - self._last)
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
        self._reached = threading.Event()  # the run met a boundary since the request: it is stopping there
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

    def reached(self) -> bool:
        """Whether the run met a boundary after the request (and so stops there by itself: a
        thread must not end the process then, and no line but the run's own last one is due)."""
        return self._reached.is_set()

    def boundary(self, generation: int, chunk: int = 0, chunks: int = 0) -> bool:
        """Where ``evolution.run`` can stop: before generation ``generation`` (``chunk`` 0) or after
        its evaluation chunk ``chunk`` of ``chunks``. Returns whether to stop there."""
        if self.budget is not None:
            over = (self.budget.begin(generation) if chunk == 0 else
                    self.budget.chunk_done(generation, chunk, chunks))
            if over and not self.requested():
                self.by_budget = True
                self.request()
        if self.requested():
            self._reached.set()
        return self.requested()

    @contextlib.contextmanager
    def writing(self):
        with self.lock:
            yield


def writes_run_dir() -> bool:
    """Whether this process writes the run directory (process 0 of a multi-host run)."""
    jax = sys.modules.get("jax")
    return jax is None or jax.process_index() == 0
