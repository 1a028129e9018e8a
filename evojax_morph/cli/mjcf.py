"""``python -m evojax_morph.mjcf GENOME.json [-o OUT.xml] [--padded LEGSxSEGS]``: a genome
file compiled to MuJoCo MJCF (``body/mjcf.py``)."""

from __future__ import annotations

import os
import sys

from evojax_morph import errors, files
from evojax_morph.body import genome as G
from evojax_morph.body.mjcf import Physics, compile_model_from_xml, to_mjcf
from evojax_morph.cli import command


def main(argv: list[str] | None = None) -> int:
    parser = command.Parser(
        prog="python -m evojax_morph.mjcf",
        description="Compile a genome file to MuJoCo MJCF (view with: python -m mujoco.viewer --mjcf OUT.xml).",
    )
    parser.add_argument("genome", help="genome JSON file (format evojax-morph/genome@1)")
    parser.add_argument("-o", "--output", help="write the MJCF here instead of printing it (missing folders "
                                               "are created)")
    parser.add_argument("--self-collision", action="store_true", help="let segments collide with each other")
    parser.add_argument("--padded", metavar="LEGSxSEGS", help="emit the padded template form, e.g. 6x4")
    args = parser.parse_args(argv)
    try:
        if args.output:
            files.check_output_file(args.output)
        capacity = _parse_capacity(args.padded) if args.padded else None
        try:
            genome = G.load(args.genome, capacity)
        except G.GenomeError as e:  # a field's error names the field; say which file too
            text = errors.one_line(e)
            raise G.GenomeError(text if text.startswith(args.genome) else f"{args.genome}: {text}") from None
        xml = to_mjcf(genome, Physics(self_collision=args.self_collision), capacity)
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


def _parse_capacity(text: str) -> G.Capacity:
    try:
        legs, segs = (int(v) for v in text.lower().split("x"))
        return G.Capacity(max_legs=legs, max_segments=segs)
    except ValueError:
        raise G.GenomeError(f"--padded: must look like 6x4 (legs x segments), got {text!r}") from None
