"""Genomes: a body plus legs made of jointed segments, and their JSON file format.

A genome is the seed paper's representation made explicit and typed:

    Genome(body=Body(...), legs=(Leg(attach=(x, y, z), segments=(Segment(...), ...)), ...))

Everything is a frozen dataclass of plain Python values, so genomes hash, compare
exactly and round-trip through JSON without loss. Angles are in degrees, lengths in
metres, all vectors in the torso frame.

The file format (``evojax-morph/genome@1``) is documented in docs/genome.md; ``load`` and
``parse`` validate everything and raise :class:`GenomeError` naming the bad field's path,
e.g. ``legs[2].segments[0].radius: must be > 0, got -0.1``.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import os
import re
from dataclasses import dataclass
from typing import Any, Literal

from evojax_morph.files import atomic_write
from evojax_morph.fields import check_fields, setting

FORMAT = "evojax-morph/genome@1"
DEFAULT_GEAR = 100.0  # the seed's motor gear; the hand-designed Ant uses 150
BODY_SHAPES = ("sphere", "capsule")
JOINT_TYPES = ("hinge", "ball")

Vec3 = tuple[float, float, float]


class GenomeError(ValueError):
    """A genome (or genome file) is invalid. The message starts with the field path."""


class CapacityError(GenomeError):
    """A genome with more legs or segments than the capacity it must fit: ``limit`` names the
    Capacity field (``max_legs`` or ``max_segments``), ``needed`` the value that would hold
    it, so that a command can say which of its options raises it."""

    def __init__(self, message: str, limit: str, needed: int):
        super().__init__(message)
        self.limit, self.needed = limit, needed


@dataclass(frozen=True)
class Capacity:
    """Structural limits of the padded template every genome must fit into.

    The defaults cover the seed's initial ranges (1-5 legs, 1-4 segments) and what
    breeding two such parents commonly yields. Operators never exceed them.
    """

    max_legs: int = setting(6, "legs of the padded template every genome fits into", ge=1)
    max_segments: int = setting(4, "segments per leg of the padded template", ge=1)

    def __post_init__(self):
        # a config section (a run's env.capacity): a ConfigError naming the field, as every section's
        check_fields(self, "capacity")

    @property
    def slots(self) -> int:
        """Number of segment slots (one action per slot)."""
        return self.max_legs * self.max_segments


@dataclass(frozen=True)
class Body:
    shape: Literal["sphere", "capsule"]
    radius: float
    length: float | None = None  # capsules only: full length of the axis along x

    @property
    def extent(self) -> float:
        """The seed's attachment radius basis: sphere radius or half the capsule length."""
        return self.radius if self.shape == "sphere" else self.length / 2


@dataclass(frozen=True)
class Segment:
    length: float
    radius: float
    joint: Literal["hinge", "ball"]
    axis: Vec3 | None = None  # hinges only, torso frame, need not be unit length
    range: tuple[float, float] | None = None  # degrees; None = unrestricted; ball: (0, cone)
    gear: float = DEFAULT_GEAR


@dataclass(frozen=True)
class Leg:
    attach: Vec3
    segments: tuple[Segment, ...]


@dataclass(frozen=True)
class Genome:
    """A body: its torso (``body``) and its legs, each a chain of segments. Frozen, so it
    compares and hashes by value (a genome read back from a run equals the one written)."""

    body: Body
    legs: tuple[Leg, ...]

    @property
    def num_segments(self) -> int:
        return sum(len(leg.segments) for leg in self.legs)

    def replace(self, **changes) -> "Genome":
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------------------------------
# Serialisation


def to_dict(genome: Genome) -> dict[str, Any]:
    """The canonical JSON-ready form: every field written, in a fixed order."""
    body: dict[str, Any] = {"shape": genome.body.shape, "radius": genome.body.radius}
    if genome.body.shape == "capsule":
        body["length"] = genome.body.length
    legs = []
    for leg in genome.legs:
        segments = []
        for s in leg.segments:
            seg: dict[str, Any] = {"length": s.length, "radius": s.radius, "joint": s.joint}
            if s.joint == "hinge":
                seg["axis"] = list(s.axis)
            seg["range"] = None if s.range is None else list(s.range)
            seg["gear"] = s.gear
            segments.append(seg)
        legs.append({"attach": list(leg.attach), "segments": segments})
    return {"format": FORMAT, "body": body, "legs": legs}


def dumps(genome: Genome) -> str:
    """Canonical JSON text; ``parse(dumps(g)) == g`` exactly (floats are written by repr)."""
    text = json.dumps(to_dict(genome), indent=1)
    # Keep number lists (vectors, ranges) on one line, so files stay readable by hand.
    return _NUMBER_LIST.sub(lambda m: "[" + ", ".join(m.group(1).split()).replace(",,", ",") + "]", text) + "\n"


_NUMBER_LIST = re.compile(r"\[\s*((?:-?[\d.eE+-]+,?\s*)+)\]")


def save(genome: Genome, path: str | os.PathLike) -> None:
    """Write a genome file atomically (a partial file is never left behind)."""
    atomic_write(path, dumps(genome))


def parse(text: str, capacity: Capacity | None = None, *, source: str = "genome") -> Genome:
    """Parse and validate genome JSON text. Raises GenomeError."""
    try:
        # json reads NaN/Infinity literals as floats; from_dict then rejects them with the
        # field's path (a genome never may hold a non-finite number).
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise GenomeError(f"{source}: malformed JSON: {e.msg} (line {e.lineno}, column {e.colno})") from None
    except (ValueError, RecursionError) as e:  # e.g. a 5000-digit integer, or nesting too deep
        raise GenomeError(f"{source}: malformed JSON: {e}") from None
    return from_dict(data, capacity)


def load(path: str | os.PathLike, capacity: Capacity | None = None) -> Genome:
    """Load and validate a genome file. Raises GenomeError (also for unreadable files)."""
    try:
        with open(path) as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise GenomeError(f"{os.fspath(path)}: cannot read genome file: {e}") from None
    return parse(text, capacity, source=os.fspath(path))


# ---------------------------------------------------------------------------------------
# Validation: from untrusted dicts to typed genomes


def from_dict(data: Any, capacity: Capacity | None = None) -> Genome:
    """Validate a decoded JSON object and build the Genome. Raises GenomeError."""
    obj = _Obj(data, "", {"format", "body", "legs"}, {"format", "body", "legs"})
    fmt = obj.get("format")
    if fmt != FORMAT:
        raise GenomeError(f"format: must be {FORMAT!r}, got {fmt!r}")
    body = _body(obj.get("body"), "body")
    legs_raw = obj.get("legs")
    if not isinstance(legs_raw, list):
        raise GenomeError(f"legs: must be a list, got {_typename(legs_raw)}")
    legs = tuple(_leg(leg, f"legs[{i}]") for i, leg in enumerate(legs_raw))
    genome = Genome(body=body, legs=legs)
    validate(genome, capacity)
    return genome


def validate(genome: Genome, capacity: Capacity | None = None) -> Genome:
    """Check a typed genome's values (sizes, ranges, axes, capacity). Returns it unchanged."""
    b = genome.body
    if b.shape not in BODY_SHAPES:
        raise GenomeError(f"body.shape: must be one of {list(BODY_SHAPES)}, got {b.shape!r}")
    _positive(b.radius, "body.radius")
    if b.shape == "capsule":
        _positive(b.length, "body.length")
    elif b.length is not None:
        raise GenomeError("body.length: only capsules have a length")
    if not genome.legs:
        raise GenomeError("legs: a genome needs at least one leg, got 0")
    if capacity is not None and len(genome.legs) > capacity.max_legs:
        raise CapacityError(f"legs: {len(genome.legs)} legs exceed the capacity of {capacity.max_legs}",
                            "max_legs", len(genome.legs))
    for i, leg in enumerate(genome.legs):
        p = f"legs[{i}]"
        _vec3(leg.attach, f"{p}.attach")
        if not leg.segments:
            raise GenomeError(f"{p}.segments: a leg needs at least one segment, got 0")
        if capacity is not None and len(leg.segments) > capacity.max_segments:
            raise CapacityError(f"{p}.segments: {len(leg.segments)} segments exceed the capacity of "
                                f"{capacity.max_segments}", "max_segments", len(leg.segments))
        if _distance_to_axis_point(b, leg.attach) < 1e-6:
            raise GenomeError(f"{p}.attach: coincides with the body centre line; the connector needs length")
        for j, s in enumerate(leg.segments):
            _segment_values(s, f"{p}.segments[{j}]")
    return genome


def _segment_values(s: Segment, p: str) -> None:
    _positive(s.length, f"{p}.length")
    _positive(s.radius, f"{p}.radius")
    _positive(s.gear, f"{p}.gear")
    if s.joint not in JOINT_TYPES:
        raise GenomeError(f"{p}.joint: must be one of {list(JOINT_TYPES)}, got {s.joint!r}")
    if s.joint == "hinge":
        if s.axis is None:
            raise GenomeError(f"{p}.axis: required for a hinge joint")
        _vec3(s.axis, f"{p}.axis")
        if math.hypot(*s.axis) < 1e-9:
            raise GenomeError(f"{p}.axis: must not be the zero vector, got {list(s.axis)}")
    elif s.axis is not None:
        raise GenomeError(f"{p}.axis: only hinge joints have an axis (a ball joint rotates freely)")
    if s.range is None:
        return
    lo, hi = s.range
    for k, v in enumerate(s.range):
        _finite(v, f"{p}.range[{k}]")
    if s.joint == "ball":
        if lo != 0:
            raise GenomeError(f"{p}.range[0]: a ball joint's range is [0, cone angle], got lower {lo}")
        if not 0 < hi <= 180:
            raise GenomeError(f"{p}.range[1]: a ball joint's cone angle must be in (0, 180], got {hi}")
    elif not lo < hi:
        raise GenomeError(f"{p}.range: lower must be < upper, got [{lo}, {hi}]")


def connector_start(body: Body, attach: Vec3) -> Vec3:
    """Where a leg's rigid connector leaves the body: its centre, or nearest axis point."""
    if body.shape == "sphere":
        return (0.0, 0.0, 0.0)
    half = body.length / 2
    return (min(max(attach[0], -half), half), 0.0, 0.0)


def _distance_to_axis_point(body: Body, attach: Vec3) -> float:
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (body.radius, body.length or 0.0)):
        return math.inf  # body errors are reported first
    start = connector_start(body, attach)
    return math.dist(start, attach)


def _body(raw: Any, p: str) -> Body:
    obj = _Obj(raw, p, {"shape", "radius", "length"}, {"shape", "radius"})
    shape = obj.get("shape")
    if shape not in BODY_SHAPES:
        raise GenomeError(f"{p}.shape: must be one of {list(BODY_SHAPES)}, got {shape!r}")
    if shape == "capsule" and "length" not in obj.raw:
        raise GenomeError(f"{p}.length: required for a capsule body")
    if shape == "sphere" and "length" in obj.raw:
        raise GenomeError(f"{p}.length: unknown field for a sphere body")
    length = obj.number("length") if shape == "capsule" else None
    return Body(shape=shape, radius=obj.number("radius"), length=length)


def _leg(raw: Any, p: str) -> Leg:
    obj = _Obj(raw, p, {"attach", "segments"}, {"attach", "segments"})
    segments = obj.get("segments")
    if not isinstance(segments, list):
        raise GenomeError(f"{p}.segments: must be a list, got {_typename(segments)}")
    return Leg(
        attach=obj.vec3("attach"),
        segments=tuple(_segment(s, f"{p}.segments[{j}]") for j, s in enumerate(segments)),
    )


def _segment(raw: Any, p: str) -> Segment:
    obj = _Obj(raw, p, {"length", "radius", "joint", "axis", "range", "gear"}, {"length", "radius", "joint"})
    joint = obj.get("joint")
    if joint not in JOINT_TYPES:
        raise GenomeError(f"{p}.joint: must be one of {list(JOINT_TYPES)}, got {joint!r}")
    axis = obj.vec3("axis") if "axis" in obj.raw else None
    rng = obj.raw.get("range")
    if rng is not None:
        if not isinstance(rng, list) or len(rng) != 2:
            raise GenomeError(f"{p}.range: must be null or a list of 2 numbers (degrees), got {rng!r}")
        rng = tuple(_number(v, f"{p}.range[{k}]") for k, v in enumerate(rng))
    gear = obj.number("gear") if "gear" in obj.raw else DEFAULT_GEAR
    return Segment(
        length=obj.number("length"), radius=obj.number("radius"), joint=joint, axis=axis, range=rng, gear=gear
    )


class _Obj:
    """A JSON object being validated: checks unknown/missing keys, typed getters."""

    def __init__(self, raw: Any, path: str, allowed: set[str], required: set[str]):
        where = path or "genome"
        if not isinstance(raw, dict):
            raise GenomeError(f"{where}: must be an object, got {_typename(raw)}")
        for key in raw:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), sorted(allowed), n=1, cutoff=0.6)
                mean = f"did you mean {close[0]}? " if close else ""
                raise GenomeError(f"{_join(path, key)}: unknown field ({mean}allowed: {', '.join(sorted(allowed))})")
        for key in sorted(required):
            if key not in raw:
                raise GenomeError(f"{_join(path, key)}: missing required field")
        self.raw, self.path = raw, path

    def get(self, key: str) -> Any:
        return self.raw.get(key)

    def number(self, key: str) -> float:
        return _number(self.raw.get(key), _join(self.path, key))

    def vec3(self, key: str) -> Vec3:
        v = self.raw.get(key)
        p = _join(self.path, key)
        if not isinstance(v, list) or len(v) != 3:
            raise GenomeError(f"{p}: must be a list of 3 numbers, got {v!r}")
        return tuple(_number(x, f"{p}[{k}]") for k, x in enumerate(v))


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _typename(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(v), type(v).__name__
    )


def _number(v: Any, p: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise GenomeError(f"{p}: must be a number, got {_typename(v)} {v!r}")
    try:
        f = float(v)
    except OverflowError:  # an integer beyond the float range
        raise GenomeError(f"{p}: must be finite, got an integer of {len(str(abs(v)))} digits") from None
    return _finite(f, p)


def _finite(v: Any, p: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise GenomeError(f"{p}: must be a number, got {_typename(v)} {v!r}")
    if not math.isfinite(v):
        raise GenomeError(f"{p}: must be finite, got {v}")
    return v


def _positive(v: Any, p: str) -> float:
    _finite(v, p)
    if not v > 0:
        raise GenomeError(f"{p}: must be > 0, got {v}")
    return v


def _vec3(v: Any, p: str) -> Vec3:
    if not isinstance(v, tuple) or len(v) != 3:
        raise GenomeError(f"{p}: must be 3 numbers, got {v!r}")
    for k, x in enumerate(v):
        _finite(x, f"{p}[{k}]")
    return v


# ---------------------------------------------------------------------------------------
# The hand-designed Ant, shipped as a genome file


ANT_PATH = os.path.join(os.path.dirname(os.path.dirname(__file__)), "assets", "ant.json")  # the package's assets/


def ant() -> Genome:
    """Gymnasium's Ant as a genome (torso sphere 0.25, 4 legs of hip + ankle hinges, gear 150)."""
    return load(ANT_PATH)


def examples() -> list[Genome]:
    """Hand-made genomes covering every kind the template holds: the Ant; a capsule body
    with ball and hinge joints, restricted and free; a sphere with free and restricted
    hinges; a ball-only leg. Used by the fidelity tests and benchmarks."""
    S = Segment
    return [
        ant(),
        Genome(
            Body("capsule", 0.08, 0.75),
            (
                Leg((0.4, 0.1, 0.0), (S(0.3, 0.08, "ball", None, (0, 60)), S(0.3, 0.08, "hinge", (1, 2, 0.5)))),
                Leg((-0.4, -0.1, -0.1), (S(0.4, 0.08, "ball"),)),
                Leg((0.0, 0.3, 0.1), (S(0.2, 0.08, "hinge", (0, 0, 1), (-40, 50)), S(0.2, 0.08, "ball", None, (0, 30)))),
            ),
        ),
        Genome(
            Body("sphere", 0.2),
            (
                Leg((0.25, 0, 0), (S(0.4, 0.08, "hinge", (0, 1, 0)),)),
                Leg((-0.2, 0.1, 0), (S(0.4, 0.08, "hinge", (0.3, 1, 1)), S(0.2, 0.08, "hinge", (1, 0, 0), (-20, 20)))),
            ),
        ),
        Genome(Body("sphere", 0.3), (Leg((0.0, -0.3, 0.05), (S(0.5, 0.08, "ball", None, (0, 90)),) * 3),)),
    ]


def examples_many_legs() -> list[Genome]:
    """Hand-made genomes with more legs than ``examples()`` (which has at most four): a
    five-legged sphere and a six-legged capsule (a hexapod), each mixing hinge and ball
    joints, restricted and free ranges, one to three segments per leg, and (the six-legged
    one) filling every leg slot of the default 6 x 4 template. Used by the fidelity test
    and ``benchmarks/fidelity.py``."""
    S = Segment

    def around(k: int, n: int, r: float, z: float = 0.0) -> Vec3:
        a = 2 * math.pi * k / n
        return (round(r * math.cos(a), 6), round(r * math.sin(a), 6), z)

    five = Genome(
        Body("sphere", 0.22),
        (
            Leg(around(0, 5, 0.24), (S(0.25, 0.07, "hinge", (0, 0, 1), (-30, 30)), S(0.4, 0.07, "hinge", (0, 1, 0), (30, 70)))),
            Leg(around(1, 5, 0.24), (S(0.3, 0.07, "ball", None, (0, 45)), S(0.35, 0.07, "hinge", (-0.95, 0.31, 0), (-60, 20)))),
            Leg(around(2, 5, 0.24, 0.05), (S(0.3, 0.07, "hinge", (0, 0, 1)), S(0.3, 0.07, "ball"))),
            Leg(around(3, 5, 0.24), (S(0.45, 0.07, "ball", None, (0, 60)),)),
            Leg(around(4, 5, 0.24, -0.05), (S(0.2, 0.07, "hinge", (0, 0, 1), (-40, 50)), S(0.25, 0.07, "ball", None, (0, 30)),
                                           S(0.25, 0.07, "hinge", (0.81, 0.59, 0), (-30, 30)))),
        ),
    )
    six = Genome(
        Body("capsule", 0.1, 0.8),
        (
            Leg((0.35, 0.12, 0.0), (S(0.2, 0.06, "hinge", (0, 0, 1), (-25, 25)), S(0.35, 0.06, "hinge", (1, 0, 0), (20, 60)))),
            Leg((0.0, 0.12, 0.0), (S(0.25, 0.06, "ball", None, (0, 40)), S(0.3, 0.06, "hinge", (1, 0, 0), (-50, 10)))),
            Leg((-0.35, 0.12, 0.0), (S(0.2, 0.06, "hinge", (0, 0, 1)), S(0.25, 0.06, "ball", None, (0, 50)),
                                     S(0.2, 0.06, "hinge", (1, 0.2, 0), (-30, 30)))),
            Leg((0.35, -0.12, 0.0), (S(0.45, 0.06, "ball", None, (0, 70)),)),
            Leg((0.0, -0.12, 0.05), (S(0.25, 0.06, "hinge", (0, 0, 1), (-35, 35)), S(0.3, 0.06, "ball"))),
            Leg((-0.35, -0.12, 0.0), (S(0.2, 0.06, "ball", None, (0, 30)), S(0.2, 0.06, "hinge", (1, 0, 0.3)),
                                      S(0.2, 0.06, "hinge", (1, 0, 0), (-20, 40)))),
        ),
    )
    return [five, six]
