"""``python -m evojax_morph.report``: the report command (``cli/report.py``), as ``python -m evojax_morph report``."""

from evojax_morph.cli import command, report

if __name__ == "__main__":
    command.end(report.main())
