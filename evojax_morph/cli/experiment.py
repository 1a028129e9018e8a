"""``python -m evojax_morph experiment RUN_DIR ... --label L ... [--device D ...] [--out DIR]``:
the paper's experiment's Results block and plot from its runs' directories
(``view/experiment.py``), and the ``render`` commands of their best bodies. Bad input (a missing
run directory, one with no complete generation, labels not one per run): one line, exit 2."""

from __future__ import annotations

from evojax_morph.cli import command
from evojax_morph.store import rundir


def main(argv: list[str] | None = None) -> int:
    p = command.Parser(prog="python -m evojax_morph experiment",
                       description="The paper's experiment's Results block (DIR/experiment.md) and plot "
                                   "(DIR/experiment.png) from its run directories.")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--label", action="append", required=True, help="one per RUN_DIR, in order (e.g. paper-micro)")
    p.add_argument("--device", action="append", help="the GPU each run ran on, one per RUN_DIR (a run records none)")
    p.add_argument("--out", default="experiment", help="where the block and the plot go (default: ./experiment)")
    a = p.parse_args(argv)
    n = len(a.run_dirs)
    if len(a.label) != n or (a.device and len(a.device) != n):
        return command.fail(f"{n} RUN_DIR(s) need as many --label (got {len(a.label)}) and --device, if given "
                            f"(got {len(a.device or [])})")
    from evojax_morph.view import experiment  # matplotlib and numpy: after the arguments are checked

    arms = []
    for d, label, device in zip(a.run_dirs, a.label, a.device or [None] * n):
        try:
            arms.append(experiment.read_arm(d, label, device))
        except rundir.RunDirError as e:  # its message names the path
            return command.fail(e)
        except ValueError as e:  # a damaged generation record (load_generation's checks)
            return command.fail(f"{d}: {e}")
    try:
        md, png = experiment.write(arms, a.out)
    except OSError as e:
        return command.fail(f"{e.filename or a.out}: cannot write: {e.strerror or e}")
    print(f"wrote {md} and {png}; the best bodies' still and GIF:")
    for arm in arms:
        print("  " + experiment.render_command(arm, a.out)[0])
    return 0
