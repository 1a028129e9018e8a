"""``python -m evojax_morph COMMAND ...``: the package's commands under one name.

Each command is a module of this package with its ``main`` (``python -m evojax_morph.train``
and the others run the same ``main``, and fail the same way: every command's parser is
``command.Parser``).
Whichever way it is run, a command fails in one way: ``error: ...`` on one line, exit 2, no
traceback, usage mistakes included. Nothing heavy is imported before the command's
arguments are parsed.
"""

from __future__ import annotations

import difflib
import importlib
import sys

from evojax_morph.cli import command

COMMANDS = {  # name: (module whose main() it runs, or module:function, what it does)
    "train": ("evojax_morph.cli.train", "evolve bodies, every body of a generation training at once (--help)"),
    "render": ("evojax_morph.cli.render", "render a run's trained body and check its CPU replay"),
    "report": ("evojax_morph.cli.report", "write a run directory as one HTML page"),
    "experiment": ("evojax_morph.cli.experiment", "the paper's experiment from its run directories: table and plot"),
    "mjcf": ("evojax_morph.cli.mjcf", "compile a genome file to MuJoCo MJCF"),
    "pack": ("evojax_morph.cli.archive:main_pack", "write a run directory as one archive (--part-mib N: in parts)"),
    "unpack": ("evojax_morph.cli.archive:main_unpack", "restore a run directory from an archive of pack"),
}


def usage() -> str:
    lines = ["usage: python -m evojax_morph {" + ",".join(COMMANDS) + "} [ARGS ...]", "", "commands:"]
    width = max(map(len, COMMANDS))
    lines += [f"  {name:<{width}} {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "python -m evojax_morph COMMAND --help: the command's options"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        sys.stdout.write(usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        close = difflib.get_close_matches(name, COMMANDS, n=1)
        hint = f"did you mean {close[0]}?" if close else f"one of {', '.join(COMMANDS)}"
        return command.fail(f"unknown command {name!r} ({hint})")
    try:
        module, _, function = COMMANDS[name][0].partition(":")
        return getattr(importlib.import_module(module), function or "main")(rest)
    except SystemExit as e:  # a parser's --help (0) or error (2)
        return e.code if isinstance(e.code, int) else 2
    except command.USER_ERRORS as e:
        return command.fail(e)
