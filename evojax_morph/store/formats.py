"""How a run directory's text files are read and written: CSV cells that read back exactly
(:func:`float_text`, :func:`step_text`), and readers whose every error is a one-line
``RunDirError`` naming the path (:func:`read_json`, :func:`read_csv`, :func:`parse_float`,
:func:`parse_int`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any, Sequence

from evojax_morph.errors import one_line
from evojax_morph.store.rundir import RunDirError


def csv_text(fields: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(fields)
    w.writerows(rows)
    return buf.getvalue()


def step_text(x) -> str:
    x = float(x)
    return str(int(x)) if math.isfinite(x) and x == int(x) else repr(x)


def float_text(x) -> str:
    """A float as CSV text that ``float()`` reads back exactly (nan, inf, -inf included)."""
    return repr(float(x))


def read_text(path: str) -> str:
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except FileNotFoundError:
        raise RunDirError(f"{path}: missing") from None
    except (OSError, UnicodeDecodeError) as e:
        raise RunDirError(f"{path}: cannot read: {one_line(e)}") from None


def read_json(path: str) -> Any:
    text = read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise RunDirError(f"{path}: malformed JSON: {e.msg} (line {e.lineno}, column {e.colno})") from None
    except (ValueError, RecursionError) as e:
        raise RunDirError(f"{path}: malformed JSON: {one_line(e)}") from None


def read_csv(path: str, fields: Sequence[str], older: Sequence[str] | None = None) -> list[dict]:
    """The rows of a CSV file whose header is ``fields`` (or ``older``, the header an older
    version wrote)."""
    text = read_text(path)
    try:
        reader = csv.DictReader(io.StringIO(text))
        if reader.fieldnames is None or tuple(reader.fieldnames) not in (tuple(fields), tuple(older or fields)):
            raise RunDirError(f"{path}: header must be {','.join(fields)}, got {','.join(reader.fieldnames or [])!r}")
        rows = []
        for k, r in enumerate(reader):
            if None in r or any(v is None for v in r.values()):
                raise RunDirError(f"{path}: row {k + 2}: expected {len(fields)} columns")
            rows.append(r)
        return rows
    except csv.Error as e:
        raise RunDirError(f"{path}: malformed CSV: {one_line(e)}") from None


def parse_float(v: str, path: str, k: int) -> float:
    try:
        return float(v)
    except ValueError:
        raise RunDirError(f"{path}: row {k + 2}: not a number: {v!r}") from None


def parse_int(v: str, path: str, k: int) -> int:
    try:
        return int(v)
    except ValueError:
        pass
    try:
        f = float(v)
        if not math.isfinite(f) or f != int(f):
            raise ValueError
        return int(f)
    except ValueError:
        raise RunDirError(f"{path}: row {k + 2}: not an integer: {v!r}") from None
