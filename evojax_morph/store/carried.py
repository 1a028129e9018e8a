"""What a generation carries into the next beside its genomes: the training rows the kept
survivors continue from (``survivors_genGGG.npz``) and the agents the children inherit
(``inherit_genGGG.npz``; paths in ``rundir.py``). One file holds ``{row: pytree}`` with every
row's leaves stored flat as ``"ROW/LEAF"``; the reader gives the tree structure back."""

from __future__ import annotations

import numpy as np

from evojax_morph import files


def write_rows(path: str, rows: dict) -> None:
    """``{row index: pytree}`` written atomically to the .npz at ``path``."""
    import jax

    files.write_npz(path, {f"{i}/{k}": leaf for i, tree in rows.items() for k, leaf in enumerate(jax.tree.leaves(tree))})


def read_rows(path: str, treedef) -> dict:
    """What :func:`write_rows` wrote, each row rebuilt in ``treedef`` (``jax.tree.structure``
    of one row)."""
    import jax

    with np.load(path, allow_pickle=False) as z:
        index = sorted({int(name.split("/")[0]) for name in z.files})
        n = treedef.num_leaves
        return {i: jax.tree.unflatten(treedef, [z[f"{i}/{k}"] for k in range(n)]) for i in index}
