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
from evojax_morph.fields import check_fields, setting

STORAGE_DTYPES = ("float32", "bfloat16")
MATMUL_PRECISIONS = ("default", "high", "highest")
CRITICS = ("mse", "c51")
ACTOR_QS = ("q1", "min", "mean")
FAN_INS = ("body", "template")
ACTIVATIONS = ("relu", "tanh", "elu", "gelu", "silu")


@dataclass(frozen=True)
class TD3Config:
    """Every TD3 setting. Defaults follow Fujimoto's reference implementation.

    Each field's description and bounds are beside it (``fields.setting``; ``--help-all``
    prints them). Env steps are transitions of one env; a vector step is ``num_envs`` of them.
    No gradient update happens until more than ``warmup_steps`` transitions were collected;
    batches are sampled uniformly with replacement; rewards and flags are stored as
    float32/bool whatever ``storage_dtype`` says.

    A body's fitness is read off its evaluations by a selection rule, not a learner
    setting: ``run.fitness`` (``td3/fitness.py``; once ``td3.fitness`` and
    ``td3.fitness_k``, which config files may still hold, see ``config.RETIRED``).
    """

    warmup_steps: int = setting(25_000, "env steps of uniform random actions before learning starts", ge=0)
    expl_noise: float = setting(0.1, "std of the Gaussian exploration noise (actions are in [-1, 1])", ge=0)
    batch_size: int = setting(256, "transitions per gradient update", ge=1)
    discount: float = setting(0.99, "TD discount", ge=0, le=1)
    tau: float = setting(0.005, "Polyak rate of the target networks", gt=0, le=1)
    policy_noise: float = setting(0.2, "std of the target policy smoothing noise", ge=0)
    noise_clip: float = setting(0.5, "target policy smoothing noise is clipped to +-this", ge=0)
    policy_delay: int = setting(2, "the actor and the targets update on every this-th critic update", ge=1)
    hidden: tuple[int, ...] = setting((256, 256), "hidden layer widths of the actor and the critics", ge=1,
                                      nonempty=True)
    critic_hidden: Optional[tuple[int, ...]] = setting(None, "hidden layer widths of the critics alone (FastTD3's: "
                                                             "[1024,512,256]); null = td3.hidden", ge=1, nonempty=True)
    critic_layer_norm: bool = setting(False, "LayerNorm before each hidden activation of the critics (FastTD3, "
                                             "CrossQ); false = Fujimoto's plain MLP")
    activation: str = setting("relu", "hidden activation of the actor and the critics (the actor's output is tanh)",
                              choices=ACTIVATIONS)
    actor_lr: float = setting(3e-4, "Adam learning rate of the actor", gt=0)
    critic_lr: float = setting(3e-4, "Adam learning rate of the critics", gt=0)
    max_grad_norm: Optional[float] = setting(None, "global-norm gradient clipping; null = off, as the reference",
                                             gt=0)
    buffer_size: int = setting(1_000_000, "replay capacity in transitions, per body", ge=1)
    storage_dtype: str = setting("float32", "dtype of stored observations and actions", choices=STORAGE_DTYPES)
    num_envs: int = setting(1, "parallel envs per body", ge=1)
    updates_per_env_step: float = setting(1.0, "gradient updates per env step: int(num_envs x this) per vector "
                                               "step, at least 1", gt=0)
    # ---- the massively-parallel recipe's options (FastTD3, PQL; each off by default) ------
    obs_norm: bool = setting(False, "normalise observations by running mean and std per body (Brax's "
                                    "running_statistics), updated from every vector step's training "
                                    "observations, applied to acting and to every sampled batch")
    n_step: int = setting(1, "n-step TD returns: each stored transition sums up to this many rewards of one env "
                             "(fewer where its episode ends; a time limit still bootstraps); 1 = Fujimoto's",
                          ge=1, le=64)
    expl_noise_range: Optional[tuple[float, float]] = setting(
        None, "per-env exploration std drawn uniformly from [lo, hi] at each episode's start (FastTD3: "
              "[0.001, 0.4]); null = td3.expl_noise for every env", ge=0)
    matmul_precision: str = setting("default", "precision of float32 matmuls inside the learner's programs "
                                               "(jax.default_matmul_precision): default = TF32 on an H100, "
                                               "highest = full float32", choices=MATMUL_PRECISIONS)
    compute_dtype: str = setting("float32", "dtype the networks compute in (parameters, optimiser states, losses and "
                                            "targets stay float32): bfloat16 = mixed precision, as FastTD3's amp "
                                            "(less memory traffic per update; not yet timed on a GPU)",
                                 choices=STORAGE_DTYPES)
    critic: str = setting("mse", "the twin critics: mse = Fujimoto's scalar Q regressed on the TD target; c51 = "
                                 "distributional (FastTD3): td3.num_atoms probabilities over [v_min, v_max], "
                                 "cross-entropy against the projected target distribution of the target critic "
                                 "with the lower value", choices=CRITICS)
    v_min: Optional[float] = setting(None, "c51: the support's lowest value (values are clipped into the "
                                           "support); null = -td3.reward_bound / (1 - discount)")
    v_max: Optional[float] = setting(None, "c51: the support's highest value; null = td3.reward_bound / "
                                           "(1 - discount)")
    reward_bound: float = setting(10.0, "c51, where v_min or v_max is null: a bound on the task's reward per step, "
                                        "which sets the support symmetric about 0 (an untrained critic's value is "
                                        "0, as a scalar critic's): 10 at discount 0.99 gives [-1000, 1000], over "
                                        "an Ant's ~500 at ~5 a step (walk-ant-v4) and its ~6 a step at 6000",
                                  gt=0)
    num_atoms: int = setting(101, "c51: atoms of the support (FastTD3: 101)", ge=2)
    c51_peak: Optional[float] = setting(1.0, "c51: the critics' output layer drawn with zero weights and biases "
                                             "-|z| / (this x atom spacing), so each untrained critic is a narrow "
                                             "distribution about the value 0, flat in the action; null = PyTorch's "
                                             "default init (FastTD3's: near uniform over the whole support, whose "
                                             "value learns an action's reward slowly: the Ant's actor saturated)",
                                        gt=0)
    actor_q: str = setting("q1", "what the actor ascends: q1 = Q1 alone (Fujimoto's); min = min(Q1, Q2) "
                                 "(FastTD3's, with clipped double-Q: the same pessimistic estimate the "
                                 "critics' target takes); mean = (Q1 + Q2) / 2 (FastTD3 without clipped "
                                 "double-Q). c51: of the expected values", choices=ACTOR_QS)
    weight_decay: float = setting(0.0, "decoupled weight decay of the actor's and the critics' optimisers "
                                       "(optax.adamw, every parameter, as torch's AdamW; FastTD3: 0.1); 0 = "
                                       "plain Adam, Fujimoto's", ge=0)
    actor_out_scale: Optional[float] = setting(None, "the actor's last layer drawn as N(0, this^2) with zero "
                                                     "biases (FastTD3: 0.01, so the first actions are near 0); "
                                                     "null = PyTorch's default init, Fujimoto's", gt=0)
    init_fan_in: str = setting("body", "the first layers' init bound 1/sqrt(fan_in) (PyTorch's): body = the body's "
                                       "real observations (and actions, for the critics), so it starts as in its "
                                       "own template whatever its cohort's; template = the padded width (the Ant "
                                       "in the paper cohort's 5 x 4 then starts 2.7x smaller)", choices=FAN_INS)
    eval_every: int = setting(5_000, "env steps between evaluations (one evaluation chunk; Ctrl-C stops between "
                                     "chunks)", ge=1)
    eval_episodes: int = setting(10, "deterministic episodes per evaluation, run in parallel", ge=1)
    eval_lanes: bool = setting(False, "evaluations ride along training: each runs its episodes as extra envs of the "
                                      "training chunk's own env steps, on a frozen copy of the actor taken where the "
                                      "sequential evaluation would run (same copy, episodes and seed, so the same "
                                      "returns); false = each evaluation after its chunk, step after step")
    eval_seed: Optional[int] = setting(100, "every evaluation resets its envs from this seed; null = a fixed per-"
                                            "body key", ge=0)
    history_length: int = setting(256, "evaluations kept per body (the running max is exact regardless)", ge=1)

    def __post_init__(self):
        check_fields(self, "td3")
        if self.updates_per_vector_step < 1:
            raise ConfigError("td3.updates_per_env_step", f"int(num_envs={self.num_envs} × updates_per_env_step) must "
                                                          f"be >= 1 (at least one update per vector step), got "
                                                          f"{self.updates_per_env_step!r}")
        if self.expl_noise_range is not None and self.expl_noise_range[0] > self.expl_noise_range[1]:
            raise ConfigError("td3.expl_noise_range", f"must be [lo, hi] with lo <= hi, got "
                                                      f"{list(self.expl_noise_range)!r}")
        if self.critic == "c51":
            self._check_support()
        if self.buffer_size < self.num_envs:
            raise ConfigError("td3.buffer_size", f"must be >= num_envs ({self.num_envs}), got {self.buffer_size!r}")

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
    def critic_outputs(self) -> int:
        """Outputs of each critic: 1 (a value) or, c51, num_atoms (logits over the support)."""
        return self.num_atoms if self.critic == "c51" else 1

    @property
    def support_range(self) -> tuple[float, float]:
        """c51's (v_min, v_max): each as set, or where null ∓``reward_bound / (1 - discount)``."""
        bound = self.reward_bound / (1.0 - self.discount) if self.discount < 1 else float("inf")
        return (-bound if self.v_min is None else self.v_min, bound if self.v_max is None else self.v_max)

    def _check_support(self):
        lo, hi = self.support_range
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ConfigError("td3.v_max", "c51 at discount 1 needs td3.v_min and td3.v_max set (the default "
                                           "support is td3.reward_bound / (1 - discount))")
        if lo >= hi:
            raise ConfigError("td3.v_max", f"must be above td3.v_min ({lo!r}), got {hi!r}")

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

    @classmethod
    def parallel(cls, **overrides) -> "TD3Config":
        """The massively-parallel off-policy recipe (FastTD3, Seo et al. 2025; PQL) for a few
        bodies trained fast on one GPU: 1024 envs per body, 2 updates of batch 32768 per vector
        step, tau 0.1, observation normalisation, 3-step returns, per-env exploration std drawn
        from [0.001, 0.4] at each episode's start, FastTD3's critic (1024-512-256) and actor
        (512-256-128) widths, a replay of 10,240 transitions per env (FastTD3's per-env capacity,
        bfloat16; the oldest are overwritten) and evaluations in lanes. Warm-up: 10 vector steps
        of random actions (FastTD3's ``learning_starts``). Fujimoto's target smoothing (0.2, clip
        0.5) and policy delay 2 stay. The updates, replay, warm-up and evaluation interval are
        per vector step and per env: an override of ``num_envs`` here (as ``parity.py --set
        td3.num_envs=N`` gives it) scales them with it. Any field can be overridden."""
        envs = overrides.get("num_envs", 1024)
        base = dict(
            num_envs=envs,
            batch_size=32768,
            updates_per_env_step=2 / envs,  # 2 updates per vector step
            tau=0.1,
            buffer_size=envs * 10_240,
            storage_dtype="bfloat16",
            warmup_steps=10 * envs,
            obs_norm=True,
            n_step=3,
            expl_noise_range=(0.001, 0.4),
            hidden=(512, 256, 128),
            critic_hidden=(1024, 512, 256),
            eval_every=100 * envs,
            eval_lanes=True,
        )
        base.update(overrides)
        return cls(**base)
