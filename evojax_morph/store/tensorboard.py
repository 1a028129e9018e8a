"""``RUN/tb/``: TensorBoard scalars, written by tensorboardX where it is installed (optional on
bare machines: ``metrics.csv`` always holds the same numbers)."""

from __future__ import annotations

from evojax_morph.store import rundir


def writer(run_dir: str):
    """A tensorboardX ``SummaryWriter`` on ``RUN/tb``, or None without tensorboardX."""
    try:
        from tensorboardX import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(rundir.run_file(run_dir, rundir.TENSORBOARD))
