"""The train command's ``--help`` (the main options, the presets, the common fields) and
``--help-all`` (every config field: its description, default and allowed values)."""

from __future__ import annotations

import json
import shutil
import textwrap
import typing

from evojax_morph import config as C
from evojax_morph import errors, fields, tasks
from evojax_morph.cli.ctrl_c import PROG

SECTIONS = {"run": "what the evolution loop does", "env": "the task (env.task) and the body template",
            "td3": "the TD3 learner of every body", "evolve": "the evolution operators"}
COMMON_FIELDS = ("run.generations", "run.steps_per_generation", "run.survivors", "run.seed", "env.task",
                 "evolve.population", "evolve.selection", "run.inherit", "run.fitness", "td3.batch_size",
                 "td3.num_envs")


def _width() -> int:
    return max(60, min(shutil.get_terminal_size((100, 24)).columns, 120))


def _entry(left: str, text: str, indent: int = 2, column: int = 30) -> str:
    """An option and its description, argparse style (the description wrapped at the
    terminal's width, on the next line when the option is long; names such as walk-ant-v4 and
    --env.task are never broken at their hyphens)."""
    width = _width()
    lead = " " * indent + left
    pad = " " * column
    if len(lead) + 2 <= column:
        first = lead.ljust(column)
        return textwrap.fill(text, width, initial_indent=first, subsequent_indent=pad, break_on_hyphens=False)
    return lead + "\n" + textwrap.fill(text, width, initial_indent=pad, subsequent_indent=pad,
                                       break_on_hyphens=False)


def _metavar(path: str, hint, choices: dict) -> str:
    if path in choices:
        return "{" + ",".join(choices[path]) + "}"
    args = typing.get_args(hint)
    if type(None) in args:
        return _metavar(path, next(a for a in args if a is not type(None)), choices) + "|null"
    if typing.get_origin(hint) is tuple:
        inner = [_metavar(path, a, choices) for a in args if a is not Ellipsis]
        return "[" + ",".join(inner) + (",..." if Ellipsis in args else "") + "]"
    return {bool: "{true,false}", int: "N", float: "X", str: "TEXT"}.get(hint, "V")


def _field_entries():
    """(path, metavar, description with defaults, --help's shorter description or None) of
    every field; the descriptions are the fields' own (``fields.setting``), env.task's
    followed by every registered task's summary."""
    smoke = C.preset("smoke")
    paper = {path: value for path, value, _ in fields.leaf_fields(C.preset("paper"))}
    described, choices = fields.field_help(smoke), C.choices()
    for path, value, hint in fields.leaf_fields(smoke):
        default = f"default {show(value)}"
        if paper[path] != value:
            default += f"; paper {show(paper[path])}"
        text, short = described[path]
        text = text or "(not described yet: give the field a fields.setting text)"
        if path == "env.task":
            text += ": " + ", ".join(f"{name} = {tasks.get(name).summary}" for name in tasks.names())
        yield path, _metavar(path, hint, choices), f"{text} ({default})", short and f"{short} ({default})"


def show(value) -> str:
    """A field value as the command line takes it."""
    return value if isinstance(value, str) else json.dumps(fields.to_dict(value))


def short_help() -> str:
    fields = {path: (mv, short or text) for path, mv, text, short in _field_entries()}
    lines = [
        f"usage: {PROG} [--preset NAME] [--config FILE] [--run-dir DIR] [--section.field V ...]",
        f"       {PROG} --resume RUN_DIR [--run.generations N] [--devices N] [--max-wall SECONDS]",
        "",
        "Evolve walking bodies: every body of a generation trains at once with TD3 on MJX.",
        "",
        "options:",
        _entry("--preset NAME", "the starting configuration (default smoke):"),
        *[_entry(name, C.PRESET_HELP[name], indent=4) for name in C.PRESETS],
        _entry("--config FILE", "JSON file of field values, nested like a run's config.json (applied after --preset)"),
        _entry("--run-dir DIR", "where the run is written (default runs/<preset>-<time>)"),
        _entry("--resume RUN_DIR", "continue a run from its checkpoint; only --run.generations and --devices may "
                                   "change"),
        _entry("--devices N", "devices the population is sharded over, 0 = every visible one (= --run.devices)"),
        _entry("--max-wall SECONDS", f"this job's wall time: stop cleanly at a chunk's end, exit {errors.EXIT_BUDGET}"),
        _entry("--baseline {ant,none}", "train the Ant in the same batch, or not (= --run.baseline)"),
        _entry("--section.field V", "set any config field, e.g. --td3.batch_size 512 --env.physics.integrator RK4"),
        _entry("--help-all", "every field, with its description, default and allowed values"),
        _entry("-h, --help", "this help"),
        "",
        "common fields (every field: --help-all):",
        *[_entry(f"--{p} {fields[p][0]}", fields[p][1]) for p in COMMON_FIELDS],
        "",
        "Ctrl-C stops after the current evaluation chunk (again: at once); completed generations stay saved.",
    ]
    return "\n".join(lines) + "\n"


def full_help() -> str:
    lines = [
        f"usage: {PROG} [--preset NAME] [--config FILE] [--run-dir DIR] [--section.field V ...]",
        "",
        textwrap.fill('Every config field: --section.field V on the command line, or {"section": {"field": V}} '
                      "in a --config file. Values are JSON (numbers, true/false, null, lists such as [64,64]); "
                      "defaults are the smoke preset's (no --preset), with the paper preset's where it differs.",
                      _width()),
    ]
    section = None
    for path, mv, text, _ in _field_entries():
        if path.split(".")[0] != section:
            section = path.split(".")[0]
            lines += ["", f"{section}: {SECTIONS[section]}"]
        lines.append(_entry(f"--{path} {mv}", text, column=38))
    return "\n".join(lines) + "\n"
