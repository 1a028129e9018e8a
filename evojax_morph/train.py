"""``python -m evojax_morph.train``: the train command (``cli/train.py``), as ``python -m evojax_morph train``."""

from evojax_morph.cli import command, train

if __name__ == "__main__":
    command.end(train.main())
