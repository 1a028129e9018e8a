"""Config sections as plain data: dict <-> dataclass, command-line values, field paths.

Every section of a run's config (``config.RunConfig``'s ``run``, ``env``, ``td3`` and
``evolve``, and the dataclasses they nest: ``env.capacity``, ``env.physics``) is a frozen
dataclass defined in its own layer, each field declared once with :func:`setting`: its
default, its help text and what its value must be (choices, bounds) beyond its type hint.
:func:`check_fields`, first in every section's ``__post_init__``, checks them all; the
section then checks only what involves several fields. This module reads and writes any
section without knowing which: :func:`to_dict` / :func:`from_dict` (every error a
``ConfigError`` naming the field's dotted path), :func:`leaf_fields` (what the command line
offers), :func:`field_help` and :func:`field_choices` (what it says of them),
:func:`parse_cli_value`, :func:`nest` and :func:`get_path`. A section whose older files hold
fields that are no longer fields translates them first: its class's ``upgrade(data, base)``,
if it has one (``config.RunConfig``'s). Imports nothing of the package but ``errors``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from typing import Any

from evojax_morph import errors
from evojax_morph.errors import ConfigError


# ---------------------------------------------------------------------------------------
# dict <-> dataclass, with field paths in every error


def to_dict(obj) -> Any:
    """A config dataclass (or a value of one) as JSON-ready data: tuples as lists."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_dict(v) for v in obj]
    return obj


def from_dict(cls, data: dict, base=None, path: str = ""):
    """Build ``cls`` from a (partial) dict on top of ``base`` (or the defaults)."""
    base = base if base is not None else cls()
    if not isinstance(data, dict):
        raise ConfigError(path or "config", f"must be an object, got {type(data).__name__}")
    if hasattr(cls, "upgrade"):  # an older file's retired fields, translated
        data = cls.upgrade(data, base)
    names = {f.name: f for f in dataclasses.fields(cls)}
    hints = _hints(cls)
    changes = {}
    for key, value in data.items():
        p = f"{path}.{key}" if path else key
        if key not in names:
            close = errors.suggest(str(key), names)
            mean = errors.did_you_mean([f"{path}.{c}" if path else c for c in close]) + " " if close else ""
            raise ConfigError(p, f"unknown field ({mean}allowed: {', '.join(names)})")
        current = getattr(base, key)
        if dataclasses.is_dataclass(current):
            changes[key] = from_dict(type(current), value, current, p)
        else:
            changes[key] = _coerce(value, hints[key], p)
    try:
        return dataclasses.replace(base, **changes)
    except ConfigError as e:  # a section names its fields from itself ("physics.timestep")
        raise e.under(path) from None


def _coerce(value, hint, path):
    """A JSON value as the field's type: lists as tuples, integers as floats where the field
    is a float; ConfigError at ``path`` for a value of the wrong kind."""
    hint, optional = _unwrap(hint)
    if value is None and optional:
        return None
    if typing.get_origin(hint) is tuple:
        problem = _tuple_problem(value, hint, (list, tuple))
        if problem:
            raise ConfigError(path, problem)
        inner = _item_hint(hint)
        return tuple(_coerce(v, inner, f"{path}[{i}]") for i, v in enumerate(value))
    problem = _kind_problem(value, hint)
    if problem:
        raise ConfigError(path, problem)
    return float(value) if hint is float else value


# ---------------------------------------------------------------------------------------
# A field declared once: default, help and checks


@dataclasses.dataclass(frozen=True)
class Rule:
    """What a :func:`setting`'s value must be beyond its type hint. For a tuple field the
    bounds, ``choices`` and ``check`` hold for each item, ``nonempty`` and ``order`` for the
    whole: ``order`` "<" or "<=" between a pair's low and high."""

    choices: tuple | None = None
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    nonempty: bool = False
    order: str | None = None
    check: tuple | None = None  # (predicate, "must be ...")
    why: str | None = None  # said after what the value must be: "must be >= 2 (breeding takes a pair)"

    def item_problem(self, value) -> str | None:
        """What a (type-checked) scalar value breaks of this rule, or None."""
        if self.choices is not None and value not in self.choices:
            return f"must be {_listed(self.choices)}"
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not self._within(value):
                return f"must be {self.bounds()}"
            if not math.isfinite(value):
                return "must be finite"
        if self.check is not None and not self.check[0](value):
            return self.check[1]
        return None

    def _within(self, v) -> bool:
        # written so that NaN is outside every bound
        return ((self.ge is None or v >= self.ge) and (self.gt is None or v > self.gt)
                and (self.le is None or v <= self.le) and (self.lt is None or v < self.lt))

    def bounds(self) -> str:
        """The bounds in words: ">= 1", "in (0, 1]"."""
        low = ("[", self.ge) if self.ge is not None else ("(", self.gt) if self.gt is not None else None
        high = ("]", self.le) if self.le is not None else (")", self.lt) if self.lt is not None else None
        if low and high:
            return f"in {low[0]}{low[1]:g}, {high[1]:g}{high[0]}"
        if low:
            return f"{'>=' if low[0] == '[' else '>'} {low[1]:g}"
        return f"{'<=' if high[0] == ']' else '<'} {high[1]:g}"


def setting(default, help: str, *, short: str | None = None, **rule):
    """A config field, declared once: its default, what the command line says of it (``help``:
    ``--help-all``, and ``--help`` for the common fields; ``short``: ``--help``'s line where
    ``help`` runs long) and what its value must be beyond its type hint (``rule``: the
    keywords of :class:`Rule`, such as ``choices=...``, ``ge=1``, ``gt=0, le=1``).
    :func:`check_fields` checks them, :func:`field_help` and :func:`field_choices` read
    them back."""
    return dataclasses.field(default=default, metadata={"help": help, "short": short, "rule": Rule(**rule)})


NO_RULE = Rule()


def check_fields(obj, section: str) -> None:
    """ConfigError ``("SECTION.FIELD", "must be ..., got ...")`` for the first field of the
    config dataclass ``obj`` whose value is not of its type hint (an int, not a bool; a finite
    number; a tuple of them...) or breaks its :func:`setting`'s rule. Every section's
    ``__post_init__`` calls it first, then checks only what depends on several fields. Lists
    given for tuple fields become tuples (a JSON config gives lists)."""
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, list) and typing.get_origin(_unwrap(hints[f.name])[0]) is tuple:
            value = tuple(value)
            object.__setattr__(obj, f.name, value)  # frozen: set while being built
        problem = _problem(value, hints[f.name], f.metadata.get("rule", NO_RULE), f"{section}.{f.name}")
        if problem:
            raise ConfigError(*problem)


def _problem(value, hint, rule: Rule, path: str) -> tuple[str, str] | None:
    """(path, "must be ..., got ...") of what ``value`` breaks, or None."""
    hint, optional = _unwrap(hint)
    if value is None and optional:
        return None
    if dataclasses.is_dataclass(hint):  # a nested section: it checked itself when built
        ok = isinstance(value, hint)
        return None if ok else (path, f"must be a {hint.__name__}, got {value!r}")
    if typing.get_origin(hint) is tuple:
        return _tuple_field_problem(value, hint, rule, path)
    what = _kind_problem(value, hint) or _said(rule, rule.item_problem(value), value)
    return (path, what) if what else None


def _tuple_field_problem(value, hint, rule: Rule, path: str) -> tuple[str, str] | None:
    problem = _tuple_problem(value, hint, (tuple,))
    if problem:
        return path, problem
    if rule.nonempty and not value:
        return path, f"must not be empty, got {value!r}"
    inner = _item_hint(hint)
    for i, item in enumerate(value):
        found = _problem(item, inner, rule, f"{path}[{i}]")
        if found:
            return found
    if rule.order is not None and not _ordered(value, rule.order):
        return path, f"must satisfy low {rule.order} high, got {value!r}"
    return None


def _ordered(pair, op: str) -> bool:
    low, high = pair
    return low < high if op == "<" else low <= high


def _said(rule: Rule, what: str | None, value) -> str | None:
    """``what`` the value must be, with the rule's reason and the value given."""
    if what is None:
        return None
    return f"{what} ({rule.why}), got {value!r}" if rule.why else f"{what}, got {value!r}"


def _listed(choices) -> str:
    """'a', 'b' or 'c'."""
    names = [repr(c) for c in choices]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


_KINDS = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def _kind_problem(value, hint) -> str | None:
    """"must be an integer, got ..." for a value not of the scalar type ``hint``, else None."""
    if hint not in _KINDS:
        return None
    if hint is bool:
        ok = isinstance(value, bool)
    elif hint is str:
        ok = isinstance(value, str)
    else:  # a bool is an int to Python, never a number to a config
        ok = isinstance(value, int if hint is int else (int, float)) and not isinstance(value, bool)
    return None if ok else f"must be {_KINDS[hint]}, got {value!r}"


def _tuple_problem(value, hint, kinds) -> str | None:
    """"must be a list ..." for a value that is no tuple of ``hint``'s length, else None."""
    if not isinstance(value, kinds):
        return f"must be a list, got {value!r}"
    args = typing.get_args(hint)
    if args and Ellipsis not in args and len(value) != len(args):  # a pair such as [low, high]
        return f"must be a list of {len(args)} values, got {len(value)}: {list(value)!r}"
    return None


def _item_hint(hint):
    args = typing.get_args(hint)
    return args[0] if args else float


def _unwrap(hint):
    """(the hint without its None, whether None is allowed): Optional[X] and X | None as X."""
    args = typing.get_args(hint)
    if type(None) in args:
        return next(a for a in args if a is not type(None)), True
    return hint, False


_HINTS: dict[type, dict] = {}


def _hints(cls) -> dict:
    """``cls``'s resolved type hints (a section's are read every time one is built: kept)."""
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _leaves(cfg, path: str = ""):
    """(path, dataclasses.Field, value, type hint) of every leaf field of the config
    dataclass ``cfg``, nested sections walked into."""
    hints = _hints(type(cfg))
    for f in dataclasses.fields(cfg):
        p = f"{path}.{f.name}" if path else f.name
        v = getattr(cfg, f.name)
        if dataclasses.is_dataclass(v):
            yield from _leaves(v, p)
        else:
            yield p, f, v, hints[f.name]


def field_help(cfg) -> dict[str, tuple[str | None, str | None]]:
    """{path: (help, short)} of every leaf field of the config dataclass ``cfg`` (None where
    a field has no :func:`setting` text)."""
    return {p: (f.metadata.get("help"), f.metadata.get("short")) for p, f, _, _ in _leaves(cfg)}


def field_choices(cfg) -> dict[str, tuple]:
    """{path: allowed values} of every leaf field of ``cfg`` whose :func:`setting` lists them."""
    rules = {p: f.metadata.get("rule", NO_RULE) for p, f, _, _ in _leaves(cfg)}
    return {p: rule.choices for p, rule in rules.items() if rule.choices is not None}


def leaf_fields(cfg):
    """(path, value, type hint) of every leaf field, for the CLI."""
    for p, _, v, hint in _leaves(cfg):
        yield p, v, hint


def parse_cli_value(text: str, hint, path: str):
    """A CLI string for a field: JSON when it parses (numbers, lists, null), else a string."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        value = text
    if hint is str or (typing.get_origin(hint) is None and hint is str):
        value = text
    if hint is float and isinstance(value, int):
        value = float(value)
    if _is_tuple(hint) and isinstance(value, str) and "," in value:  # 1,4 as [1, 4]; ant,b.json
        value = [_json_or_text(part.strip()) for part in value.split(",")]
    if typing.get_args(hint)[:1] == (str,) and typing.get_origin(hint) is tuple and isinstance(value, str):
        value = [value]  # one string for a list of strings: --evolve.seed_genomes ant
    return value


def _is_tuple(hint) -> bool:
    return typing.get_origin(hint) is tuple or any(typing.get_origin(a) is tuple for a in typing.get_args(hint))


def _json_or_text(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def nest(flat: dict[str, Any]) -> dict:
    out: dict = {}
    for path, v in flat.items():
        node = out
        *parents, last = path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = v
    return out


def get_path(cfg, path: str):
    """The value of the leaf field ``path`` (e.g. "td3.batch_size") of a config."""
    for name in path.split("."):
        cfg = getattr(cfg, name)
    return cfg
