"""A saved policy replayed on the CPU: the actor rebuilt from ``actors.npz`` and run as a
numpy function (:class:`SavedActor`), and the replay check against the batch's evaluation
(:class:`ReplayCheck`, the one rule and wording ``render``, ``report`` and the notebook show).
JAX is imported when an actor is built, not with the module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from evojax_morph import tasks
from evojax_morph.tasks.base import template_of


@dataclass(frozen=True)
class ReplayCheck:
    """The CPU replay of a saved policy against the batch's evaluation of it: the one rule
    and the one wording of the replay check, for ``render``, ``report`` and the notebook.

    ``cpu_returns``: the replayed episodes' returns (``render_individual``: as many as the
    run's ``td3.eval_episodes`` by default, reset noise from ``numpy.random.default_rng(seed)``);
    ``batch_return``: the individual's latest evaluation in curves.csv (None: none there).
    They agree when ``|R_cpu - R_batch| <= max(0.1 |R_batch|, 10)``."""

    cpu_returns: tuple[float, ...]
    batch_return: float | None
    batch_env_steps: float | None = None

    @property
    def cpu_return(self) -> float:
        """The mean over the replayed episodes."""
        return float(np.mean(self.cpu_returns))

    @property
    def allowed(self) -> float | None:
        return None if self.agree is None else tolerance(self.batch_return)

    @property
    def agree(self) -> bool | None:
        """None when there is no (finite) batch evaluation to compare with."""
        if self.batch_return is None or not np.isfinite(self.batch_return):
            return None
        return agrees(self.cpu_return, self.batch_return)

    def line(self) -> str:
        """``replayed return R_cpu (...) vs batch evaluation R_batch (...); agree: yes|no|n/a (...)``."""
        n = len(self.cpu_returns)
        replayed = f"replayed return {self.cpu_return:.1f} (CPU MuJoCo, {'mean of ' if n > 1 else ''}{n} " \
                   f"episode{'s' if n > 1 else ''})"
        if self.agree is None:
            return f"{replayed} vs batch evaluation n/a (none in curves.csv); agree: n/a"
        at = "" if self.batch_env_steps is None else f", at {self.batch_env_steps:,.0f} env steps"
        diff = abs(self.cpu_return - self.batch_return)
        verdict = (f"agree: yes (difference {diff:.1f}, within the {self.allowed:.1f} allowed)" if self.agree else
                   f"agree: no (difference {diff:.1f}, more than the {self.allowed:.1f} allowed)")
        return f"{replayed} vs batch evaluation {self.batch_return:.1f} (its latest{at}); {verdict}"

    def mismatch(self) -> str:
        """The disagreement in one line ('' when the returns agree or there is nothing to compare)."""
        if self.agree is not False:
            return ""
        return (f"the CPU replay's return {self.cpu_return:.1f} and the batch's evaluation return "
                f"{self.batch_return:.1f} disagree (difference {abs(self.cpu_return - self.batch_return):.1f}, "
                f"more than the {self.allowed:.1f} allowed)")


def tolerance(batch_return: float) -> float:
    """How far the CPU replay's return may be from the batch's: max(0.1 |R_batch|, 10)."""
    return max(0.1 * abs(batch_return), 10.0)


def agrees(cpu_return: float, batch_return: float) -> bool:
    """|R_cpu - R_batch| <= max(0.1 |R_batch|, 10)."""
    return bool(abs(cpu_return - batch_return) <= tolerance(batch_return))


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

    def policy(self, params, mask: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """obs (obs,) -> action (slots,) numpy: the deterministic actor with ``params``, run on
        the CPU; a non-finite action is replaced by 0 (as the batched evaluation does)."""
        import jax

        cpu = jax.devices("cpu")[0]
        params = jax.device_put(params, cpu)
        mask = jax.device_put(np.asarray(mask, np.float32), cpu)
        apply = jax.jit(lambda p, m, o: self.actor.apply(p, o, m))

        def policy(obs: np.ndarray) -> np.ndarray:
            a = np.asarray(apply(params, mask, jax.device_put(np.asarray(obs, np.float32), cpu)))
            return np.where(np.isfinite(a), a, 0.0)

        return policy
