"""What every command of the package shares, whichever way it is run
(``python -m evojax_morph.train`` or ``python -m evojax_morph train``, and so for render,
report, mjcf, pack and unpack): bad input is one line ``error: ...`` on stderr and exit 2,
never a traceback or a usage dump.

:class:`Parser` is the argparse parser of every command (one-line usage errors, a mistyped
option named with the closest one); :func:`fail` prints the one line (:data:`USER_ERRORS`:
what is reported so); :func:`end` ends the process with a command's exit code. Imports
nothing heavy, so a command can fail in a fraction of a second.
"""

from __future__ import annotations

import argparse
import os
import sys

from evojax_morph import errors, files
from evojax_morph.body import genome as G
from evojax_morph.errors import one_line
from evojax_morph.store import rundir

# what a command reports as one line and exit 2 (bad input), never as a traceback
USER_ERRORS = (errors.ConfigError, G.GenomeError, rundir.RunDirError, files.OutputError)


def say(line: str) -> None:
    """One line on stderr (a closed or broken stderr must not keep the process alive)."""
    try:
        print(line, file=sys.stderr, flush=True)
    except Exception:  # noqa: BLE001
        pass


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
    close = errors.suggest(name, options)
    return f"unknown option {name} " + (f"({errors.did_you_mean(close)})" if close else f"(see {more_help})")


def leave(code: int) -> None:
    """Leave now, without interpreter teardown (XLA's threads may still be running)."""
    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except Exception:  # noqa: BLE001
            pass
    os._exit(code)


def end(code: int) -> None:
    """End the process with ``code``; after a stop (130, or --max-wall's 3 and 4) without
    tearing down the runtime under XLA's threads."""
    if code in (errors.EXIT_INTERRUPTED, errors.EXIT_BUDGET, errors.EXIT_TOO_LONG):
        leave(code)
    sys.exit(code)


EXIT_MISMATCH = 1  # render and report: the open-loop check found the two simulators apart


def replay_verdict(check, allow_mismatch: bool = False) -> int:
    """The replay check's lines on stdout and its exit status, the same for render and
    report: 0, or EXIT_MISMATCH with one ``error:`` line when the open-loop comparison finds
    the batch and CPU MuJoCo apart (``--allow-mismatch``: a warning, 0). Returns outside
    their interval are said in the lines and never fail: closed-loop returns are chaotic."""
    for line in check.lines():
        print(line)
    if check.agree is not False:
        return 0
    if allow_mismatch:
        print(f"warning: {check.mismatch()} (allowed by --allow-mismatch)")
        return 0
    return fail(f"{check.mismatch()}; pass --allow-mismatch to accept", code=EXIT_MISMATCH)
