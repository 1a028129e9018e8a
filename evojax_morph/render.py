"""``python -m evojax_morph.render``: the render command (``cli/render.py``), as ``python -m evojax_morph render``."""

from evojax_morph.cli import command, render

if __name__ == "__main__":
    command.end(render.main())
