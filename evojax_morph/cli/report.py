"""``python -m evojax_morph.report RUN_DIR [-o OUT.html] [--frames N] [--no-render]``: a run
directory as one HTML page (``view/report.py``)."""

from __future__ import annotations

import os
import time

from evojax_morph.body import genome as G
from evojax_morph.cli import command, xla_cache
from evojax_morph.store import rundir
from evojax_morph.view import gl
from evojax_morph.view.report import DEFAULT_FRAMES, ReportError, write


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
    t0 = time.time()
    checks = []  # the animation's replay check (none with --no-render)
    try:
        if args.frames < 1:
            raise ReportError(f"--frames: must be >= 1, got {args.frames}")
        # the run and the output are checked first, then the OpenGL backend (in build)
        path = write(args.run_dir, args.out, args.frames, not args.no_render,
                     progress=lambda m: print(f"  {m} ({time.time() - t0:.0f}s)", flush=True), on_check=checks.append)
    except gl.RenderError as e:
        return command.fail(f"{e} (or leave the pictures out: --no-render)")
    except (rundir.RunDirError, G.GenomeError, ReportError) as e:
        return command.fail(e)
    except OSError as e:  # the output was checked, yet a disk can fill or a folder vanish
        return command.fail(f"{e.filename or args.out}: cannot write: {e.strerror or e}", code=1)
    print(f"wrote {path} ({os.path.getsize(path) / 1e6:.1f} MB, {time.time() - t0:.0f}s)")
    return command.replay_verdict(checks[0], args.allow_mismatch) if checks else 0
