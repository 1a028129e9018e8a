"""``python -m evojax_morph.mjcf GENOME.json [-o OUT.xml] [--padded LEGSxSEGS] [--capacity LEGSxSEGS]``:
a genome file compiled to MuJoCo MJCF (``body/mjcf.py``).

The genome must fit the capacity a run's ``env.capacity`` gives (``--capacity``, default 6x4,
the default of ``env.capacity``), and with ``--padded`` the padded template, itself within the
capacity (as a run's template is): more legs or segments, or a template beyond the capacity,
is one line naming the option that raises it (exit 2)."""

from __future__ import annotations

import dataclasses
import os
import sys

from evojax_morph import errors, files
from evojax_morph.body import genome as G
from evojax_morph.body.mjcf import Physics, compile_model_from_xml, to_mjcf
from evojax_morph.cli import command
from evojax_morph.tasks.config import EnvConfig


def main(argv: list[str] | None = None) -> int:
    parser = command.Parser(
        prog="python -m evojax_morph.mjcf",
        description="Compile a genome file to MuJoCo MJCF (view with: python -m mujoco.viewer --mjcf OUT.xml).",
    )
    parser.add_argument("genome", help="genome JSON file (format evojax-morph/genome@1)")
    parser.add_argument("-o", "--output", help="write the MJCF here instead of printing it (missing folders "
                                               "are created)")
    parser.add_argument("--self-collision", action="store_true", help="let segments collide with each other")
    parser.add_argument("--padded", metavar="LEGSxSEGS", help="emit the padded template form, e.g. 6x4 "
                                                              "(within --capacity)")
    parser.add_argument("--capacity", metavar="LEGSxSEGS",
                        help=f"the most legs x segments a genome may have, as a run's env.capacity (default "
                             f"{_text(DEFAULT_CAPACITY)})")
    args = parser.parse_args(argv)
    try:
        if args.output:
            files.check_output_file(args.output)
        capacity = _parse_capacity(args.capacity, "--capacity") if args.capacity else DEFAULT_CAPACITY
        padded = _parse_capacity(args.padded, "--padded") if args.padded else None
        if padded is not None and not (padded.max_legs <= capacity.max_legs
                                       and padded.max_segments <= capacity.max_segments):
            raise G.GenomeError(f"--padded {_text(padded)}: larger than the capacity {_text(capacity)} (a run's "
                                f"env.capacity; --capacity {_text(padded)} for a run that raised it)")
        try:
            genome = G.load(args.genome, padded or capacity)
        except G.GenomeError as e:  # a field's error names the field; say which file too
            text = errors.one_line(e)
            if isinstance(e, G.CapacityError):
                text += _raise_hint(e, padded or capacity, "--padded" if padded else "--capacity")
            raise G.GenomeError(text if text.startswith(args.genome) else f"{args.genome}: {text}") from None
        xml = to_mjcf(genome, Physics(self_collision=args.self_collision), padded)
        compile_model_from_xml(xml, args.genome)
        if args.output:
            os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
            files.atomic_write(args.output, xml)
    except (G.GenomeError, files.OutputError) as e:
        return command.fail(e)
    except OSError as e:  # checked above, yet a disk can fill or a folder vanish
        return command.fail(f"{e.filename or args.output}: cannot write: {e.strerror or e}", code=1)
    if not args.output:
        sys.stdout.write(xml)
    return 0


DEFAULT_CAPACITY = EnvConfig().capacity


def _text(c: G.Capacity) -> str:
    return f"{c.max_legs}x{c.max_segments}"


def _raise_hint(e: G.CapacityError, capacity: G.Capacity, option: str) -> str:
    """How to make room for the genome: the option, with the value that holds it."""
    bigger = dataclasses.replace(capacity, **{e.limit: e.needed})
    run = f"; a run needs --env.capacity.{e.limit} {e.needed}" if option == "--capacity" else ""
    return f" (raise it: {option} {_text(bigger)}{run})"


def _parse_capacity(text: str, option: str) -> G.Capacity:
    try:
        legs, segs = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise G.GenomeError(f"{option}: must look like 6x4 (legs x segments), got {text!r}") from None
    if legs < 1 or segs < 1:
        raise G.GenomeError(f"{option}: legs and segments must be >= 1, got {text!r}")
    return G.Capacity(max_legs=legs, max_segments=segs)
