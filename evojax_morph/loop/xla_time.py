"""Where the time before a generation's first evaluation chunk goes: JAX tracing the programs,
XLA compiling them, or loading them from the persistent compilation cache
(``cli/xla_cache.py``), read off ``jax.monitoring``'s events, so that the progress says which:
with a warm cache a run does not compile, yet tracing the MJX programs still takes seconds.

    watch = Watch.installed()      # once per process (JAX's listeners cannot be taken back one by one)
    before = watch.totals()
    ...                            # the first chunk: trace, compile or load, run
    watch.totals().since(before).words()   # "tracing 12 s, 2 programs loaded from the XLA cache (0.4 s)"
"""

from __future__ import annotations

import dataclasses
import os
import sys
import threading
import time

TRACE = "/jax/core/compile/jaxpr_trace_duration"
COMPILE = "/jax/core/compile/backend_compile_duration"  # a program's compile, or its load from the cache
HIT = "/jax/compilation_cache/cache_hits"
LOAD_S = "/jax/compilation_cache/cache_retrieval_time_sec"


@dataclasses.dataclass(frozen=True)
class Totals:
    """Seconds and programs since the watch was installed; spans are merged where they nest
    (a jit traced inside another's tracing counts once)."""

    tracing_s: float = 0.0  # a span still open counts up to now
    compile_s: float = 0.0  # XLA compiling, the cache's loads taken out
    compiled: int = 0  # compiles ended (XLA's, not the cache's loads)
    loaded: int = 0  # programs the persistent cache had
    loading_s: float = 0.0
    busy: str = ""  # under way now: "compiling" or "tracing" ('' for neither)

    def since(self, before: "Totals") -> "Totals":
        numbers = [a - b for a, b in zip(dataclasses.astuple(self)[:-1], dataclasses.astuple(before)[:-1])]
        return Totals(*numbers, busy=self.busy)

    def words(self) -> str:
        """``tracing 12 s, compiling 2 programs 25 s (one still compiling), 3 programs loaded from
        the XLA cache (0.4 s)``; '' when nothing was traced, compiled or loaded."""
        parts = []
        if self.tracing_s >= 0.5:
            parts.append(f"tracing {self.tracing_s:.0f} s" + (" (one still tracing)" if self.busy == "tracing" else ""))
        if self.compiled or self.busy == "compiling":
            n = self.compiled + (self.busy == "compiling")
            parts.append(f"compiling {_programs(n)} {self.compile_s:.0f} s"
                         + (" (one still compiling)" if self.busy == "compiling" else ""))
        if self.loaded:
            parts.append(f"{_programs(self.loaded)} loaded from the XLA cache ({self.loading_s:.1f} s)")
        return ", ".join(parts)


def cache_has_programs() -> bool:
    """Whether JAX's persistent cache is on and holds programs (of this run's or others': which,
    JAX knows only once it has traced one), so that "compiling" may not be what happens. False
    while JAX is not imported."""
    jax = sys.modules.get("jax")
    if jax is None or not jax.config.jax_enable_compilation_cache:
        return False
    folder = jax.config.jax_compilation_cache_dir
    if not folder or not os.path.isdir(folder):
        return False
    with os.scandir(folder) as entries:
        return any(True for _ in entries)


def watch() -> "Watch | None":
    """The process's :class:`Watch`, or None while JAX is not imported (nothing can compile)."""
    return Watch.installed() if "jax" in sys.modules else None


def _programs(n: int) -> str:
    return f"{n} program{'s' if n != 1 else ''}"


def _union(spans: list[tuple[float, float]]) -> float:
    """Seconds covered by (start, end) spans that may nest or overlap."""
    total, end = 0.0, float("-inf")
    for a, b in sorted(spans):
        if b > end:
            total += b - max(a, end)
            end = b
    return total


class Watch:
    """Listens to JAX's compile events (installed once per process, by :meth:`installed`)."""

    _one = None
    _guard = threading.Lock()

    def __init__(self):
        self._lock = threading.Lock()
        self._trace, self._compile = [], []  # (start, end) spans
        self._open = {TRACE: [], COMPILE: []}  # the starts of spans not ended yet (JAX says a start as a scalar)
        self._hits, self._load_s = 0, 0.0

    @classmethod
    def installed(cls) -> "Watch":
        """The process's watch, its listeners registered on first use (imports JAX)."""
        with cls._guard:
            if cls._one is None:
                from jax import monitoring

                watch = cls()
                monitoring.register_event_time_span_listener(watch._span)
                monitoring.register_event_listener(watch._event)
                monitoring.register_event_duration_secs_listener(watch._duration)
                monitoring.register_scalar_listener(watch._start)
                cls._one = watch
            return cls._one

    def _start(self, event: str, value: float, **_) -> None:
        if event in self._open:
            with self._lock:
                self._open[event].append(value)

    def _span(self, event: str, start: float, end: float, **_) -> None:
        spans = {TRACE: self._trace, COMPILE: self._compile}.get(event)
        if spans is not None:
            with self._lock:
                spans.append((start, end))
                if start in self._open[event]:
                    self._open[event].remove(start)

    def _event(self, event: str, **_) -> None:
        if event == HIT:
            with self._lock:
                self._hits += 1

    def _duration(self, event: str, seconds: float, **_) -> None:
        if event == LOAD_S:
            with self._lock:
                self._load_s += seconds

    def totals(self) -> Totals:
        now = time.time()  # JAX's spans are time.time()'s
        with self._lock:
            compiled = max(0, len(self._compile) - self._hits)
            trace = self._trace + [(t, now) for t in self._open[TRACE]]
            compile_ = self._compile + [(t, now) for t in self._open[COMPILE]]
            busy = "compiling" if self._open[COMPILE] else "tracing" if self._open[TRACE] else ""
            return Totals(_union(trace), max(0.0, _union(compile_) - self._load_s), compiled, self._hits,
                          self._load_s, busy)
