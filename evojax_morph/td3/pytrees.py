"""A pytree's leaves named by their '/'-joined key paths (``actor_params/params/mlp/...``):
the names of a generation's ``actors.npz`` (``store/generation.py``) and of the leaves
``remap.Remap`` moves. JAX is imported when a tree is walked, so the run store's readers
(and the command lines that use them) import none.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def flatten_with_paths(tree) -> tuple[list[str], list[Any], Any]:
    """Leaves of a pytree with their '/'-joined key paths, and the treedef."""
    import jax

    pairs, treedef = jax.tree_util.tree_flatten_with_path(tree)
    names = ["/".join(key_str(k) for k in path) for path, _ in pairs]
    if len(set(names)) != len(names):
        raise ValueError("actor params: two leaves flatten to the same path")
    return names, [leaf for _, leaf in pairs], treedef


def flat_arrays(tree) -> dict:
    """{'/'-joined key path: numpy array} of a pytree's leaves, the names actors.npz uses."""
    names, leaves, _ = flatten_with_paths(tree)
    return {n: np.asarray(v) for n, v in zip(names, leaves)}


def key_str(k) -> str:
    """One step of a key path as text: a dict key, a sequence index or an attribute name."""
    import jax

    tu = jax.tree_util
    if isinstance(k, tu.DictKey):
        return str(k.key)
    if isinstance(k, tu.SequenceKey):
        return str(k.idx)
    if isinstance(k, tu.GetAttrKey):
        return k.name
    if isinstance(k, tu.FlattenedIndexKey):
        return str(k.key)
    return str(k)
