"""A saved policy replayed on the CPU: the actor rebuilt from ``actors.npz`` and run as a
numpy function (:class:`SavedActor`), and the replay check against the batch
(:class:`ReplayCheck`, the one rule and wording ``render``, ``report`` and the notebook show).
JAX is imported when an actor is built, not with the module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from evojax_morph import tasks
from evojax_morph.tasks.base import template_of
from evojax_morph.view.fidelity import Fidelity

LEVEL = 0.95  # how often the returns' interval holds the batch's mean when both sample one distribution


@dataclass(frozen=True)
class ReplayCheck:
    """Whether the CPU replay shows what the batch trained, in two parts, one rule and one
    wording for ``render``, ``report`` and the notebook.

    ``fidelity``: the open-loop comparison (:mod:`evojax_morph.view.fidelity`), the same
    actions in both simulators: it decides (:attr:`agree`), since it tells a wrong model or
    physics apart from chaos. ``cpu_returns``: the replayed episodes' returns (reset noise
    from ``numpy.random.default_rng(seed)``); ``batch_return``: the individual's latest
    evaluation in curves.csv, a mean of ``batch_episodes`` episodes (None: none there). A
    barely trained policy's closed-loop return is chaotic, so the returns are compared as a
    distribution: :meth:`interval` is where a mean of ``batch_episodes`` episodes drawn like
    the replayed ones falls 95% of the time; the batch's outside it is reported, not failed."""

    cpu_returns: tuple[float, ...]
    batch_return: float | None
    batch_env_steps: float | None = None
    batch_episodes: int = 1
    fidelity: Fidelity | None = None

    @property
    def cpu_return(self) -> float:
        """The mean over the replayed episodes."""
        return float(np.mean(self.cpu_returns))

    @property
    def agree(self) -> bool | None:
        """Whether both simulators step the same body the same way (None: not compared)."""
        return None if self.fidelity is None else self.fidelity.agree

    def interval(self) -> tuple[float, float] | None:
        """(low, high): where the mean of ``batch_episodes`` episodes falls with probability
        LEVEL if they come from the replayed episodes' distribution (Student's t prediction
        interval, mean ± t sd sqrt(1/k + 1/n)); None with fewer than 2 finite episodes."""
        r = np.asarray(self.cpu_returns, float)
        r = r[np.isfinite(r)]
        if len(r) < 2:
            return None
        from scipy.stats import t  # scipy comes with JAX

        half = float(t.ppf(0.5 + LEVEL / 2, len(r) - 1)) * float(np.std(r, ddof=1)) * math.sqrt(
            1 / max(self.batch_episodes, 1) + 1 / len(r))
        return float(np.mean(r)) - half, float(np.mean(r)) + half

    @property
    def consistent(self) -> bool | None:
        """Whether the batch's return lies in :meth:`interval` (None: nothing to compare)."""
        iv = self.interval()
        if iv is None or self.batch_return is None or not np.isfinite(self.batch_return):
            return None
        return bool(iv[0] <= self.batch_return <= iv[1])

    def returns_line(self) -> str:
        """``returns: CPU MuJoCo mean R over N episodes (sd S) vs batch R_b (...): inside|outside ...``."""
        r = np.asarray(self.cpu_returns, float)
        n = len(r)
        cpu = (f"returns: CPU MuJoCo {self.cpu_return:.1f}, the mean of {n} episode{'s' if n != 1 else ''}"
               + (f" (sd {np.std(r, ddof=1):.1f})" if n > 1 else ""))
        if self.batch_return is None or not np.isfinite(self.batch_return):
            return f"{cpu}; batch evaluation: none in curves.csv"
        at = "" if self.batch_env_steps is None else f", at {self.batch_env_steps:,.0f} env steps"
        k = self.batch_episodes
        batch = f"batch evaluation {self.batch_return:.1f} (its latest{at}, a mean of {k} episode{'s' if k != 1 else ''})"
        iv = self.interval()
        if iv is None:
            return f"{cpu} vs {batch}; no interval from one episode (--episodes 10 gives one)"
        where = "inside" if self.consistent else "outside"
        note = "" if self.consistent else " (closed-loop returns are chaotic: said, not failed)"
        return (f"{cpu} vs {batch}: {where} the {LEVEL:.0%} interval [{iv[0]:.1f}, {iv[1]:.1f}] of a "
                f"{k}-episode mean{note}")

    def lines(self) -> list[str]:
        """The check in words: the open loop's line (what decides), then the returns'."""
        fid = (["open loop: not compared"] if self.fidelity is None else [self.fidelity.line()])
        return [f"replay check, {fid[0]}", f"replay check, {self.returns_line()}"]

    def line(self) -> str:
        """:meth:`lines` as one line."""
        return "; ".join(self.lines())

    def mismatch(self) -> str:
        """The disagreement in one line ('' when both simulators agree or were not compared)."""
        if self.agree is not False:
            return ""
        return f"{self.fidelity.mismatch()}: the replay does not show what the batch trained"


class SavedActor:
    """The actor network of a run's bodies in one template, built once: :meth:`template` its
    params' shapes (what ``store.generation.load_actor`` rebuilds a saved actor in) and
    :meth:`policy` the saved policy as a numpy function. ``spec``: the template (a
    ``TemplateSpec``; default the full template of ``env_cfg.capacity``), whose slots are the
    actions."""

    def __init__(self, td3_cfg, env_cfg, spec=None):
        from evojax_morph.td3.networks import make_networks  # here: it imports JAX (render checks its request first)

        spec = template_of(env_cfg, spec)
        self.slots = spec.slots
        self.obs_size = tasks.get(env_cfg.task).observation_size(env_cfg, spec)
        self.actor = make_networks(td3_cfg, self.slots).actor

    def template(self):
        """Shapes of one body's actor params (``jax.eval_shape`` of ``Actor.init``)."""
        import jax
        import jax.numpy as jnp

        obs = jnp.zeros((1, self.obs_size), jnp.float32)
        return jax.eval_shape(lambda: self.actor.init(jax.random.key(0), obs, jnp.ones((self.slots,))))

    def policy(self, params, mask: np.ndarray, norm=None) -> Callable[[np.ndarray], np.ndarray]:
        """obs (obs,) -> action (slots,) numpy: the deterministic actor with ``params``, run on
        the CPU, fed (obs - mean) / std where ``norm`` = (mean, std) (td3.obs_norm's statistics,
        ``store.generation.load_obs_stats``; None: raw observations), as ``Learner.act`` feeds
        it; a non-finite action is replaced by 0 (as the batched evaluation does)."""
        import jax

        cpu = jax.devices("cpu")[0]
        params = jax.device_put(params, cpu)
        mask = jax.device_put(np.asarray(mask, np.float32), cpu)
        if norm is None:
            apply = jax.jit(lambda p, m, o: self.actor.apply(p, o, m))
        else:
            mean, std = (jax.device_put(np.asarray(x, np.float32), cpu) for x in norm)
            apply = jax.jit(lambda p, m, o: self.actor.apply(p, (o - mean) / std, m))

        def policy(obs: np.ndarray) -> np.ndarray:
            a = np.asarray(apply(params, mask, jax.device_put(np.asarray(obs, np.float32), cpu)))
            return np.where(np.isfinite(a), a, 0.0)

        return policy
