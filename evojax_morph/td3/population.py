"""The population trainer (:func:`make_population_train`): :class:`learner.Learner`'s
functions for ONE body vmapped over a population of bodies and jitted, on one device or a
mesh (``sharding.py``), and the host loop over evaluation chunks (:meth:`PopulationTrain.train`).

Shapes: every leaf of a population's state has a leading (pop,) axis but the two shared step
counters (``state.state_axes``); bodies (pop, ...); metrics (pop,) each.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp

from evojax_morph.sim.env import POPULATION
from evojax_morph.td3 import replay, sharding
from evojax_morph.td3.config import TD3Config
from evojax_morph.td3.fitness import FitnessRule
from evojax_morph.td3.learner import Learner, fitness
from evojax_morph.td3.state import TrainState, state_axes


@dataclasses.dataclass(frozen=True)
class PopulationTrain:
    """Jitted population functions from :func:`make_population_train` (P = pop size).

    init(keys (P,) or (P, 2), bodies) -> state        fresh agents + the t = 0 evaluation
    step(state, bodies) -> (state, metrics)            cfg.eval_every env steps + one eval
    finish(state, bodies) -> state                     eval_lanes: the evaluations in flight ended
    evaluate(state, bodies) -> (P,)                    mean eval (training) return per body (not recorded)
    evaluate_both(state, bodies) -> ((P,), (P,))       its training and fitness returns (not recorded)
    fitness(state) -> (P,)                             under the fitness rule (``fitness``)
    train(keys, bodies, num_evals, callback=None)      host loop: init, then num_evals steps

    With a ``mesh`` (a 1-D device mesh over axis "pop", see :mod:`evojax_morph.td3.sharding`) the
    state and bodies are split over its devices, inputs are placed there if they are not
    already, and metrics / evaluations / fitness come back replicated (readable with
    ``np.asarray`` on every host); P must then be a multiple of the device count.
    """

    cfg: TD3Config
    rule: FitnessRule
    init_fn: Callable
    step_fn: Callable
    evaluate_fn: Callable
    fitness_fn: Callable
    finish_fn: Callable
    memory_check: bool
    device_bytes: Optional[int]
    obs_size: int
    action_size: int
    mesh: Any = None

    @property
    def vector_steps_per_eval(self) -> int:
        return self.cfg.vector_steps_per_eval

    @property
    def num_devices(self) -> int:
        return 1 if self.mesh is None else int(self.mesh.size)

    def place(self, tree, what: str = "bodies"):
        """``tree`` (leading pop axis) split over the mesh; unchanged without one. Place the
        bodies once per generation, or every ``step`` re-checks them."""
        if self.mesh is None:
            return tree
        return sharding.place(tree, self.mesh, what)

    def init(self, keys, bodies) -> TrainState:
        pop = keys.shape[0]
        if self.memory_check:  # each device holds P / D bodies
            device = None if self.mesh is None else self.mesh.local_devices[0]
            replay.check_memory(pop // self.num_devices, self.obs_size, self.action_size, self.cfg,
                                self.device_bytes, device=device)
        bodies = self.place(bodies)
        state = self.init_fn(self.place(keys, "keys"), bodies)
        # with lanes the t = 0 evaluation starts with the first chunk (of the state it is given)
        return state if self.cfg.eval_lanes else self._evaluated(state, bodies)[0]

    def step(self, state, bodies):
        bodies = self.place(bodies)
        state, m = self.step_fn(state, bodies)
        if self.cfg.eval_lanes:  # m holds the latest evaluation that ended (one in flight is not yet)
            return state, m
        state, m_eval = self._evaluated(state, bodies)
        return state, {**m, **m_eval}

    def finish(self, state, bodies):
        """After the last ``step``: with ``eval_lanes``, the last evaluation run and every one in
        flight ended, so the history holds all of them (a no-op for sequential evaluations)."""
        return self.finish_fn(state, self.place(bodies)) if self.cfg.eval_lanes else state

    def evaluate(self, state, bodies):
        """(P,) each body's training return of one evaluation, not recorded (:meth:`evaluate_both`)."""
        return self.evaluate_both(state, bodies)[0]

    def evaluate_both(self, state, bodies):
        """((P,) training returns, (P,) fitness returns) of one evaluation, not recorded."""
        m = self.evaluate_fn(state, self.place(bodies))[1]
        return m["eval_return"], m["fitness_return"]

    def _evaluated(self, state, bodies):
        """One evaluation recorded in the state's history -> (state, {eval_return (training),
        fitness_return, fitness (the rule's), env_steps}: (P,) each)."""
        history, m = self.evaluate_fn(state, bodies)
        return state.replace(history=history), m

    def fitness(self, state):
        return self.fitness_fn(state)

    def train(self, keys, bodies, num_evals: int, callback: Optional[Callable] = None):
        """init + num_evals chunks; callback(i, state, metrics) after each (host side).
        -> (state, list of per-chunk metrics dicts of (P,) arrays)."""
        state = self.init(keys, bodies)
        log = []
        for i in range(num_evals):
            state, m = self.step(state, bodies)
            log.append(m)
            if callback is not None:
                callback(i, state, m)
        return self.finish(state, bodies), log


def make_population_train(env, cfg: TD3Config, *, mesh=None, donate: Optional[bool] = None,
                          memory_check: bool = True, device_bytes: Optional[int] = None,
                          fitness_rule: Optional[FitnessRule] = None) -> PopulationTrain:
    """Jitted, vmapped-over-bodies TD3 for a population, on one device or split over ``mesh``.

    One ``step`` call runs cfg.vector_steps_per_eval vector steps (E = cfg.num_envs envs
    per body) in one program, then an evaluation in another (the one ``init`` runs for
    t = 0); the host regains control only at evaluation boundaries. With a mesh each device runs the same vmapped program on its
    slice of the population (``shard_map``; no cross-device traffic but the final gather of
    the (P,) metrics). ``donate`` (default: on unless the backend is CPU) donates the state
    to ``step`` so buffers are updated in place. ``init`` runs :func:`check_memory` first
    (on one device's share) unless ``memory_check=False``. ``fitness_rule``: how the
    per-chunk ``metrics["fitness"]`` and ``fitness(state)`` read the evaluations
    (``evojax_morph.td3.fitness.FitnessRule``; default: the maximum, t = 0 included).
    """
    rule = fitness_rule or FitnessRule(warmup_steps=cfg.warmup_steps)
    if rule.warmup_steps != cfg.warmup_steps:
        raise ValueError(f"fitness rule: warmup_steps {rule.warmup_steps} is not td3.warmup_steps {cfg.warmup_steps}")
    if donate is None:
        donate = jax.default_backend() != "cpu"
    axes = state_axes()
    steps = cfg.vector_steps_per_eval

    learner = Learner(env, cfg)  # its networks, losses and updates: built once, for every program

    # Three programs, each compiling the env's step at most once: a fresh state, a training
    # chunk, an evaluation (recorded in the history). The t = 0 evaluation and every chunk's
    # share the evaluation program, instead of init and step each compiling one of their own.
    def _init(key, body):
        return learner.init(key, body)

    def _step(state, body):
        state, m = learner.train_chunk(state, body, steps)
        return state, ({**m, **_read(state)} if cfg.eval_lanes else m)

    def _evaluate(state, body):  # -> (the history with this evaluation, what the host reads)
        state, _ = learner.evaluate_and_record(state, body)
        return state.history, _read(state)

    def _read(state):  # the latest evaluation that has ended (lanes: one may be in flight)
        h = state.history
        latest = lambda x: jnp.where(h.count > 0, x[(h.count - 1) % x.shape[0]], jnp.nan)  # noqa: E731
        return {"eval_return": latest(h.train_returns), "fitness_return": latest(h.returns),
                "fitness": fitness(h, rule), "env_steps": state.env_steps}

    def _finish(state, body):
        return learner.finish_evals(state, body)

    # named, so the env may skip work no body needs (env.any_in_population: resets); traced
    # under td3.matmul_precision, so every matmul of the programs (networks and physics) has it
    at = functools.partial(_at_precision, cfg.matmul_precision)
    fns = (at(jax.vmap(_init, in_axes=(0, 0), out_axes=axes, axis_name=POPULATION)),
           at(jax.vmap(_step, in_axes=(axes, 0), out_axes=(axes, 0), axis_name=POPULATION)),
           at(jax.vmap(_evaluate, in_axes=(axes, 0), axis_name=POPULATION)),
           lambda s: fitness(s.history, rule),
           at(jax.vmap(_finish, in_axes=(axes, 0), out_axes=axes, axis_name=POPULATION)))
    if mesh is None:
        v_init, v_step, v_eval, v_fit, v_finish = fns
        donated = (0,) if donate else ()
        jitted = (jax.jit(v_init), jax.jit(v_step, donate_argnums=donated),
                  jax.jit(v_eval), jax.jit(v_fit), jax.jit(v_finish, donate_argnums=donated))
    else:
        jitted = sharding.jit_over_mesh(*fns, mesh=mesh, donate=donate)
    init_fn, step_fn, evaluate_fn, fitness_fn, finish_fn = jitted
    return PopulationTrain(cfg=cfg, rule=rule, init_fn=init_fn, step_fn=step_fn, evaluate_fn=evaluate_fn,
                           fitness_fn=fitness_fn, finish_fn=finish_fn, memory_check=memory_check,
                           device_bytes=device_bytes, obs_size=env.observation_size,
                           action_size=env.action_size, mesh=mesh)


def _at_precision(precision: str, fn: Callable) -> Callable:
    """``fn`` traced under ``jax.default_matmul_precision(precision)`` ("default": as it is)."""
    if precision == "default":
        return fn

    @functools.wraps(fn)
    def traced(*args):
        with jax.default_matmul_precision(precision):
            return fn(*args)
    return traced


def make_trainer(env, cfg: TD3Config, devices: Optional[int] = None, **kw):
    """The trainer the train command uses: ``devices`` None/0 = every visible device. One
    device gives a PopulationTrain without a mesh; more, one split over them."""
    devs = sharding.make_mesh(devices)
    return make_population_train(env, cfg, mesh=None if devs.size == 1 else devs, **kw)
