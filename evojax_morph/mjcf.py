"""``python -m evojax_morph.mjcf``: the mjcf command (``cli/mjcf.py``), as ``python -m evojax_morph mjcf``."""

from evojax_morph.cli import command, mjcf

if __name__ == "__main__":
    command.end(mjcf.main())
