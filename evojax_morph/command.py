"""What every command of the package shares, whichever way it is run
(``python -m evojax_morph.train`` or ``python -m evojax_morph train``, and so for render,
report, mjcf, plots, pack and unpack): bad input is one line ``error: ...`` on stderr and
exit 2, never a traceback or a usage dump.

:class:`Parser` is the argparse parser of every command (one-line usage errors, a mistyped
option named with the closest one); :func:`fail` prints the one line; :func:`check_output_dir`
and :func:`check_output_file` say before any work whether an output can be written, without
leaving anything behind. Imports nothing but the standard library, so a command can fail
in a fraction of a second.
"""

from __future__ import annotations

import argparse
import difflib
import os
import sys
import tempfile


def say(line: str) -> None:
    """One line on stderr (a closed or broken stderr must not keep the process alive)."""
    try:
        print(line, file=sys.stderr, flush=True)
    except Exception:  # noqa: BLE001
        pass


def one_line(e: BaseException | str) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def fail(e: BaseException | str, code: int = 2) -> int:
    """The one way a command reports an error: ``error: MESSAGE`` on one line of stderr."""
    say(f"error: {one_line(e)}")
    return code


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``error: ...``, exit 2, no usage dump) and the closest
    option for a mistyped one. Every command's parser is one, so a command fails the same
    way whether it is run as ``python -m evojax_morph.X`` or ``python -m evojax_morph X``.
    ``more_help``: the option that lists every option (train: ``--help-all``)."""

    def __init__(self, *args, more_help: str = "--help", **kw):
        super().__init__(*args, **kw)
        self.more_help = more_help

    def error(self, message):
        self.exit(2, f"error: {message}\n")

    def parse_args(self, args=None, namespace=None):
        ns, extra = self.parse_known_args(args, namespace)
        if extra:
            self.error(unknown(extra[0], [o for a in self._actions for o in a.option_strings], self.more_help))
        return ns


def unknown(arg: str, options, more_help: str = "--help") -> str:
    """What to say of an argument no option takes: the closest option, if one is close."""
    if not arg.startswith("-"):
        return f"unexpected argument {arg!r} (see --help)"
    name = arg.split("=", 1)[0]
    close = difflib.get_close_matches(name, options, n=1, cutoff=0.6)
    return f"unknown option {name} " + (f"(did you mean {close[0]}?)" if close else f"(see {more_help})")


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
    command can remove exactly those)."""
    path, out = os.path.abspath(path), []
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
    parent = os.path.dirname(missing_dirs(path)[0])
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
