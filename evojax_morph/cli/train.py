"""The train command line: ``python -m evojax_morph.train`` (or ``python -m evojax_morph train``).

Arguments are parsed and checked, and a resumed run's config and checkpoint read, before
JAX is imported, so a mistake is one line (``error: ...``, exit 2) in well under a second.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from evojax_morph import config as C
from evojax_morph import errors, fields, files
from evojax_morph.cli import command, xla_cache
from evojax_morph.cli.command import USER_ERRORS, fail, say
from evojax_morph.cli.ctrl_c import PROG, CtrlC
from evojax_morph.cli.help import full_help, short_help, show
from evojax_morph.evolve.operators import load_seeds
from evojax_morph import stop
from evojax_morph.loop import progress, stopping
from evojax_morph.store import checkpoint, rundir, lock, run_config
from evojax_morph.view import gl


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
    for path, _, _ in fields.leaf_fields(C.preset("smoke")):
        p.add_argument(f"--{path}", dest=f"field:{path}", metavar="V", default=None)
    return p


def field_overrides(args: argparse.Namespace) -> dict:
    """{field path: parsed value} of the ``--section.field V`` options given on the command line."""
    hints = {path: hint for path, _, hint in fields.leaf_fields(C.preset("smoke"))}
    given = {k[len("field:"):]: v for k, v in vars(args).items() if k.startswith("field:") and v is not None}
    return {path: fields.parse_cli_value(v, hints[path], path) for path, v in given.items()}


def configure(args: argparse.Namespace):
    """(cfg, run_dir, resume) from parsed arguments, or None for a resumed run that is
    already complete (after saying so). Raises one of USER_ERRORS with the one-line message."""
    overrides = field_overrides(args)
    option = {path: f"--{path}" for path in overrides}  # how each field was given, for messages
    if args.baseline:
        overrides["run.baseline"], option["run.baseline"] = args.baseline, "--baseline"
    if args.devices is not None:
        overrides["run.devices"], option["run.devices"] = args.devices, "--devices"
    for name, given in (("--run-dir", args.run_dir), ("--resume", args.resume)):
        if given is not None and not given.strip():  # '' would otherwise read as "not given"
            raise errors.ConfigError(name, "is empty (give a directory)")
    if args.resume is None:
        preset = args.preset or "smoke"
        file_data = C.load_file(args.config) if args.config else None
        cfg = C.resolve(preset, file_data, overrides)
        load_seeds(cfg.evolve, cfg.env.capacity)  # a bad seed genome file: one line now, not once JAX is up
        run_dir = args.run_dir or os.path.join("runs", f"{preset}-{time.strftime('%Y%m%d-%H%M%S')}")
        _not_running(run_dir)  # a busy directory: say who runs it, not "use --resume" (which it would refuse)
        if os.path.exists(rundir.run_file(run_dir, rundir.CHECKPOINT)):
            raise errors.ConfigError(run_dir, f"already holds a run (use --resume {run_dir} to continue it)")
        _not_someone_elses(run_dir)
        files.check_output_dir(run_dir, "run directory")  # now, not once JAX is up and nothing can be saved
        return cfg, run_dir, False

    run_dir = args.resume
    allowed = ", ".join(f"--{p}" for p in C.RESUMABLE)
    for name, given in (("--preset", args.preset), ("--config", args.config)):
        if given is not None:
            raise errors.ConfigError(name, "cannot be used with --resume (a run keeps the config it was started "
                                           f"with; only {allowed} may change)")
    if args.run_dir is not None and os.path.abspath(args.run_dir) != os.path.abspath(run_dir):
        raise errors.ConfigError("--run-dir", f"cannot be used with --resume (the run stays in {run_dir})")
    if not os.path.isfile(rundir.run_file(run_dir, rundir.CONFIG)):
        raise errors.ConfigError(run_dir, f"not a run directory (no {rundir.CONFIG})")
    _not_running(run_dir)
    stored = run_config.load_config(run_dir)
    files.check_output_dir(run_dir, "run directory")  # a resume writes there: say so now, not at its end
    cfg = C.apply(stored, overrides)
    for p, name in option.items():
        was = fields.get_path(stored, p)
        if p not in C.RESUMABLE and fields.get_path(cfg, p) != was:
            raise errors.ConfigError(name, f"cannot change on --resume (the run was trained with {show(was)}; "
                                           f"only {allowed} may change)")
    done = checkpoint.load(run_dir, stored.env.capacity).generation
    total = cfg.run.generations
    if total < done:
        raise errors.ConfigError(option.get("run.generations", "--run.generations"),
                                 f"the run already has {done} generations (give more than {done} to extend it)")
    if done >= total:
        print(f"{run_dir}: complete ({done}/{total} generations); add --run.generations N to extend it")
        return None
    return cfg, run_dir, True


def _not_someone_elses(run_dir: str) -> None:
    """Refuse an existing directory that holds files but no run: a run writes gen_*/ and
    config.json among them, and a later ``rm -r`` of the run would take them too. (A run's
    own directory without a checkpoint, one stopped before generation 0 ended, is taken.)"""
    if not os.path.isdir(run_dir) or os.path.exists(rundir.run_file(run_dir, rundir.CONFIG)):
        return
    own = {rundir.LOCK, rundir.MAX_WALL, rundir.TENSORBOARD}  # what a run writes before its config.json
    entries = sorted(set(os.listdir(run_dir)) - own)
    if entries:
        shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
        raise errors.ConfigError(run_dir, f"holds other files ({shown}) and no run; give a new or empty directory")


def _not_running(run_dir: str) -> None:
    """Refuse a run directory that a live process is running (its lock is held)."""
    pid = lock.holder(run_dir)
    if pid is not False:
        raise rundir.RunDirError(lock.in_use(run_dir, pid, ", or give another --run-dir"))


def gl_off_if_unusable() -> None:
    """Training renders nothing, yet importing mujoco loads the OpenGL library MUJOCO_GL
    names, and a missing one is a PyOpenGL traceback: when the check of gl.check_gl
    fails, say so in one line and run with OpenGL off."""
    try:
        gl.check_gl()
    except gl.RenderError as e:
        say(f"note: {e}; training renders nothing, so it runs with MUJOCO_GL=disable")
        os.environ["MUJOCO_GL"] = "disable"


def _budget(seconds, started: float):
    """The stop.Budget of ``--max-wall SECONDS`` (None without it), its clock started at ``started``."""
    if seconds is None:
        return None
    if not 0 < seconds < float("inf"):
        raise errors.ConfigError("--max-wall", f"must be a number of seconds > 0, got {seconds:g}")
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
    refused = resume and budget and stopping.refusal(run_dir, budget.seconds)
    if refused:
        say(refused)
        return errors.EXIT_TOO_LONG
    ctrl_c = CtrlC(run_dir, cfg.run.generations, budget=budget)
    ctrl_c.install()
    try:
        xla_cache.enable()  # before JAX is imported: a later run of the same programs skips compiling
        from evojax_morph.loop import evolution  # here: it imports JAX, which the checks above need not

        # the last check of the input (it needs JAX, not mujoco): before any note, and before
        # the run directory is named or made
        evolution.check_devices(cfg.run.devices)
        cfg = evolution.resolved_impl(cfg)  # env.physics.impl: auto made concrete, warp checked
        gl_off_if_unusable()
        print(f"run directory: {run_dir}", flush=True)
        rc = evolution.run(cfg, run_dir, resume=resume, stop=ctrl_c)
    except KeyboardInterrupt:  # only when the handler could not be installed (not the main thread)
        rc = errors.EXIT_INTERRUPTED
    except USER_ERRORS as e:
        rc = fail(e)
    except OSError as e:  # a full disk, a vanished directory: what the checkpoint holds is intact
        rc = fail(ctrl_c.line(str(e)), code=1)
    finally:
        with ctrl_c.lock:
            ctrl_c.finished = True
    if rc == 0 and stop.writes_run_dir():
        for line in progress.closing_lines(run_dir):
            print(line, flush=True)
    if rc == errors.EXIT_INTERRUPTED and ctrl_c.by_budget:
        rc, line = stopping.budget_reached(run_dir, budget, cfg.run.generations, ctrl_c.hint)
        say(line)
    elif rc == errors.EXIT_INTERRUPTED:
        say(ctrl_c.line("interrupted"))
    ctrl_c.uninstall()
    return rc
