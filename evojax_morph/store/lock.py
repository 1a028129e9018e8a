"""One run at a time: ``RUN/.lock``, held (flock) while a run writes its directory (or
``pack`` reads it); :func:`holder` says who holds it, :func:`in_use` the one line refusing
another.
"""

from __future__ import annotations

import contextlib
import fcntl
import os

from evojax_morph.store.rundir import LOCK, RunDirError, run_file


# ---------------------------------------------------------------------------------------
# One run at a time


@contextlib.contextmanager
def lock(run_dir: str | os.PathLike):
    """Hold ``RUN/.lock`` while a run writes ``RUN`` (creating RUN); a second holder is
    refused with RunDirError. The lock is the kernel's (flock), released when the process
    ends however it ends (os._exit, kill -9), so a lock file left behind by a dead run
    blocks nothing; the file only tells the refused run which process holds it."""
    run_dir = os.fspath(run_dir)
    os.makedirs(run_dir, exist_ok=True)
    fd = os.open(run_file(run_dir, LOCK), os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        pid = _pid(os.pread(fd, 32, 0))
        os.close(fd)
        raise RunDirError(in_use(run_dir, pid)) from None
    except BaseException:
        os.close(fd)
        raise
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield run_dir
    finally:
        os.close(fd)  # releases the lock


def _pid(data: bytes) -> int | None:
    text = data.decode("ascii", "replace").strip()
    return int(text) if text.isdigit() else None


def holder(run_dir: str | os.PathLike) -> int | None | bool:
    """Whether a live process holds ``RUN/.lock`` (is running the run): its pid (None when the
    file does not say), or False when none does. Creates nothing."""
    try:
        fd = os.open(run_file(os.fspath(run_dir), LOCK), os.O_RDONLY)
    except OSError:  # no lock file: no run has ever held it
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _pid(os.pread(fd, 32, 0))
    finally:
        os.close(fd)  # releases the probe's lock, if it got it
    return False


def in_use(run_dir: str, pid: int | None, otherwise: str = "") -> str:
    """The one line for a run directory whose lock a live process holds (a run training in
    it, or ``pack``); ``otherwise``: what else the refused command could do."""
    who = "another process" if pid is None else f"another process (pid {pid})"
    stop = "stop it (Ctrl-C where it runs" + ("" if pid is None else f", or kill -INT {pid}") + ")"
    return f"{run_dir}: {who} is running this run (or packing it); wait for it to end or {stop}{otherwise}"
