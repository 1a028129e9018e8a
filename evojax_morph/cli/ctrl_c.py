"""Ctrl-C and ``--max-wall`` for the train command: :class:`CtrlC`, the command line's
``evojax_morph.stop.StopRequest``, answered at once whatever XLA is doing (a thread watches the
signal; a second Ctrl-C, the grace period and the budget's watchdog end the process from it,
never while the run directory is being written)."""

from __future__ import annotations

import os
import signal
import threading
import time

from evojax_morph.cli.command import leave, say
from evojax_morph.errors import EXIT_BUDGET, EXIT_INTERRUPTED
from evojax_morph.loop.stopping import budget_reached, stopped_line
from evojax_morph.stop import Budget, StopRequest

PROG = "python -m evojax_morph.train"
STOP_GRACE_S = 5.0  # after a first Ctrl-C, the longest wait for the current evaluation chunk


class CtrlC(StopRequest):
    """Ctrl-C for the command line, whatever XLA is doing at that moment.

    Python runs a signal handler only between bytecodes of the main thread, so a
    KeyboardInterrupt waits until XLA returns (minutes while it compiles on CPU) and then
    unwinds through live JAX state; runs segfaulted or hung that way. Here the C-level
    handler writes the signal into a pipe (``signal.set_wakeup_fd``) that a thread watches,
    so the first Ctrl-C is answered at once:

    * first: the run stops after the current evaluation chunk (nothing of the unfinished
      generation is written); if no chunk ends within ``grace`` seconds (XLA compiling, a
      long chunk), the process leaves with ``os._exit(130)`` as soon as no file of the run
      directory is being written (a chunk that ended in time leaves the stop to the run,
      however long it then takes to leave: ``StopRequest.reached``);
    * second: ``os._exit(130)`` at once.

    Leaving without writing is always safe: the checkpoint is replaced atomically, and a
    generation directory counts as complete only once its ``fitness.csv`` (written last) is
    there, so an interrupted generation is continued on ``--resume`` from its paused state
    (``gen_GGG/paused.npz``, saved after the last chunk that ended) or trained again without one.

    With a budget, a watchdog thread also ends the process once the budget is spent without
    the run having stopped (a chunk or a compile longer than estimated): as the grace period
    does, as soon as no file of the run directory is being written, with the budget's exit
    code and line (:func:`budget_reached`).

    Every line that ends the run is :func:`~evojax_morph.loop.stopping.stopped_line`'s (what
    the checkpoint holds of the run's ``generations``), and :meth:`line` says it for the main
    thread too."""

    def __init__(self, run_dir: str, generations: int, grace: float = STOP_GRACE_S, budget: Budget | None = None):
        super().__init__(budget)
        self.run_dir, self.generations, self.grace = run_dir, generations, grace
        self.finished = False  # main is leaving on its own (set under self.lock)
        self._done = threading.Event()

    def install(self) -> bool:
        """Take over SIGINT (main thread only; returns whether it did). :meth:`uninstall` undoes it."""
        if threading.current_thread() is not threading.main_thread():
            return False
        r, w = os.pipe()
        os.set_blocking(w, False)
        self._previous = signal.signal(signal.SIGINT, lambda signum, frame: None)  # the watcher acts
        self._previous_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        self._fd = w
        threading.Thread(target=self._watch, args=(r,), name="ctrl-c", daemon=True).start()
        if self.budget is not None:
            threading.Thread(target=self._watchdog, name="max-wall", daemon=True).start()
        return True

    def uninstall(self) -> None:
        self._done.set()  # the watchdog ends
        if getattr(self, "_fd", None) is None:
            return
        signal.set_wakeup_fd(self._previous_fd)
        signal.signal(signal.SIGINT, self._previous)
        os.close(self._fd)  # the watcher reads end-of-file and ends
        self._fd = None

    def hint(self, max_wall: float | None = None) -> str:
        """The command that continues the run: with this job's --max-wall, or ``max_wall``."""
        if max_wall is None and self.budget is not None:
            max_wall = self.budget.seconds
        budget = "" if max_wall is None else f" --max-wall {max_wall:g}"
        return f"continue with {PROG} --resume {self.run_dir}{budget}"

    def line(self, why: str) -> str:
        """The run's last line: ``why`` it ended, what was saved and how to go on."""
        return stopped_line(self.run_dir, self.generations, why, self.hint())

    def _watchdog(self) -> None:
        if self._done.wait(max(0.0, self.budget.seconds - self.budget.used())):
            return
        with self.lock:  # never while the run directory is being written
            if self.finished or self.requested():  # leaving already, or Ctrl-C's grace period runs
                return
            self.by_budget = True
            try:
                code, line = budget_reached(self.run_dir, self.budget, self.generations, self.hint, in_chunk=True)
            except Exception as e:  # noqa: BLE001  (a full disk, say: leave all the same)
                code, line = EXIT_BUDGET, f"budget reached (--max-wall {self.budget.seconds:g} s): {e}; {self.hint()}"
            self.before_leaving()
            say(line)
            leave(code)

    def _watch(self, fd: int) -> None:
        count = 0
        while True:
            data = os.read(fd, 64)
            if not data:
                os.close(fd)
                return
            for signum in data:
                if signum != signal.SIGINT:
                    continue
                count += 1
                if count == 1:
                    self.request()
                    say(f"stopping after the current evaluation chunk (at most {self.grace:.0f} s)... "
                        "(Ctrl-C again to quit now)")
                    threading.Thread(target=self._deadline, name="ctrl-c-deadline", daemon=True).start()
                else:
                    self.before_leaving()
                    say(self.line("quitting now"))
                    leave(EXIT_INTERRUPTED)

    def _deadline(self) -> None:
        time.sleep(self.grace)
        with self.lock:  # never while the run directory is being written
            if not self.finished and not self.reached():  # a chunk ended: the run stops there itself
                self.before_leaving()
                say(self.line(f"quitting now (no evaluation chunk ended within {self.grace:.0f} s)"))
                leave(EXIT_INTERRUPTED)

