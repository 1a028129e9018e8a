"""Genome file format: exact round trips, the shipped Ant, and every kind of validation
error (each asserted with the field path its message must start with)."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from evojax_morph.evolve import operators
from evojax_morph.evolve import config as evolve_config
from evojax_morph.body import genome as G
from evojax_morph import errors

SETTINGS = settings(max_examples=150, deadline=None, database=None, derandomize=True)

README_EXAMPLE = (
    '{"format": "evojax-morph/genome@1", "body": {"shape": "sphere", "radius": 0.25}, "legs": [{"attach": '
    '[0.2, 0.2, 0.0], "segments": [{"length": 0.283, "radius": 0.08, "joint": "hinge", "axis": [0, 0, 1], '
    '"range": [-30, 30], "gear": 150}, {"length": 0.566, "radius": 0.08, "joint": "ball", "range": [0, 60]}]}]}'
)


def ant_text() -> str:
    with open(G.ANT_PATH) as f:
        return f.read()


def ant_dict() -> dict:
    return json.loads(ant_text())


def population(seed: int) -> list[G.Genome]:
    return operators.init_population(np.random.default_rng(seed), evolve_config.EvolveConfig())


# ---------------------------------------------------------------------------------------
# Round trips


def test_ant_round_trip():
    ant = G.ant()
    assert G.parse(G.dumps(ant)) == ant
    assert G.from_dict(G.to_dict(ant)) == ant


def test_shipped_ant_file_is_canonical():
    text = ant_text()
    assert G.dumps(G.parse(text)) == text
    assert '"attach": [0.2, 0.2, 0.0]' in text  # number lists stay on one line


@pytest.mark.parametrize("seed", range(5))
def test_population_round_trip(seed):
    for g in population(seed):
        text = G.dumps(g)
        assert G.parse(text) == g
        assert G.dumps(G.parse(text)) == text
        assert json.loads(text) == G.to_dict(g)


def test_save_load(tmp_path):
    genomes = [G.ant(), *population(7)[:4]]
    for k, g in enumerate(genomes):
        path = tmp_path / f"g{k}.json"
        G.save(g, path)
        assert G.load(path) == g
        assert G.load(str(path)) == g
        assert path.read_text() == G.dumps(g)
    # atomic write: no temporary files left behind
    assert sorted(os.listdir(tmp_path)) == sorted(f"g{k}.json" for k in range(len(genomes)))


def test_save_overwrites(tmp_path):
    path = tmp_path / "g.json"
    path.write_text("garbage")
    G.save(G.ant(), path)
    assert G.load(path) == G.ant()


def test_readme_example_parses():
    g = G.parse(README_EXAMPLE)
    assert g.body == G.Body("sphere", 0.25)
    (leg,) = g.legs
    assert leg.attach == (0.2, 0.2, 0.0)
    hinge, ball = leg.segments
    assert hinge == G.Segment(length=0.283, radius=0.08, joint="hinge", axis=(0.0, 0.0, 1.0), range=(-30.0, 30.0),
                              gear=150.0)
    assert ball == G.Segment(length=0.566, radius=0.08, joint="ball", range=(0.0, 60.0), gear=G.DEFAULT_GEAR)
    assert G.parse(G.dumps(g)) == g


def test_genomes_are_hashable_values():
    a, b = G.ant(), G.parse(ant_text())
    assert a == b and hash(a) == hash(b)
    assert len({a, b, *population(0)}) == 1 + len(set(population(0)))


def test_capsule_and_unrestricted_round_trip():
    g = G.Genome(
        body=G.Body("capsule", 0.08, 0.7),
        legs=(
            G.Leg((0.35, 0.0, 0.1), (G.Segment(0.3, 0.05, "ball", range=None, gear=80.0),
                                     G.Segment(0.2, 0.05, "hinge", axis=(1e-300, -2.5, 3e10), range=None))),
            G.Leg((-0.1, -0.09, -0.02), (G.Segment(0.1, 0.02, "ball", range=(0.0, 180.0)),)),
        ),
    )
    G.validate(g)
    assert G.parse(G.dumps(g)) == g


# Arbitrary finite floats (tiny, huge, negative zero, many digits) survive dumps/parse.
_pos = st.floats(min_value=0.0, max_value=1e300, exclude_min=True, allow_nan=False, allow_infinity=False)
_any = st.floats(min_value=-1e300, max_value=1e300, allow_nan=False, allow_infinity=False)
_vec = st.tuples(_any, _any, _any)


@st.composite
def _segments(draw):
    joint = draw(st.sampled_from(G.JOINT_TYPES))
    if joint == "hinge":
        axis = draw(_vec.filter(lambda v: math.hypot(*v) >= 1e-9))
        rng = draw(st.none() | st.tuples(_any, _any).map(lambda r: (min(r), max(r))).filter(lambda r: r[0] < r[1]))
    else:
        axis = None
        rng = draw(st.none() | st.floats(min_value=0.0, max_value=180.0, exclude_min=True).map(lambda c: (0.0, c)))
    return G.Segment(draw(_pos), draw(_pos), joint, axis=axis, range=rng, gear=draw(_pos))


@st.composite
def _genomes(draw):
    if draw(st.booleans()):
        body = G.Body("sphere", draw(_pos))
    else:
        body = G.Body("capsule", draw(_pos), draw(_pos))
    legs = tuple(
        G.Leg(draw(_vec), tuple(draw(st.lists(_segments(), min_size=1, max_size=4))))
        for _ in range(draw(st.integers(1, 6)))
    )
    return G.Genome(body, legs)


@SETTINGS
@given(_genomes())
def test_round_trip_property(g):
    try:
        G.validate(g, G.Capacity())
    except G.GenomeError:
        assume(False)
    text = G.dumps(g)
    assert G.parse(text, G.Capacity()) == g
    assert G.dumps(G.parse(text)) == text


# ---------------------------------------------------------------------------------------
# The shipped Ant


def test_ant_shape():
    ant = G.ant()
    assert ant.body == G.Body("sphere", 0.25)
    assert len(ant.legs) == 4 and ant.num_segments == 8
    for leg in ant.legs:
        assert len(leg.segments) == 2
        for s in leg.segments:
            assert s.joint == "hinge"
            assert s.gear == 150.0
            assert s.radius == 0.08
            assert s.range is not None
    assert {leg.attach for leg in ant.legs} == {(0.2, 0.2, 0.0), (-0.2, 0.2, 0.0), (-0.2, -0.2, 0.0), (0.2, -0.2, 0.0)}
    G.validate(ant, G.Capacity())
    G.validate(ant, G.Capacity(max_legs=4, max_segments=2))


# ---------------------------------------------------------------------------------------
# Validation errors


def error_of(data, capacity=None) -> str:
    """The GenomeError message for a dict (sent through JSON text) or raw text."""
    text = data if isinstance(data, str) else json.dumps(data)
    with pytest.raises(G.GenomeError) as info:
        G.parse(text, capacity)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def mutated(edit) -> dict:
    d = copy.deepcopy(ant_dict())
    edit(d)
    return d


def seg(d, i=0, j=0) -> dict:
    return d["legs"][i]["segments"][j]


def test_error_is_value_error():
    assert issubclass(G.GenomeError, ValueError)


@pytest.mark.parametrize(
    "text, prefix",
    [
        ("{", "genome: malformed JSON:"),
        ('{"format": "evojax-morph/genome@1",}', "genome: malformed JSON:"),
        ("", "genome: malformed JSON:"),
        ("not json", "genome: malformed JSON:"),
        ("[" * 100000, "genome: malformed JSON:"),  # nesting too deep
        ('{"format": ' + "1" * 5000 + "}", "genome: malformed JSON:"),  # integer too long to read
        ("[]", "genome: must be an object, got a list"),
        ("null", "genome: must be an object, got null"),
        ('"hi"', "genome: must be an object, got a string"),
    ],
)
def test_malformed(text, prefix):
    assert error_of(text).startswith(prefix)


def test_malformed_names_source_and_position(tmp_path):
    with pytest.raises(G.GenomeError, match=r"^x\.json: malformed JSON: .*\(line 2, column \d+\)$"):
        G.parse('{\n "format": ]', source="x.json")
    path = tmp_path / "bad.json"
    path.write_text('{"format": ')
    with pytest.raises(G.GenomeError) as info:
        G.load(path)
    assert str(info.value).startswith(f"{path}: malformed JSON:")


def test_unreadable_file(tmp_path):
    missing = tmp_path / "nope.json"
    with pytest.raises(G.GenomeError) as info:
        G.load(missing)
    assert str(info.value).startswith(f"{missing}: cannot read genome file:")
    with pytest.raises(G.GenomeError, match="cannot read genome file"):
        G.load(tmp_path)  # a directory
    binary = tmp_path / "bin.json"
    binary.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(G.GenomeError, match="cannot read genome file"):
        G.load(binary)


@pytest.mark.parametrize(
    "edit, prefix",
    [
        (lambda d: d.update(extra=1), "extra: unknown field"),
        (lambda d: d["body"].update(color="red"), "body.color: unknown field"),
        (lambda d: d["legs"][1].update(name="x"), "legs[1].name: unknown field"),
        (lambda d: seg(d, 0, 1).update(mass=1.0), "legs[0].segments[1].mass: unknown field"),
        (lambda d: seg(d, 3, 0).update(Length=1.0), "legs[3].segments[0].Length: unknown field (did you mean length? "),
        (lambda d: d["body"].update(radiu=1.0), "body.radiu: unknown field (did you mean radius? allowed: "),
    ],
)
def test_unknown_field(edit, prefix):
    msg = error_of(mutated(edit))
    assert msg.startswith(prefix)
    assert "allowed:" in msg


@pytest.mark.parametrize(
    "edit, prefix",
    [
        (lambda d: d.pop("format"), "format: missing required field"),
        (lambda d: d.pop("body"), "body: missing required field"),
        (lambda d: d.pop("legs"), "legs: missing required field"),
        (lambda d: d["body"].pop("shape"), "body.shape: missing required field"),
        (lambda d: d["body"].pop("radius"), "body.radius: missing required field"),
        (lambda d: d.update(body={"shape": "capsule", "radius": 0.1}), "body.length: required for a capsule body"),
        (lambda d: d["legs"][2].pop("attach"), "legs[2].attach: missing required field"),
        (lambda d: d["legs"][1].pop("segments"), "legs[1].segments: missing required field"),
        (lambda d: seg(d, 0, 1).pop("length"), "legs[0].segments[1].length: missing required field"),
        (lambda d: seg(d, 1, 0).pop("radius"), "legs[1].segments[0].radius: missing required field"),
        (lambda d: seg(d, 2, 1).pop("joint"), "legs[2].segments[1].joint: missing required field"),
        (lambda d: seg(d, 3, 1).pop("axis"), "legs[3].segments[1].axis: required for a hinge joint"),
    ],
)
def test_missing_field(edit, prefix):
    assert error_of(mutated(edit)).startswith(prefix)


def test_optional_fields_default():
    def edit(d):
        seg(d).pop("range")
        seg(d).pop("gear")

    g = G.parse(json.dumps(mutated(edit)))
    s = g.legs[0].segments[0]
    assert s.range is None and s.gear == G.DEFAULT_GEAR


@pytest.mark.parametrize(
    "edit, prefix",
    [
        (lambda d: d["body"].update(radius="0.25"), "body.radius: must be a number, got a string"),
        (lambda d: d["body"].update(radius=None), "body.radius: must be a number, got null"),
        (lambda d: seg(d, 1, 0).update(length=True), "legs[1].segments[0].length: must be a number, got a boolean"),
        (lambda d: seg(d).update(gear=[150]), "legs[0].segments[0].gear: must be a number, got a list"),
        (lambda d: d["legs"][2].update(attach=[0.2, 0.2]), "legs[2].attach: must be a list of 3 numbers"),
        (lambda d: d["legs"][2].update(attach=[0.2, 0.2, 0, 0]), "legs[2].attach: must be a list of 3 numbers"),
        (lambda d: d["legs"][0].update(attach="0 0 1"), "legs[0].attach: must be a list of 3 numbers"),
        (lambda d: d["legs"][0].update(attach=[0.2, "0.2", 0]), "legs[0].attach[1]: must be a number"),
        (lambda d: seg(d, 0, 1).update(axis=[1, 0]), "legs[0].segments[1].axis: must be a list of 3 numbers"),
        (lambda d: seg(d, 0, 1).update(axis=[1, 0, False]), "legs[0].segments[1].axis[2]: must be a number"),
        (lambda d: d["legs"][3].update(segments={}), "legs[3].segments: must be a list, got an object"),
        (lambda d: d["legs"][3].update(segments=seg(d, 3, 0)), "legs[3].segments: must be a list"),
        (lambda d: seg(d, 1, 1).update(range=30), "legs[1].segments[1].range: must be null or a list of 2 numbers"),
        (lambda d: seg(d, 1, 1).update(range=[1, 2, 3]), "legs[1].segments[1].range: must be null or a list of 2"),
        (lambda d: seg(d, 1, 1).update(range={"lo": 1}), "legs[1].segments[1].range: must be null or a list of 2"),
        (lambda d: seg(d, 1, 1).update(range=[-30, "30"]), "legs[1].segments[1].range[1]: must be a number"),
        (lambda d: d.update(body=[]), "body: must be an object, got a list"),
        (lambda d: d.update(legs={}), "legs: must be a list, got an object"),
        (lambda d: d["legs"].__setitem__(1, 3), "legs[1]: must be an object, got int"),
        (lambda d: d["legs"][1]["segments"].__setitem__(1, None), "legs[1].segments[1]: must be an object, got null"),
        (lambda d: d.update(format=1), "format: must be 'evojax-morph/genome@1', got 1"),
        (lambda d: seg(d).update(joint=1), "legs[0].segments[0].joint: must be one of"),
    ],
)
def test_wrong_type(edit, prefix):
    assert error_of(mutated(edit)).startswith(prefix)


def _json_replace(edit_text):
    return error_of(edit_text(json.dumps(ant_dict())))


@pytest.mark.parametrize(
    "literal, place, prefix",
    [
        ("NaN", ("radius", 1), "body.radius: must be finite"),
        ("NaN", ("radius", 2), "legs[0].segments[0].radius: must be finite"),
        ("Infinity", ("length", 1), "legs[0].segments[0].length: must be finite"),
        ("-Infinity", ("gear", 8), "legs[3].segments[1].gear: must be finite"),
        ("1e999", ("gear", 1), "legs[0].segments[0].gear: must be finite"),
        ("1" + "0" * 400, ("length", 2), "legs[0].segments[1].length: must be finite"),
    ],
)
def test_non_finite_json(literal, place, prefix):
    key, occurrence = place
    d = ant_dict()
    # Replace the value of the n-th occurrence of key (in document order) by a marker.
    text = json.dumps(d)
    pos = -1
    for _ in range(occurrence):
        pos = text.index(f'"{key}": ', pos + 1)
    start = pos + len(f'"{key}": ')
    end = min(text.index(c, start) for c in ",}" if c in text[start:])
    text = text[:start] + literal + text[end:]
    assert error_of(text).startswith(prefix)


@pytest.mark.parametrize(
    "literal, prefix",
    [
        ("[NaN, 30]", "legs[0].segments[0].range[0]: must be finite"),
        ("[-30, Infinity]", "legs[0].segments[0].range[1]: must be finite"),
    ],
)
def test_non_finite_range_json(literal, prefix):
    text = json.dumps(ant_dict()).replace("[-30.0, 30.0]", literal, 1)
    assert error_of(text).startswith(prefix)


def test_non_finite_attach_and_axis_json():
    text = json.dumps(ant_dict()).replace("[-0.2, 0.2, 0.0]", "[-0.2, 0.2, NaN]", 1)
    assert error_of(text).startswith("legs[1].attach[2]: must be finite")
    text = json.dumps(ant_dict()).replace("[0.0, 0.0, 1.0]", "[0.0, -Infinity, 1.0]", 1)
    assert error_of(text).startswith("legs[0].segments[0].axis[1]: must be finite")


@pytest.mark.parametrize(
    "edit, prefix",
    [
        (lambda d: d["body"].update(radius=float("nan")), "body.radius: must be finite, got nan"),
        (lambda d: seg(d, 2, 0).update(gear=float("inf")), "legs[2].segments[0].gear: must be finite, got inf"),
        (lambda d: seg(d, 0, 0).update(range=[float("-inf"), 30]), "legs[0].segments[0].range[0]: must be finite"),
        (lambda d: d["legs"][3].update(attach=[0.2, float("nan"), 0]), "legs[3].attach[1]: must be finite"),
        (lambda d: seg(d, 1, 1).update(length=10**400), "legs[1].segments[1].length: must be finite"),
    ],
)
def test_non_finite_from_dict(edit, prefix):
    with pytest.raises(G.GenomeError) as info:
        G.from_dict(mutated(edit))
    assert str(info.value).startswith(prefix)


def test_non_finite_typed_validate():
    ant = G.ant()
    leg = ant.legs[1]
    bad = dataclasses.replace(leg.segments[0], radius=math.nan)
    g = ant.replace(legs=(ant.legs[0], dataclasses.replace(leg, segments=(bad, leg.segments[1])), *ant.legs[2:]))
    with pytest.raises(G.GenomeError, match=r"^legs\[1\]\.segments\[0\]\.radius: must be finite"):
        G.validate(g)


def test_negative_segment_radius_exact_message():
    d = mutated(lambda d: seg(d, 2, 0).update(radius=-0.1))
    assert error_of(d) == "legs[2].segments[0].radius: must be > 0, got -0.1"
    with pytest.raises(G.GenomeError) as info:
        G.from_dict(d)
    assert str(info.value) == "legs[2].segments[0].radius: must be > 0, got -0.1"


@pytest.mark.parametrize(
    "edit, prefix",
    [
        (lambda d: d["body"].update(radius=0), "body.radius: must be > 0, got 0"),
        (lambda d: d["body"].update(radius=-0.25), "body.radius: must be > 0, got -0.25"),
        (lambda d: d.update(body={"shape": "capsule", "radius": 0.08, "length": -1}), "body.length: must be > 0, got -1"),
        (lambda d: d.update(body={"shape": "capsule", "radius": 0.08, "length": 0}), "body.length: must be > 0"),
        (lambda d: d.update(body={"shape": "capsule", "radius": -0.08, "length": 1}), "body.radius: must be > 0"),
        (lambda d: seg(d, 0, 1).update(gear=0), "legs[0].segments[1].gear: must be > 0, got 0"),
        (lambda d: seg(d, 0, 1).update(gear=-150), "legs[0].segments[1].gear: must be > 0, got -150"),
        (lambda d: seg(d, 3, 1).update(length=0.0), "legs[3].segments[1].length: must be > 0, got 0.0"),
        (lambda d: seg(d, 3, 1).update(length=-0.0), "legs[3].segments[1].length: must be > 0"),
    ],
)
def test_non_positive(edit, prefix):
    assert error_of(mutated(edit)).startswith(prefix)


@pytest.mark.parametrize("axis", [[0, 0, 0], [0.0, -0.0, 0.0], [1e-12, 0, 0]])
def test_zero_axis(axis):
    msg = error_of(mutated(lambda d: seg(d, 1, 1).update(axis=axis)))
    assert msg.startswith("legs[1].segments[1].axis: must not be the zero vector")


@pytest.mark.parametrize("rng", [[30, -30], [10, 10], [-30.0, -70.0]])
def test_reversed_hinge_range(rng):
    msg = error_of(mutated(lambda d: seg(d, 0, 0).update(range=rng)))
    assert msg.startswith("legs[0].segments[0].range: lower must be < upper")


def _ball(d, rng):
    s = seg(d, 1, 0)
    s.pop("axis")
    s.update(joint="ball", range=rng)


@pytest.mark.parametrize(
    "rng, prefix",
    [
        ([5, 60], "legs[1].segments[0].range[0]: a ball joint's range is [0, cone angle]"),
        ([-10, 60], "legs[1].segments[0].range[0]: a ball joint's range"),
        ([0, 181], "legs[1].segments[0].range[1]: a ball joint's cone angle must be in (0, 180]"),
        ([0, 180.0001], "legs[1].segments[0].range[1]: a ball joint's cone angle"),
        ([0, 0], "legs[1].segments[0].range[1]: a ball joint's cone angle"),
        ([0, -30], "legs[1].segments[0].range[1]: a ball joint's cone angle"),
    ],
)
def test_bad_ball_range(rng, prefix):
    assert error_of(mutated(lambda d: _ball(d, rng))).startswith(prefix)


@pytest.mark.parametrize("rng", [[0, 180], [0, 1e-3], [0.0, 60], None])
def test_good_ball_range(rng):
    g = G.parse(json.dumps(mutated(lambda d: _ball(d, rng))))
    s = g.legs[1].segments[0]
    assert s.joint == "ball" and s.axis is None
    assert s.range == (None if rng is None else tuple(float(v) for v in rng))


def test_zero_legs_and_zero_segments():
    assert error_of(mutated(lambda d: d.update(legs=[]))) == "legs: a genome needs at least one leg, got 0"
    msg = error_of(mutated(lambda d: d["legs"][3].update(segments=[])))
    assert msg == "legs[3].segments: a leg needs at least one segment, got 0"


def test_capacity():
    text = ant_text()
    assert G.parse(text, G.Capacity(max_legs=4, max_segments=2)) == G.ant()
    msg = error_of(text, G.Capacity(max_legs=3))
    assert msg.startswith("legs: 4 legs exceed the capacity of 3")
    msg = error_of(text, G.Capacity(max_segments=1))
    assert msg.startswith("legs[0].segments: 2 segments exceed the capacity of 1")
    # a later leg over the limit is named
    d = mutated(lambda d: d["legs"][2]["segments"].extend([seg(d, 2, 1)] * 3))
    assert error_of(d, G.Capacity()).startswith("legs[2].segments: 5 segments exceed the capacity of 4")
    assert G.parse(json.dumps(d)).legs[2].segments[-1] == G.ant().legs[2].segments[1]  # no capacity: fine
    d = mutated(lambda d: d["legs"].extend(copy.deepcopy(d["legs"])))
    assert error_of(d, G.Capacity(max_legs=7)).startswith("legs: 8 legs exceed the capacity of 7")
    with pytest.raises(G.GenomeError, match="^legs: 4 legs exceed"):
        G.validate(G.ant(), G.Capacity(max_legs=2))
    with pytest.raises(G.GenomeError, match="^legs: 4 legs exceed"):
        G.load(G.ANT_PATH, G.Capacity(max_legs=2))


@pytest.mark.parametrize("legs, segs", [(0, 4), (6, 0), (-1, -1)])
def test_capacity_itself_validated(legs, segs):
    """A Capacity is a config section (env.capacity): its error names the field."""
    bad = "max_legs" if legs < 1 else "max_segments"
    with pytest.raises(errors.ConfigError, match=rf"^capacity\.{bad}: must be >= 1, got {min(legs, segs)}$"):
        G.Capacity(max_legs=legs, max_segments=segs)


def test_capacity_slots():
    assert G.Capacity().slots == 24
    assert G.Capacity(max_legs=2, max_segments=3).slots == 6


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda d: seg(d, 2, 1).update(joint="slider"),
         "legs[2].segments[1].joint: must be one of ['hinge', 'ball'], got 'slider'"),
        (lambda d: seg(d, 0, 0).update(joint="Hinge"), "legs[0].segments[0].joint: must be one of"),
        (lambda d: d["body"].update(shape="box"), "body.shape: must be one of ['sphere', 'capsule'], got 'box'"),
        (lambda d: d["body"].update(shape=None), "body.shape: must be one of"),
        (lambda d: d.update(format="evojax-morph/genome@2"),
         "format: must be 'evojax-morph/genome@1', got 'evojax-morph/genome@2'"),
        (lambda d: d.update(format=""), "format: must be 'evojax-morph/genome@1', got ''"),
    ],
)
def test_unknown_names(edit, expected):
    assert error_of(mutated(edit)).startswith(expected)


def test_axis_on_ball_joint():
    msg = error_of(mutated(lambda d: seg(d, 1, 1).update(joint="ball", range=[0, 60])))
    assert msg.startswith("legs[1].segments[1].axis: only hinge joints have an axis")


def test_length_on_sphere_body():
    msg = error_of(mutated(lambda d: d["body"].update(length=0.5)))
    assert msg.startswith("body.length: unknown field for a sphere body")


def test_attach_must_leave_the_centre():
    msg = error_of(mutated(lambda d: d["legs"][1].update(attach=[0, 0, 0])))
    assert msg.startswith("legs[1].attach: coincides with the body centre line")
    capsule = {"shape": "capsule", "radius": 0.08, "length": 0.5}
    msg = error_of(mutated(lambda d: (d.update(body=capsule), d["legs"][2].update(attach=[0.1, 0, 0]))))
    assert msg.startswith("legs[2].attach: coincides with the body centre line")
    # beyond the capsule's end the connector starts at the end point: valid
    g = G.parse(json.dumps(mutated(lambda d: (d.update(body=capsule), d["legs"][2].update(attach=[0.5, 0, 0])))))
    assert g.body.extent == 0.25


def test_typed_validate_errors():
    ant = G.ant()
    with pytest.raises(G.GenomeError, match=r"^body\.shape: must be one of"):
        G.validate(ant.replace(body=G.Body("box", 0.25)))
    with pytest.raises(G.GenomeError, match=r"^body\.length: only capsules have a length"):
        G.validate(ant.replace(body=G.Body("sphere", 0.25, length=1.0)))
    with pytest.raises(G.GenomeError, match=r"^legs: a genome needs at least one leg"):
        G.validate(ant.replace(legs=()))
    leg = ant.legs[0]
    ball_axis = dataclasses.replace(leg.segments[0], joint="ball", range=None)
    with pytest.raises(G.GenomeError, match=r"^legs\[0\]\.segments\[0\]\.axis: only hinge"):
        G.validate(ant.replace(legs=(dataclasses.replace(leg, segments=(ball_axis,)),)))
    no_axis = dataclasses.replace(leg.segments[0], axis=None)
    with pytest.raises(G.GenomeError, match=r"^legs\[0\]\.segments\[0\]\.axis: required"):
        G.validate(ant.replace(legs=(dataclasses.replace(leg, segments=(no_axis,)),)))
    assert G.validate(ant) is ant
