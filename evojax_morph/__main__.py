"""``python -m evojax_morph COMMAND ...``: every command under one name (``cli/main.py``)."""

from evojax_morph.cli import command, main

if __name__ == "__main__":
    command.end(main.main())
