"""Files every layer writes: atomically, and only where they can be written.

:func:`atomic_write` is the package's one write of a file (a run directory's, a genome's, an
MJCF, a report): a temporary file beside it, fsynced, renamed over it, so that a reader, a
crash or a full disk sees the old file or the new one, never a part of one
(:func:`write_json`, :func:`write_npz` on top of it). :func:`check_output_dir` and
:func:`check_output_file` say before any work whether an output can be written, without
leaving anything behind (:class:`OutputError`, one line). Imports nothing of the package.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import io
import json
import os
import re
import tempfile
from typing import Any

import numpy as np


# ---------------------------------------------------------------------------------------
# Writing: one atomic routine for every file


TEMP_RE = re.compile(r"^\..+\.\d+-[0-9a-f]{8}\.tmp$")  # the names temp_path gives


def temp_path(path: str) -> str:
    """A fresh temporary name beside ``path`` (``.NAME.PID-RANDOM.tmp``): where a write goes
    before it is renamed over ``path``; :data:`TEMP_RE` tells such leftovers apart."""
    directory, name = os.path.split(path)
    return os.path.join(directory or ".", f".{name}.{os.getpid()}-{os.urandom(4).hex()}.tmp")


def atomic_write(path: str | os.PathLike, data: bytes | str) -> str:
    """Replace ``path`` with ``data`` (str: UTF-8) so that nothing ever sees a part of it.

    The data goes to a temporary file in the same directory (a rename is atomic only within
    one filesystem), is fsynced, renamed over ``path``, and the directory is fsynced so the
    rename itself survives a power cut. On any failure (a full disk, Ctrl-C) the temporary
    file is removed, ``path`` keeps its old content, and the error is raised with the path.
    Returns ``path``."""
    path = os.fspath(path)
    directory = os.path.dirname(path) or "."
    tmp = temp_path(path)
    data = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        try:
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError) and e.filename is None:
            raise OSError(e.errno, e.strerror, path) from None
        raise
    fsync_dir(directory)
    return path


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def fsync_dir(directory: str) -> None:
    """fsync a directory, so that a rename in it survives a power cut."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError as e:  # some filesystems cannot fsync a directory; the rename is done anyway
        if e.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):
            raise
    finally:
        os.close(fd)


def write_json(path: str | os.PathLike, obj: Any, allow_nan: bool = False) -> str:
    """``obj`` (dataclasses as dicts of their fields) as indented JSON, atomically;
    ``allow_nan``: NaN and infinities as JavaScript's literals, which Python's json reads."""
    return atomic_write(path, json.dumps(jsonable(obj), indent=1, allow_nan=allow_nan) + "\n")


def write_npz(path: str | os.PathLike, arrays: dict) -> str:
    """Plain arrays as ``numpy.savez`` (read back with ``allow_pickle=False``), atomically."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write(path, buf.getvalue())


def jsonable(obj: Any) -> Any:
    """``obj`` with dataclasses as dicts of their fields, tuples as lists and numpy scalars as
    numbers: what ``json.dumps`` takes."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


# ---------------------------------------------------------------------------------------
# Whether an output can be written, asked before any work


class OutputError(Exception):
    """An output (a file or a directory) cannot be written; the message names it (one line)."""


def _probe(directory: str) -> str | None:
    """Why nothing can be created in the existing ``directory`` (None: it can). A real try,
    undone at once: os.access says yes to root even where the kernel refuses (/proc, a
    read-only mount)."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".write-check-", dir=directory))
    except OSError as e:
        return e.strerror or type(e).__name__
    return None


def missing_dirs(path: str | os.PathLike) -> list[str]:
    """The directories ``os.makedirs(path)`` would create, outermost first (so that a failed
    command can remove exactly those). The path is walked as the kernel walks it, not
    normalised: in ``DIR/missing/../x`` the ``..`` follows a folder that is not there yet."""
    path = os.fspath(path).rstrip(os.sep) or os.sep
    path, out = (path if os.path.isabs(path) else os.path.join(os.getcwd(), path)), []
    while not os.path.lexists(path):
        out.append(path)
        path = os.path.dirname(path)
    return out[::-1]


def _dir_problem(path: str) -> str | None:
    """Why no file can be written in directory ``path`` once it and its missing parents are
    created (a clause: "cannot be created in /proc (...)"), or None."""
    if os.path.lexists(path):
        if not os.path.isdir(path):
            return "exists and is not a directory"
        why = _probe(path)
        return f"cannot be written ({why})" if why else None
    missing = missing_dirs(path)
    through = [d for d in missing if os.path.basename(d) == os.pardir]
    if through:  # which folder it means depends on one that does not exist yet: ask for a plain path
        return (f"is not a plain path: '..' follows {os.path.dirname(through[0])}, which does not exist "
                "(give the path without it)")
    parent = os.path.dirname(missing[0])
    if not os.path.isdir(parent):
        return f"cannot be created ({parent} is not a directory)"
    why = _probe(parent)
    return f"cannot be created in {parent} ({why})" if why else None


def check_output_dir(path: str | os.PathLike, what: str = "output directory") -> None:
    """Raise OutputError unless files can be written in directory ``path``, creating it and
    its missing parents first if need be. Creates nothing that stays."""
    path = os.fspath(path)
    problem = _dir_problem(path)
    if problem:
        raise OutputError(f"{path}: the {what} {problem}")


def check_output_file(path: str | os.PathLike, what: str = "output file") -> None:
    """Raise OutputError unless file ``path`` can be written (its missing folders created):
    not a directory, in a folder that is or can be made writable. Creates nothing that stays."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise OutputError(f"{path}: the {what} is a directory (give a file's name)")
    folder = os.path.dirname(os.path.abspath(path))
    problem = _dir_problem(folder)
    if problem:
        raise OutputError(f"{path}: the {what} cannot be written: its folder {folder} {problem}")
