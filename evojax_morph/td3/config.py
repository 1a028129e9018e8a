"""TD3 settings: one frozen dataclass, validated on construction.

Two recipes:

* ``TD3Config()`` — faithful to Fujimoto's reference TD3 as the seed project used it
  (25k random warm-up steps, batch 256, one gradient step per env step, 256-256 ReLU,
  Adam 3e-4, 1e6 replay, policy delay 2, eval every 5k steps over 10 episodes). Use it to reproduce the paper or for a
  handful of bodies: every env step costs one full update, so learning, not physics,
  dominates (one update ≈ 0.5 GFLOP at these sizes) and a 500k-step body needs 500k
  *sequential* updates.
* ``TD3Config.fast()`` — a FastTD3-style recipe for large populations on one GPU: many
  parallel envs per body, few but large updates per vector step (here 32 envs, 2 updates
  of batch 4096 per vector step, i.e. 1/16 update per env step), faster target tracking,
  bfloat16 replay storage. The number of sequential updates per body drops ~16×, so wall
  time is bounded by the simulator's latency instead. Sample efficiency per env step is
  lower; use it when the population is large (tens to hundreds of bodies) or the budget
  is wall-clock time, not env steps.

All step counts are in *env* steps (one transition of one env). With ``num_envs`` E one
vector step is E env steps and does ``updates_per_vector_step = int(E *
updates_per_env_step)`` gradient updates (static, must be >= 1).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Optional

from evojax_morph.errors import ConfigError
from evojax_morph.fields import described

STORAGE_DTYPES = ("float32", "bfloat16")
ACTIVATIONS = ("relu", "tanh", "elu", "gelu", "silu")


def _fail(field: str, msg: str, value) -> None:
    raise ConfigError(f"td3.{field}", f"{msg}, got {value!r}")


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_num(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True)
class TD3Config:
    """Every TD3 setting. Defaults follow Fujimoto's reference implementation.

    Each field's description is beside it (``described``; ``--help-all`` prints them). Env
    steps are transitions of one env; a vector step is ``num_envs`` of them. No gradient update
    happens until more than ``warmup_steps`` transitions were collected; batches are sampled
    uniformly with replacement; rewards and flags are stored as float32/bool whatever
    ``storage_dtype`` says.

    A body's fitness is read off its evaluations by a selection rule, not a learner
    setting: ``run.fitness`` (``td3/fitness.py``; once ``td3.fitness`` and
    ``td3.fitness_k``, which config files may still hold, see ``config.RETIRED``).
    """

    warmup_steps: int = described(25_000, "env steps of uniform random actions before learning starts")
    expl_noise: float = described(0.1, "std of the Gaussian exploration noise (actions are in [-1, 1])")
    batch_size: int = described(256, "transitions per gradient update")
    discount: float = described(0.99, "TD discount")
    tau: float = described(0.005, "Polyak rate of the target networks")
    policy_noise: float = described(0.2, "std of the target policy smoothing noise")
    noise_clip: float = described(0.5, "target policy smoothing noise is clipped to +-this")
    policy_delay: int = described(2, "the actor and the targets update on every this-th critic update")
    hidden: tuple[int, ...] = described((256, 256), "hidden layer widths of the actor and the critics")
    critic_hidden: Optional[tuple[int, ...]] = described(None, "hidden layer widths of the critics alone (FastTD3's: "
                                                               "[1024,512,256]); null = td3.hidden")
    critic_layer_norm: bool = described(False, "LayerNorm before each hidden activation of the critics (FastTD3, "
                                               "CrossQ); false = Fujimoto's plain MLP")
    activation: str = described("relu", "hidden activation of the actor and the critics (the actor's output is tanh)")
    actor_lr: float = described(3e-4, "Adam learning rate of the actor")
    critic_lr: float = described(3e-4, "Adam learning rate of the critics")
    max_grad_norm: Optional[float] = described(None, "global-norm gradient clipping; null = off, as the reference")
    buffer_size: int = described(1_000_000, "replay capacity in transitions, per body")
    storage_dtype: str = described("float32", "dtype of stored observations and actions")
    num_envs: int = described(1, "parallel envs per body")
    updates_per_env_step: float = described(1.0, "gradient updates per env step: int(num_envs x this) per vector "
                                                 "step, at least 1")
    eval_every: int = described(5_000, "env steps between evaluations (one evaluation chunk; Ctrl-C stops between "
                                       "chunks)")
    eval_episodes: int = described(10, "deterministic episodes per evaluation, run in parallel")
    eval_lanes: bool = described(False, "evaluations ride along training: each runs its episodes as extra envs of the "
                                        "training chunk's own env steps, on a frozen copy of the actor taken where the "
                                        "sequential evaluation would run (same copy, episodes and seed, so the same "
                                        "returns); false = each evaluation after its chunk, step after step")
    eval_seed: Optional[int] = described(100, "every evaluation resets its envs from this seed; null = a fixed per-"
                                              "body key")
    history_length: int = described(256, "evaluations kept per body (the running max is exact regardless)")

    def __post_init__(self):
        for name in ("hidden", "critic_hidden"):  # a JSON config gives lists
            if isinstance(getattr(self, name), list):
                object.__setattr__(self, name, tuple(getattr(self, name)))
        for name in ("batch_size", "policy_delay", "buffer_size", "num_envs", "eval_every",
                     "eval_episodes", "history_length"):
            v = getattr(self, name)
            if not _is_int(v):
                _fail(name, "must be an int", v)
            if v < 1:
                _fail(name, "must be >= 1", v)
        if not _is_int(self.warmup_steps):
            _fail("warmup_steps", "must be an int", self.warmup_steps)
        if self.warmup_steps < 0:
            _fail("warmup_steps", "must be >= 0", self.warmup_steps)
        for name in ("expl_noise", "policy_noise", "noise_clip"):
            v = getattr(self, name)
            if not _is_num(v) or v < 0:
                _fail(name, "must be a finite number >= 0", v)
        if not _is_num(self.discount) or not 0 <= self.discount <= 1:
            _fail("discount", "must be in [0, 1]", self.discount)
        if not _is_num(self.tau) or not 0 < self.tau <= 1:
            _fail("tau", "must be in (0, 1]", self.tau)
        for name in ("actor_lr", "critic_lr"):
            v = getattr(self, name)
            if not _is_num(v) or v <= 0:
                _fail(name, "must be a finite number > 0", v)
        if not isinstance(self.eval_lanes, bool):
            _fail("eval_lanes", "must be true or false", self.eval_lanes)
        if self.eval_seed is not None and (not _is_int(self.eval_seed) or self.eval_seed < 0):
            _fail("eval_seed", "must be None or an int >= 0", self.eval_seed)
        if self.max_grad_norm is not None and (not _is_num(self.max_grad_norm)
                                               or self.max_grad_norm <= 0):
            _fail("max_grad_norm", "must be None or a number > 0", self.max_grad_norm)
        if (not isinstance(self.hidden, tuple) or len(self.hidden) == 0
                or not all(_is_int(h) and h >= 1 for h in self.hidden)):
            _fail("hidden", "must be a non-empty tuple of ints >= 1", self.hidden)
        if self.critic_hidden is not None and (not isinstance(self.critic_hidden, tuple) or not self.critic_hidden
                                               or not all(_is_int(h) and h >= 1 for h in self.critic_hidden)):
            _fail("critic_hidden", "must be None or a non-empty tuple of ints >= 1", self.critic_hidden)
        if not isinstance(self.critic_layer_norm, bool):
            _fail("critic_layer_norm", "must be true or false", self.critic_layer_norm)
        if self.activation not in ACTIVATIONS:
            _fail("activation", f"must be one of {ACTIVATIONS}", self.activation)
        if self.storage_dtype not in STORAGE_DTYPES:
            _fail("storage_dtype", f"must be one of {STORAGE_DTYPES}", self.storage_dtype)
        if not _is_num(self.updates_per_env_step) or self.updates_per_env_step <= 0:
            _fail("updates_per_env_step", "must be a finite number > 0",
                  self.updates_per_env_step)
        if self.updates_per_vector_step < 1:
            _fail("updates_per_env_step",
                  f"int(num_envs={self.num_envs} × updates_per_env_step) must be >= 1 "
                  f"(at least one update per vector step)", self.updates_per_env_step)
        if self.buffer_size < self.num_envs:
            _fail("buffer_size", f"must be >= num_envs ({self.num_envs})", self.buffer_size)

    # ---- derived (static) quantities -------------------------------------------------
    @property
    def updates_per_vector_step(self) -> int:
        """Gradient updates per vector step: ``int(num_envs × updates_per_env_step)``."""
        return int(self.num_envs * self.updates_per_env_step + 1e-9)

    @property
    def critic_widths(self) -> tuple[int, ...]:
        """The critics' hidden widths: ``critic_hidden``, or ``hidden`` where it is None."""
        return tuple(self.hidden if self.critic_hidden is None else self.critic_hidden)

    @property
    def vector_steps_per_eval(self) -> int:
        """Vector steps in one train chunk: ``ceil(eval_every / num_envs)``."""
        return -(-self.eval_every // self.num_envs)

    def replace(self, **changes) -> "TD3Config":
        return dataclasses.replace(self, **changes)

    @classmethod
    def fast(cls, **overrides) -> "TD3Config":
        """FastTD3-style preset for large populations (see the module docstring).

        32 envs per body, 2 updates of batch 4096 per vector step (1/16 per env step),
        tau 0.1, 500k-transition bfloat16 replay per body, evaluations in lanes (at 32 envs
        the device is latency-bound, so the lanes cost far less than an episode of steps of
        their own). Any field can be overridden.
        """
        base = dict(
            num_envs=32,
            batch_size=4096,
            updates_per_env_step=2 / 32,
            tau=0.1,
            buffer_size=500_000,
            storage_dtype="bfloat16",
            eval_lanes=True,
        )
        base.update(overrides)
        return cls(**base)
