"""``python -m evojax_morph pack RUN_DIR OUT [--part-mib N] [--resume-only]`` and
``python -m evojax_morph unpack ARCHIVE [PART ...] RUN_DIR``: a run directory as one archive,
and back (``store/archive.py``)."""

from __future__ import annotations

import os

from evojax_morph.cli import command
from evojax_morph.store import rundir
from evojax_morph.store.archive import MIB, pack, unpack


def main_pack(argv=None) -> int:
    p = command.Parser(prog="python -m evojax_morph pack",
                       description="Write a run directory as one tar.gz archive (optionally in parts).")
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("out", metavar="OUT", help="the archive's file (with --part-mib: OUT.part000, OUT.part001, ...)")
    p.add_argument("--part-mib", type=float, metavar="N", help="split into parts of at most N MiB each")
    p.add_argument("--resume-only", action="store_true",
                   help="only what --resume needs: config, checkpoint, metrics and the last generation")
    args = p.parse_args(argv)
    try:
        written = pack(args.run_dir, args.out, args.part_mib, args.resume_only)
    except rundir.RunDirError as e:
        return command.fail(e)
    size = sum(os.path.getsize(f) for f in written)
    what = written[0] if len(written) == 1 else f"{written[0]} .. {written[-1]} ({len(written)} parts)"
    print(f"{what}: {args.run_dir}{' (resume only)' if args.resume_only else ''}, {size / MIB:.1f} MiB")
    return 0


def main_unpack(argv=None) -> int:
    p = command.Parser(prog="python -m evojax_morph unpack", description="Restore a run directory from an archive of pack.")
    p.add_argument("paths", nargs="+", metavar="ARCHIVE [PART ...] RUN_DIR",
                   help="the archive (or its parts in order; ARCHIVE alone finds ARCHIVE.part000, ...), then the "
                        "new run directory")
    args = p.parse_args(argv)
    if len(args.paths) < 2:
        return command.fail("unpack needs an archive and a run directory: unpack ARCHIVE [PART ...] RUN_DIR")
    *archives, run_dir = args.paths
    try:
        manifest = unpack(archives, run_dir)
    except rundir.RunDirError as e:
        return command.fail(e)
    done = manifest.get("generations")
    print(f"{run_dir}: {manifest['files']} files, {done} generation{'' if done == 1 else 's'} completed"
          f"{' (resume only)' if manifest.get('resume_only') else ''}; continue with python -m evojax_morph.train "
          f"--resume {run_dir}")
    return 0
