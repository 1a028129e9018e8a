"""Config sections as plain data: dict <-> dataclass, command-line values, field paths.

Every section of a run's config (``config.RunConfig``'s ``run``, ``env``, ``td3`` and
``evolve``, and the dataclasses they nest: ``env.capacity``, ``env.physics``) is a frozen
dataclass defined in its own layer. This module reads and writes any of them without knowing
which: :func:`to_dict` / :func:`from_dict` (every error a ``ConfigError`` naming the field's
dotted path), :func:`leaf_fields` (what the command line offers), :func:`parse_cli_value`,
:func:`nest` and :func:`get_path`; what the command line says of a field is written beside
it (:func:`described`) and read back by :func:`field_help`. A section whose older files hold fields that are no longer
fields translates them first: its class's ``upgrade(data, base)``, if it has one
(``config.RunConfig``'s). Imports nothing of the package but ``errors``.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import typing
from typing import Any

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
    hints = typing.get_type_hints(cls)
    changes = {}
    for key, value in data.items():
        p = f"{path}.{key}" if path else key
        if key not in names:
            close = difflib.get_close_matches(str(key), list(names), n=1, cutoff=0.6)
            mean = f"did you mean {f'{path}.' if path else ''}{close[0]}? " if close else ""
            raise ConfigError(p, f"unknown field ({mean}allowed: {', '.join(names)})")
        current = getattr(base, key)
        if dataclasses.is_dataclass(current):
            changes[key] = from_dict(type(current), value, current, p)
        else:
            changes[key] = _coerce(value, hints[key], current, p)
    try:
        return dataclasses.replace(base, **changes)
    except ConfigError as e:
        raise e.under(path) from None
    except (ValueError, TypeError) as e:
        raise as_config_error(e, path) from None


def as_config_error(e: Exception, path: str) -> ConfigError:
    """A ConfigError for the plain ValueError of a dataclass that does not raise one
    (genome.Capacity's GenomeError, shared with genome files): its message starts with a
    dotted path, or with the name of the section at ``path`` ("capacity:")."""
    head, sep, rest = " ".join(str(e).split()).partition(": ")
    if sep and "." in head and " " not in head:
        return ConfigError(head, rest)
    if sep and head == path.rpartition(".")[2]:
        return ConfigError(path, rest)
    return ConfigError(path or "config", f"{head}{sep}{rest}")


def _coerce(value, hint, current, path):
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if value is None and type(None) in args:
        return None
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        hint = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(path, f"must be a list, got {value!r}")
        if args and Ellipsis not in args and len(value) != len(args):  # a pair such as [low, high]
            raise ConfigError(path, f"must be a list of {len(args)} values, got {len(value)}: {list(value)!r}")
        inner = args[0] if args else float
        return tuple(_coerce(v, inner, None, f"{path}[{i}]") for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(path, f"must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(path, f"must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(path, f"must be a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(path, f"must be a string, got {value!r}")
        return value
    return value


def described(default, help: str, short: str | None = None):
    """A config field with what the command line says of it, written once beside the field:
    ``help`` (``--help-all``; ``--help`` for the common fields) and ``short`` (``--help``'s
    line where ``help`` runs long). :func:`field_help` reads them back."""
    return dataclasses.field(default=default, metadata={"help": help, "short": short})


def field_help(cfg, path: str = "") -> dict[str, tuple[str | None, str | None]]:
    """{path: (help, short)} of every leaf field of the config dataclass ``cfg`` (None where
    a field has no :func:`described` text)."""
    out = {}
    for f in dataclasses.fields(cfg):
        p = f"{path}.{f.name}" if path else f.name
        v = getattr(cfg, f.name)
        if dataclasses.is_dataclass(v):
            out.update(field_help(v, p))
        else:
            out[p] = (f.metadata.get("help"), f.metadata.get("short"))
    return out


def leaf_fields(cfg, path: str = ""):
    """(path, value, type hint) of every leaf field, for the CLI."""
    hints = typing.get_type_hints(type(cfg))
    for f in dataclasses.fields(cfg):
        p = f"{path}.{f.name}" if path else f.name
        v = getattr(cfg, f.name)
        if dataclasses.is_dataclass(v):
            yield from leaf_fields(v, p)
        else:
            yield p, v, hints[f.name]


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
