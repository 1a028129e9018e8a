"""The train command line: ``python -m evojax_morph.train`` (or ``python -m evojax_morph train``).

Arguments are parsed and checked, and a resumed run's config and checkpoint read, before
JAX is imported, so a mistake is one line (``error: ...``, exit 2) in well under a second.
:func:`fail` (``command.fail``) is that one line for every command of the package.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import textwrap
import time
import typing

from evojax_morph import checkpoint, command, rundir, stop
from evojax_morph import config as C
from evojax_morph import genome as G
from evojax_morph.command import fail  # noqa: F401  (cli.fail: the name other modules know)

PROG = stop.PROG
# what a command reports as one line and exit 2 (bad input), never as a traceback
USER_ERRORS = (C.ConfigError, G.GenomeError, rundir.RunDirError, command.OutputError)


SECTIONS = {"run": "what the evolution loop does", "env": "the task (env.task) and the body template",
            "td3": "the TD3 learner of every body", "evolve": "the evolution operators"}
COMMON_FIELDS = ("run.generations", "run.steps_per_generation", "run.survivors", "run.seed", "env.task",
                 "evolve.population", "evolve.selection", "run.inherit", "run.fitness", "td3.batch_size",
                 "td3.num_envs")
# --help's one-line texts for common fields whose full description (--help-all) runs long
SHORT_TEXT = {
    "run.survivors": "the bodies kept: keep their fitness (the published code), retrain, or continue",
    "env.task": "the task every body learns (each brings its own env defaults; README: Tasks)",
    "evolve.selection": "who breeds and who leaves (README: Populations and selection)",
    "run.inherit": "children start from their first parent's trained agent, or fresh",
    "run.fitness": "max incl. t = 0 (the paper's; short budgets rank untrained policies), max-trained (what "
                   "TD3 taught), mean-last (robust)",
}


class _Help(argparse.Action):
    def __init__(self, option_strings, dest, text, help=None):
        super().__init__(option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, nargs=0, help=help)
        self.text = text

    def __call__(self, parser, namespace, values, option_string=None):
        sys.stdout.write(self.text())
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    """The train command's parser: a few options and ``--section.field V`` for every config
    field (``field:section.field`` in the namespace; see :func:`field_overrides`)."""
    p = command.Parser(prog=PROG, add_help=False, allow_abbrev=False, more_help="--help-all")
    p.add_argument("-h", "--help", action=_Help, text=short_help)
    p.add_argument("--help-all", action=_Help, text=full_help)
    p.add_argument("--preset", metavar="NAME")
    p.add_argument("--config", metavar="FILE")
    p.add_argument("--run-dir", metavar="DIR")
    p.add_argument("--resume", metavar="RUN_DIR")
    p.add_argument("--baseline", choices=["ant", "none"])
    p.add_argument("--devices", type=int, metavar="N")
    p.add_argument("--max-wall", type=float, metavar="SECONDS")
    for path, _, _ in C.leaf_fields(C.preset("smoke")):
        p.add_argument(f"--{path}", dest=f"field:{path}", metavar="V", default=None)
    return p


def _width() -> int:
    return max(60, min(shutil.get_terminal_size((100, 24)).columns, 120))


def _entry(left: str, text: str, indent: int = 2, column: int = 30) -> str:
    """An option and its description, argparse style (the description wrapped at the
    terminal's width, on the next line when the option is long)."""
    width = _width()
    lead = " " * indent + left
    pad = " " * column
    if len(lead) + 2 <= column:
        first = lead.ljust(column)
        return textwrap.fill(text, width, initial_indent=first, subsequent_indent=pad)
    return lead + "\n" + textwrap.fill(text, width, initial_indent=pad, subsequent_indent=pad)


def _metavar(path: str, hint) -> str:
    if path in C.CHOICES:
        return "{" + ",".join(C.CHOICES[path]) + "}"
    args = typing.get_args(hint)
    if type(None) in args:
        return _metavar(path, next(a for a in args if a is not type(None))) + "|null"
    if typing.get_origin(hint) is tuple:
        inner = [_metavar(path, a) for a in args if a is not Ellipsis]
        return "[" + ",".join(inner) + (",..." if Ellipsis in args else "") + "]"
    return {bool: "{true,false}", int: "N", float: "X", str: "TEXT"}.get(hint, "V")


def _fields():
    """(path, metavar, description with defaults) of every field."""
    paper = {path: value for path, value, _ in C.leaf_fields(C.preset("paper"))}
    for path, value, hint in C.leaf_fields(C.preset("smoke")):
        default = f"default {_show(value)}"
        if paper[path] != value:
            default += f"; paper {_show(paper[path])}"
        text = C.FIELD_HELP.get(path, "(not described yet: add it to config.FIELD_HELP)")
        yield path, _metavar(path, hint), f"{text} ({default})"


def _short(path: str, text: str) -> str:
    """``text`` (a field's description and defaults) with SHORT_TEXT's description, if any."""
    if path not in SHORT_TEXT:
        return text
    return f"{SHORT_TEXT[path]} ({text.rpartition(' (')[2]}"


def _show(value) -> str:
    """A field value as the command line takes it."""
    return value if isinstance(value, str) else json.dumps(C.to_dict(value))


def short_help() -> str:
    fields = {path: (mv, text) for path, mv, text in _fields()}
    lines = [
        f"usage: {PROG} [--preset NAME] [--config FILE] [--run-dir DIR] [--section.field V ...]",
        f"       {PROG} --resume RUN_DIR [--run.generations N] [--devices N] [--max-wall SECONDS]",
        "",
        "Evolve walking bodies: every body of a generation trains at once with TD3 on MJX.",
        "",
        "options:",
        _entry("--preset NAME", "the starting configuration (default smoke):"),
        *[_entry(name, C.PRESET_HELP[name], indent=4) for name in C.PRESETS],
        _entry("--config FILE", "JSON file of field values, nested like a run's config.json (applied after --preset)"),
        _entry("--run-dir DIR", "where the run is written (default runs/<preset>-<time>)"),
        _entry("--resume RUN_DIR", "continue a run from its checkpoint; only --run.generations and --devices may "
                                   "change"),
        _entry("--devices N", "devices the population is sharded over, 0 = every visible one (= --run.devices)"),
        _entry("--max-wall SECONDS", f"this job's wall time: stop cleanly at a chunk's end, exit {stop.EXIT_BUDGET}"),
        _entry("--baseline {ant,none}", "train the Ant in the same batch, or not (= --run.baseline)"),
        _entry("--section.field V", "set any config field, e.g. --td3.batch_size 512 --env.physics.integrator RK4"),
        _entry("--help-all", "every field, with its description, default and allowed values"),
        _entry("-h, --help", "this help"),
        "",
        "common fields (every field: --help-all):",
        *[_entry(f"--{p} {fields[p][0]}", _short(p, fields[p][1])) for p in COMMON_FIELDS],
        "",
        "Ctrl-C stops after the current evaluation chunk (again: at once); completed generations stay saved.",
    ]
    return "\n".join(lines) + "\n"


def full_help() -> str:
    lines = [
        f"usage: {PROG} [--preset NAME] [--config FILE] [--run-dir DIR] [--section.field V ...]",
        "",
        textwrap.fill('Every config field: --section.field V on the command line, or {"section": {"field": V}} '
                      "in a --config file. Values are JSON (numbers, true/false, null, lists such as [64,64]); "
                      "defaults are the smoke preset's (no --preset), with the paper preset's where it differs.",
                      _width()),
    ]
    section = None
    for path, mv, text in _fields():
        if path.split(".")[0] != section:
            section = path.split(".")[0]
            lines += ["", f"{section}: {SECTIONS[section]}"]
        lines.append(_entry(f"--{path} {mv}", text, column=38))
    return "\n".join(lines) + "\n"


def field_overrides(args: argparse.Namespace) -> dict:
    """{field path: parsed value} of the ``--section.field V`` options given on the command line."""
    hints = {path: hint for path, _, hint in C.leaf_fields(C.preset("smoke"))}
    given = {k[len("field:"):]: v for k, v in vars(args).items() if k.startswith("field:") and v is not None}
    return {path: C.parse_cli_value(v, hints[path], path) for path, v in given.items()}


def configure(args: argparse.Namespace):
    """(cfg, run_dir, resume) from parsed arguments, or None for a resumed run that is
    already complete (after saying so). Raises one of USER_ERRORS with the one-line message."""
    overrides = field_overrides(args)
    option = {path: f"--{path}" for path in overrides}  # how each field was given, for messages
    if args.baseline:
        overrides["run.baseline"], option["run.baseline"] = args.baseline, "--baseline"
    if args.devices is not None:
        overrides["run.devices"], option["run.devices"] = args.devices, "--devices"
    if not args.resume:
        preset = args.preset or "smoke"
        file_data = C.load_file(args.config) if args.config else None
        cfg = C.resolve(preset, file_data, overrides)
        from evojax_morph.evolve import load_seeds

        load_seeds(cfg.evolve, cfg.env.capacity)  # a bad seed genome file: one line now, not once JAX is up
        run_dir = args.run_dir or os.path.join("runs", f"{preset}-{time.strftime('%Y%m%d-%H%M%S')}")
        _not_running(run_dir)  # a busy directory: say who runs it, not "use --resume" (which it would refuse)
        if os.path.exists(rundir.run_file(run_dir, rundir.CHECKPOINT)):
            raise C.ConfigError(run_dir, f"already holds a run (use --resume {run_dir} to continue it)")
        command.check_output_dir(run_dir, "run directory")  # now, not once JAX is up and nothing can be saved
        return cfg, run_dir, False

    run_dir = args.resume
    allowed = ", ".join(f"--{p}" for p in C.RESUMABLE)
    for name, given in (("--preset", args.preset), ("--config", args.config)):
        if given is not None:
            raise C.ConfigError(name, "cannot be used with --resume (a run keeps the config it was started "
                                      f"with; only {allowed} may change)")
    if args.run_dir is not None and os.path.abspath(args.run_dir) != os.path.abspath(run_dir):
        raise C.ConfigError("--run-dir", f"cannot be used with --resume (the run stays in {run_dir})")
    if not os.path.isfile(rundir.run_file(run_dir, rundir.CONFIG)):
        raise C.ConfigError(run_dir, f"not a run directory (no {rundir.CONFIG})")
    _not_running(run_dir)
    stored = rundir.load_config(run_dir)
    command.check_output_dir(run_dir, "run directory")  # a resume writes there: say so now, not at its end
    cfg = C.apply(stored, overrides)
    for p, name in option.items():
        was = C.get_path(stored, p)
        if p not in C.RESUMABLE and C.get_path(cfg, p) != was:
            raise C.ConfigError(name, f"cannot change on --resume (the run was trained with {_show(was)}; "
                                      f"only {allowed} may change)")
    done = checkpoint.load(run_dir, stored.env.capacity).generation
    total = cfg.run.generations
    if total < done:
        raise C.ConfigError(option.get("run.generations", "--run.generations"),
                            f"the run already has {done} generations (give more than {done} to extend it)")
    if done >= total:
        print(f"{run_dir}: complete ({done}/{total} generations); add --run.generations N to extend it")
        return None
    return cfg, run_dir, True


def _not_running(run_dir: str) -> None:
    """Refuse a run directory that a live process is running (its lock is held)."""
    pid = rundir.holder(run_dir)
    if pid is not False:
        raise rundir.RunDirError(rundir.in_use(run_dir, pid, ", or give another --run-dir"))


def gl_off_if_unusable() -> None:
    """Training renders nothing, yet importing mujoco loads the OpenGL library MUJOCO_GL
    names, and a missing one is a PyOpenGL traceback: when the check of render.check_gl
    fails, say so in one line and run with OpenGL off."""
    from evojax_morph import render  # imports neither mujoco nor JAX

    try:
        render.check_gl()
    except render.RenderError as e:
        stop.say(f"note: {e}; training renders nothing, so it runs with MUJOCO_GL=disable")
        os.environ["MUJOCO_GL"] = "disable"


def _budget(seconds, started: float):
    """The stop.Budget of ``--max-wall SECONDS`` (None without it), its clock started at ``started``."""
    if seconds is None:
        return None
    if not 0 < seconds < float("inf"):
        raise C.ConfigError("--max-wall", f"must be a number of seconds > 0, got {seconds:g}")
    return stop.Budget(seconds, start=started)


def main(argv=None) -> int:
    started = stop.now()  # a --max-wall budget counts from here
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # --help (0), or a usage error already printed as one line (2)
        return e.code if isinstance(e.code, int) else 2
    try:
        configured = configure(args)
        budget = _budget(args.max_wall, started)
    except USER_ERRORS as e:
        return fail(e)
    if configured is None:
        return 0
    cfg, run_dir, resume = configured
    refused = resume and budget and stop.refusal(run_dir, budget.seconds)
    if refused:
        stop.say(refused)
        return stop.EXIT_TOO_LONG
    ctrl_c = stop.CtrlC(run_dir, budget=budget)
    ctrl_c.total = cfg.run.generations
    ctrl_c.install()
    try:
        from evojax_morph import train

        # the last check of the input (it needs JAX, not mujoco): before any note, and before
        # the run directory is named or made
        train.check_devices(cfg.run.devices)
        gl_off_if_unusable()
        print(f"run directory: {run_dir}", flush=True)
        rc = train.run(cfg, run_dir, resume=resume, stop=ctrl_c)
    except KeyboardInterrupt:  # only when the handler could not be installed (not the main thread)
        rc = 130
    except USER_ERRORS as e:
        rc = fail(e)
    except OSError as e:  # a full disk, a vanished directory: what the checkpoint holds is intact
        saved = (f"the completed generations are saved ({ctrl_c.hint()} once it is fixed)"
                 if os.path.isfile(rundir.run_file(run_dir, rundir.CHECKPOINT)) else "nothing of the run was saved")
        rc = fail(f"{e}; {saved}", code=1)
    finally:
        with ctrl_c.lock:
            ctrl_c.finished = True
    if rc == 0 and stop.writes_run_dir():
        from evojax_morph import progress

        for line in progress.closing_lines(run_dir):
            print(line, flush=True)
    if rc == 130 and ctrl_c.by_budget:
        rc, line = stop.budget_reached(run_dir, budget, cfg.run.generations, ctrl_c.hint)
        stop.say(line)
    elif rc == 130:
        stop.say(f"interrupted: {checkpoint.completed(run_dir)}/{cfg.run.generations} generations are saved; "
                 f"{ctrl_c.hint()}")
    ctrl_c.uninstall()
    return rc


def end(code: int) -> None:
    """End the process with ``code``; after a stop (130, or --max-wall's 3 and 4) without
    tearing down the runtime under XLA's threads."""
    if code in (130, stop.EXIT_BUDGET, stop.EXIT_TOO_LONG):
        stop.leave(code)
    sys.exit(code)


if __name__ == "__main__":
    end(main())
