"""``python -m evojax_morph.report RUN_DIR [-o OUT.html] [--frames N] [--no-render]``: a run
directory as one HTML page (``view/report.py``), after generation 0's verdict on stdout (did its
bodies learn: ``view/learned.py``)."""

from __future__ import annotations

import os
import time

import numpy as np

from evojax_morph.body import genome as G
from evojax_morph.cli import command, xla_cache
from evojax_morph.store import rundir
from evojax_morph.view import gl
from evojax_morph.view.report import DEFAULT_FRAMES, ReportError, check_output, write


class _Stages:
    """The report's stages, each a line with the seconds it took, so that the lines add up to
    the total (each line used to carry the time since the start, read as durations): ``start``
    ends the stage before it, ``end`` the last."""

    def __init__(self):
        self.t0 = self._t = time.time()
        self._open = self._begun = False

    def start(self, what: str) -> None:
        if not self._begun:  # the run read and checked (an error before this prints no stage)
            self._begun = True
            print(f"  reading the run... {time.time() - self.t0:.0f} s", flush=True)
        self.end()
        print(f"  {what}...", end="", flush=True)
        self._open, self._t = True, time.time()

    def end(self) -> None:
        if self._open:
            print(f" {time.time() - self._t:.0f} s", flush=True)
        self._open = False


def _say_learned(run_dir: str) -> None:
    """Generation 0's verdict (``view.learned``) on stdout: of the written generation, or of the
    evaluations so far of one stopped before its end (``gen_000/so_far.csv``); nothing without either."""
    from evojax_morph.store.generation import load_generation, load_so_far
    from evojax_morph.view import learned

    try:
        gens = rundir.generations(run_dir)
    except rundir.RunDirError:
        return  # not a run directory: write() says so, in the order it checks
    if 0 in gens:
        print("generation 0, did it learn (fitness returns):")
        rows = learned.verdict(load_generation(run_dir, 0))
    else:
        so_far = load_so_far(run_dir, 0)
        if so_far is None:
            return
        if not np.isfinite(so_far.env_steps).any():  # in lanes, an evaluation ends an episode after it starts
            print("generation 0 stopped before any of its evaluations ended (gen_000/so_far.csv is empty)")
            return
        print(f"generation 0 stopped before its end; its evaluations so far, to {np.nanmax(so_far.env_steps):,.0f} "
              "env steps a body (fitness returns):")
        rows = learned.bodies(so_far.individuals, so_far.roles, so_far.curves, so_far.env_steps)
    for line in learned.lines(rows):
        print(f"  {line}")


def main(argv: list[str] | None = None) -> int:
    p = command.Parser(prog="python -m evojax_morph.report",
                       description="Write a run directory as one self-contained HTML page.")
    p.add_argument("run_dir")
    p.add_argument("-o", "--out", help="output file (default: RUN_DIR/report.html)")
    p.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help=f"animation frames at most (default {DEFAULT_FRAMES})")
    p.add_argument("--no-render", action="store_true", help="leave out the MuJoCo stills and the animation")
    p.add_argument("--allow-mismatch", action="store_true",
                   help="exit 0 even if the open-loop check finds the two simulators apart (default: exit 1)")
    args = p.parse_args(argv)
    xla_cache.enable()  # before JAX is imported: the replay check's program is kept for the next report
    stages = _Stages()
    checks = []  # the animation's replay check (none with --no-render)
    try:
        if args.frames < 1:
            raise ReportError(f"--frames: must be >= 1, got {args.frames}")
        if args.out:  # an output that cannot be written: one line, nothing said or done (the default's is write's)
            check_output(args.out)
        _say_learned(args.run_dir)  # then: the page's figures and pictures may fail where this cannot
        # the run and the output are checked first, then the OpenGL backend (in build)
        path = write(args.run_dir, args.out, args.frames, not args.no_render, progress=stages.start,
                     on_check=checks.append)
        stages.end()
    except gl.RenderError as e:
        stages.end()
        return command.fail(f"{e} (or leave the pictures out: --no-render)")
    except (rundir.RunDirError, G.GenomeError, ReportError) as e:
        stages.end()
        return command.fail(e)
    except OSError as e:  # the output was checked, yet a disk can fill or a folder vanish
        return command.fail(f"{e.filename or args.out}: cannot write: {e.strerror or e}", code=1)
    print(f"wrote {path} ({os.path.getsize(path) / 1e6:.1f} MB) in {time.time() - stages.t0:.0f} s")
    return command.replay_verdict(checks[0], args.allow_mismatch) if checks else 0
