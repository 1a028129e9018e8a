"""Under impl "warp" Python's cyclic garbage collector runs only between programs
(``mjx_warp.PausedGc``): what a Warp FFI callback leaves in a reference cycle (its frame, which
on CUDA holds the wp.Stream wrapping XLA's stream) is freed where no callback is in flight.
CPU only: the "unknown stream" failure itself needs a GPU (benchmarks/gpu_results/2026-12-25-h200/warpstreams.txt)."""

import collections
import gc
import inspect
import types
import weakref

import numpy as np
import pytest

from evojax_morph.body import mjx_warp
from evojax_morph.loop import evolution


class Held:
    """Stands for the callback's wp.Stream wrapper."""


def _callback_leaving_its_frame():
    """A weakref to a local of a frame kept alive past its return, as wp.func's
    ``frame = inspect.currentframe()`` keeps its callers'."""
    held = Held()

    def decorator():
        frame = inspect.currentframe()  # the cycle: the frame holds itself
        return frame.f_back.f_locals

    decorator()
    return weakref.ref(held)


def _garbage():
    for _ in range(20):  # enough allocations for automatic collections of every generation
        [[object()] for _ in range(10_000)]


@pytest.fixture
def gc_on():
    was = gc.isenabled()
    gc.enable()
    yield
    if not was:
        gc.disable()


def test_a_paused_collector_frees_a_left_frame_only_between_programs(gc_on):
    with mjx_warp.PausedGc(True) as pause:
        assert not gc.isenabled()
        ref = _callback_leaving_its_frame()
        _garbage()
        assert ref() is not None  # no collection while programs may be in flight
        pause.between(np.zeros(1))
        assert ref() is None
    assert gc.isenabled()


def test_without_warp_the_collector_is_left_alone(gc_on, monkeypatch):
    calls = []
    monkeypatch.setattr(mjx_warp.gc, "collect", lambda *a: calls.append(a) or 0)
    with mjx_warp.PausedGc(False) as pause:
        assert gc.isenabled()
        pause.between(np.zeros(1))
    assert calls == [] and gc.isenabled()


def test_an_error_restores_the_collector_without_collecting(gc_on, monkeypatch):
    calls = []
    with pytest.raises(RuntimeError):
        with mjx_warp.PausedGc(True):
            monkeypatch.setattr(mjx_warp.gc, "collect", lambda *a: calls.append(a) or 0)
            raise RuntimeError("a program failed")
    assert gc.isenabled() and calls == []


History = collections.namedtuple("History", "count returns steps train_returns")
State = collections.namedtuple("State", "history agent")
Agent = collections.namedtuple("Agent", "actor_params obs_stats")


class FakeTrainer:
    """train_cohort's trainer, recording whether the collector ran automatically at each call."""

    cfg = types.SimpleNamespace(eval_every=10, eval_lanes=True)

    def __init__(self):
        self.enabled = []

    def place(self, tree):
        return tree

    def _state(self):
        self.enabled.append(gc.isenabled())
        h = History(np.ones(2, np.int32), np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))
        return State(h, Agent({"w": np.zeros((2, 3))}, None))

    def init(self, keys, bodies):
        return self._state()

    def step(self, state, bodies):
        return self._state(), {"env_steps": np.zeros(2), "fitness": np.zeros(2)}

    def finish(self, state, bodies):
        return self._state()

    def fitness(self, state):
        return np.zeros(2)


@pytest.mark.parametrize("warp", [True, False])
def test_train_cohort_pauses_the_collector_under_warp_only(gc_on, monkeypatch, warp):
    between = []
    monkeypatch.setattr(mjx_warp.PausedGc, "between", lambda self, out: between.append(self.on))
    trainer = FakeTrainer()
    env = types.SimpleNamespace(obs_mask=None, healthy_range=None, warp=warp)
    cohort = types.SimpleNamespace(bodies=lambda *a: "bodies", keys=lambda key: "keys", trained=[0, 1])
    rows, _ = evolution.train_cohort(trainer, env, cohort, 30, None, progress=lambda *a, **k: None)
    assert trainer.enabled == [not warp] * 5  # init, 3 chunks, finish
    assert between == [warp] * 3 and gc.isenabled() and rows.fitness.shape == (2,)


def test_warp_func_keeps_its_callers_frames_until_a_collection(gc_on):
    """The upstream behaviour PausedGc works around (warp-lang 1.18, context.py ``func``): if a
    Warp release drops the cycle, this fails and PausedGc may be needless."""
    wp = pytest.importorskip("warp")

    def factory():
        held = Held()

        @wp.func
        def left_frame_probe(x: float):  # a kernel factory's function, defined at run time
            return x

        return weakref.ref(held)

    gc.disable()
    try:
        ref = factory()
        assert ref() is not None, "wp.func no longer keeps its callers' frames"
        gc.collect()
        assert ref() is None
    finally:
        gc.enable()
