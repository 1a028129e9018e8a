"""``RUN/max_wall.json``: the last ``--max-wall`` stop inside a generation (which generation,
the budget, how many jobs in a row stopped in it), so that a resumed job can be refused at
once when its generation cannot finish within its budget (``loop.stopping``)."""

from __future__ import annotations

import os

from evojax_morph import files
from evojax_morph.store import formats, rundir

FORMAT = "evojax-morph/max-wall@1"


def read(run_dir: str) -> dict | None:
    """The record, or None: none written, unreadable, or not one this version wrote."""
    path = rundir.run_file(run_dir, rundir.MAX_WALL)
    try:
        data = formats.read_json(path) if os.path.isfile(path) else None
    except rundir.RunDirError:
        return None  # a damaged record only costs the early refusal: the next stop rewrites it
    ok = isinstance(data, dict) and data.get("format") == FORMAT
    return data if ok and isinstance(data.get("generation"), int) and isinstance(data.get("strikes"), int) else None


def write(run_dir: str, record: dict) -> None:
    """Replace the record (atomically) with ``record``, its format added."""
    files.write_json(rundir.run_file(run_dir, rundir.MAX_WALL), {"format": FORMAT, **record})
