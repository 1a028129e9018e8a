"""docs/options.md is `--help-all` as the command line prints it (the field help is written once,
beside each field, and read by both). Run this file as a script to rewrite the page."""

import os
import re
import shutil
import sys

DOC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "options.md")
FENCE = re.compile(r"```text\n(.*?)```\n", re.S)


def help_all_at_100_columns(monkeypatch=None) -> str:
    from evojax_morph.cli import help as H

    size = os.terminal_size((100, 24))
    if monkeypatch is not None:
        monkeypatch.setattr(shutil, "get_terminal_size", lambda *a, **k: size)
        return H.full_help()
    saved, shutil.get_terminal_size = shutil.get_terminal_size, lambda *a, **k: size
    try:
        return H.full_help()
    finally:
        shutil.get_terminal_size = saved


def test_options_page_is_help_all(monkeypatch):
    with open(DOC, encoding="utf-8") as f:
        page = FENCE.search(f.read())
    assert page, f"{DOC}: no ```text block"
    assert page.group(1) == help_all_at_100_columns(monkeypatch), (
        "docs/options.md differs from --help-all: run `python tests/test_options_doc.py` to rewrite it")


def test_every_field_is_on_the_page():
    from evojax_morph import config as C
    from evojax_morph import fields

    with open(DOC, encoding="utf-8") as f:
        page = f.read()
    missing = [p for p, _, _ in fields.leaf_fields(C.RunConfig()) if f"--{p} " not in page]
    assert not missing, missing


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    with open(DOC, encoding="utf-8") as f:
        text = f.read()
    with open(DOC, "w", encoding="utf-8") as f:
        f.write(FENCE.sub(lambda m: "```text\n" + help_all_at_100_columns() + "```\n", text, count=1))
    print(f"wrote {DOC}")
