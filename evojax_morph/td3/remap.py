"""Moving a trained agent (and its replay) from one template's layout into a grown one's.

A grown template (``body.template.grow``) keeps every observation entry and action slot of
the old one, at new positions (:class:`Remap`, read off the task's observation labels); the
new entries belong to parts a body of the old template does not have, which its masks keep
at exactly 0. So an agent moves over exactly: the first-layer rows (actor and critics) and
output columns (actor) of the new entries are zero, the Adam moments likewise, the stored
replay observations and actions are scattered into the new layout, and the policy computes
the same function (``tests/test_template.py``); the observation statistics of ``td3.obs_norm``
(``AgentState.obs_stats``) move with their entries. Arrays are numpy; a pytree is walked with
``jax.tree_util``.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from evojax_morph import tasks
from evojax_morph.body.template import TemplateSpec
from evojax_morph.tasks.base import slot_labels
from evojax_morph.td3.pytrees import key_str


@dataclass(frozen=True)
class Remap:
    """Where every observation entry and action slot of an ``old`` template's layout sits in
    a ``new`` one that covers it: ``obs`` (old obs,) and ``act`` (old slots,) positions."""

    old: TemplateSpec
    new: TemplateSpec
    obs: np.ndarray
    obs_size: int
    act: np.ndarray
    act_size: int

    @classmethod
    def between(cls, env_cfg, old: TemplateSpec, new: TemplateSpec) -> "Remap":
        """The maps for ``env_cfg``'s task (its observation layout, ``Task.observation_labels``)."""
        if not new.covers(old):
            raise ValueError(f"template {new} does not hold {old}: a template never shrinks")
        task = tasks.get(env_cfg.task)
        return cls(old, new, _positions(task.observation_labels(env_cfg, old), task.observation_labels(env_cfg, new)),
                   task.observation_size(env_cfg, new),
                   _positions(slot_labels(old), slot_labels(new)), new.slots)

    # -- arrays -------------------------------------------------------------------------------

    def obs_array(self, x, axis: int = -1) -> np.ndarray:
        """``x`` with its old observation axis scattered into the new layout (zeros elsewhere)."""
        return _scatter(x, self.obs, self.obs_size, axis)

    def act_array(self, x, axis: int = -1) -> np.ndarray:
        return _scatter(x, self.act, self.act_size, axis)

    def critic_input_array(self, x, axis: int = -2) -> np.ndarray:
        """A critic's first-layer kernel: its input is (obs, action) concatenated."""
        idx = np.concatenate([self.obs, self.obs_size + self.act])
        return _scatter(x, idx, self.obs_size + self.act_size, axis)

    def leaf(self, path: str, x):
        """One leaf of an actor's, critic's, optimiser's or replay buffer's pytree, named by
        its '/'-joined key path (``pytrees.flat_arrays``' names): the layers that read the
        observation or the action are remapped, everything else is returned as it is."""
        parts = path.split("/")
        critic = "ensemble" in parts or any("critic" in p for p in parts)
        if parts[-2:] == ["hidden_0", "kernel"]:
            return self.critic_input_array(x) if critic else self.obs_array(x, axis=-2)
        if parts[-2:] in (["out", "kernel"], ["out", "bias"]) and not critic:
            return self.act_array(x)
        if "obs_stats" in parts and parts[-1] in ("mean", "summed_variance", "std"):
            return self.obs_stats_array(parts[-1], x)
        if parts[-1] in ("obs", "next_obs") and "mlp" not in parts:
            return self.obs_array(x)
        if parts[-1] == "action" and "mlp" not in parts:
            return self.act_array(x)
        return x

    def obs_stats_array(self, name: str, x) -> np.ndarray:
        """A leaf of the observation statistics (td3.obs_norm): mean and summed variance 0 at the
        new entries, std 1 there, so a new entry (0 in every observation of the old body)
        normalises to 0 and the old ones as before."""
        out = self.obs_array(x)
        if name == "std":
            new = np.ones(self.obs_size, bool)
            new[self.obs] = False
            out[..., new] = 1.0
        return out

    def actor(self, flat: dict) -> dict:
        """An actor as actors.npz holds it ({param path: array})."""
        return {k: self.leaf(k, v) for k, v in flat.items()}

    def tree(self, tree):
        """A pytree (a carried row: agent, replay buffer, key) with every leaf through :meth:`leaf`."""
        return jax.tree_util.tree_map_with_path(
            lambda path, x: self.leaf("/".join(key_str(k) for k in path), x), tree)


def remap(env_cfg, old: TemplateSpec, new: TemplateSpec) -> Remap | None:
    """The :class:`Remap` from ``old`` to ``new``, None when they are the same template."""
    return None if old == new else Remap.between(env_cfg, old, new)


def _positions(old: list, new: list) -> np.ndarray:
    where = {label: k for k, label in enumerate(new)}
    if len(where) != len(new):
        raise ValueError("layout labels are not unique")
    try:
        return np.array([where[label] for label in old], np.int64)
    except KeyError as e:
        raise ValueError(f"layout entry {e.args[0]!r} of the old template is not in the new one") from None


def _scatter(x, idx: np.ndarray, size: int, axis: int) -> np.ndarray:
    x = np.asarray(x)
    axis = axis % x.ndim
    if x.shape[axis] != len(idx):
        raise ValueError(f"remap: axis {axis} of an array of shape {x.shape} has {x.shape[axis]} entries, "
                         f"the old layout {len(idx)}")
    shape = list(x.shape)
    shape[axis] = size
    out = np.zeros(shape, x.dtype)
    index = [slice(None)] * x.ndim
    index[axis] = idx
    out[tuple(index)] = x
    return out
