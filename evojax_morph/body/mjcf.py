"""Genome -> MJCF: the per-genome model users look at, and the padded template form.

Two forms come from one builder:

* ``to_mjcf(genome)`` — the genome alone, with the seed's physical defaults. This is
  what users export, view (``python -m mujoco.viewer --mjcf OUT.xml``) and replay.
* ``to_mjcf(genome, capacity=...)`` — the same body inside a fixed template of
  ``capacity.max_legs x capacity.max_segments`` segment slots. Every genome compiled this
  way has the same bodies, joints, geoms and actuators, so MJX models of different
  genomes differ only in array values and can be stacked and vmapped together
  (``evojax_morph.body.padded``). ``capacity`` may be a ``template.TemplateSpec``, a template
  fitted to a population: its ``legs x segments`` slots, and only the parts it keeps (a
  template without ball joints has slots of one hinge each, one without hinges slots of one
  ball each, a sphere-only or capsule-only template one torso geom). A ``genome.Capacity``
  is its full template (every part), the only template before fitting, written exactly as
  then.

How a slot of the template holds a segment (the cost is written in docs/padding.md):
each slot body carries one hinge and one ball joint (those of them the template keeps; a
template fitted to a cohort keeps per slot only the kinds the cohort uses there, its
``pattern``, and leaves out the slots no body of it uses), each with its own motor. The joint the genome uses gets the genome's axis, range and gear; the
other is *held*: a tight limit around zero and a large armature, and its motor has gear 0 so
actions on it do nothing. Unused slots hold their joints and carry a tiny capsule at their
parent's tip.
A hinge without a range is limited to +-1e5 degrees (never reached) and an unrestricted
ball to a 180 degree cone, because ``jnt_limited`` is part of the compiled structure.
"""

from __future__ import annotations

import math
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from evojax_morph.body import genome as G
from evojax_morph.body.template import TemplateSpec, as_spec
from evojax_morph.fields import check_fields, setting

# Template constants. Chosen by measuring padded vs. per-genome trajectories (docs/padding.md, "Fidelity").
HELD_RANGE_DEG = 1e-4  # held hinge: +-this; held ball: cone of this
HELD_ARMATURE = 1e3
UNBOUNDED_HINGE_DEG = 1e5
UNBOUNDED_BALL_DEG = 180.0
PAD_SIZE = 1e-3  # radius and length of the capsule in an unused slot
PAD_MASS = 1e-9
# Contact margin of every unused geom (the torso's other shape, an unused leg's connector, an
# unused slot's capsule). contype/conaffinity are part of the compiled structure, so these
# geoms stay collision candidates; a pair's margin is the sum of its geoms' (0.01 each
# otherwise), so with this one a contact would need 0.99 m of penetration: never. Without it
# the 1 mm capsules at a leg's tip touched the floor when the last real segment sank in by
# more than its radius - 0.02 m, a force the genome's own model does not have.
PAD_MARGIN = -1.0

# What MuJoCo's <option> takes that a Physics may choose
INTEGRATORS = ("Euler", "RK4", "implicitfast")
SOLVERS = ("Newton", "CG")
CONES = ("elliptic", "pyramidal")


@dataclass(frozen=True)
class Physics:
    """Simulation options written into every MJCF (per-genome and padded alike), so
    an exported model replays with exactly the physics it was trained with.

    Defaults are the seed's (RK4 at 0.01 s, MuJoCo's default solver); the batched
    environment may choose faster ones (see ``evojax_morph.sim.env``).
    """

    timestep: float = setting(0.01, "simulation timestep in seconds", gt=0)
    integrator: str = setting("RK4", "MuJoCo integrator (the seed: RK4)", choices=INTEGRATORS)
    solver: str = setting("Newton", "constraint solver", choices=SOLVERS)
    # Elliptic friction cones: a pyramidal cone depends on the contact's tangent frame,
    # which MJX and MuJoCo C choose differently for capsule-plane contacts, so an exported
    # model would not replay what the batch simulated (the seed used MuJoCo's pyramidal).
    cone: str = setting("elliptic", "friction cone (pyramidal: exported models replay differently, see "
                                    "docs/padding.md)", choices=CONES)
    iterations: int = setting(100, "constraint solver iterations", ge=1)
    ls_iterations: int = setting(50, "constraint solver line-search iterations", ge=1)
    self_collision: bool = setting(False, "segments collide with everything, as the seed's code; false: only with "
                                          "the floor")
    eulerdamp: bool = setting(True, "implicit joint damping in the Euler integrator (MuJoCo's eulerdamp flag)")
    impl: str = setting("jax", "MJX implementation the batch steps with (warp: MJX's Warp implementation, needs "
                               "warp-lang: pip install 'evojax-morph[warp]'; auto: warp on a GPU where it imports and "
                               "the integrator is RK4, under which Warp matches MuJoCo C, else jax; the choice is "
                               "recorded in the run's config.json; not written into the MJCF)",
                        choices=("auto", "jax", "warp"))
    start_height: float = setting(0.75, "torso start height in metres (raised when a body would start in the "
                                        "floor)")

    def __post_init__(self):
        check_fields(self, "physics")


def _f(*values: float) -> str:
    # MuJoCo's XML parser rejects subnormal numbers ("number is too large"): write them as 0.
    return " ".join(repr(float(v) if abs(v) >= sys.float_info.min else 0.0) for v in values)


def _horizontal_dir(attach: G.Vec3) -> tuple[float, float, float]:
    """The seed's segment direction: the attachment point's horizontal unit vector."""
    n = math.hypot(attach[0], attach[1])
    return (1.0, 0.0, 0.0) if n < 1e-9 else (attach[0] / n, attach[1] / n, 0.0)


def lowest_point(genome: G.Genome) -> float:
    """The lowest z (torso frame, at rest) of any geom surface of the genome.

    Connectors run from z = 0 to the attachment point and segments stay at its height.
    """
    low = -genome.body.radius
    for leg in genome.legs:
        low = min(low, min(0.0, leg.attach[2]) - max(s.radius for s in leg.segments))
    return low


def start_height(genome: G.Genome, physics: Physics) -> float:
    return max(physics.start_height, 0.05 - lowest_point(genome))


def option_element(parent: ET.Element, physics: Physics) -> ET.Element:
    """The ``<option>`` of ``physics``, appended to ``parent`` (also used to give another
    model, such as Gymnasium's Ant, the same physics)."""
    option = ET.SubElement(
        parent,
        "option",
        timestep=repr(physics.timestep),
        integrator=physics.integrator,
        solver=physics.solver,
        cone=physics.cone,
        iterations=str(physics.iterations),
        ls_iterations=str(physics.ls_iterations),
    )
    if not physics.eulerdamp:
        ET.SubElement(option, "flag", eulerdamp="disable")
    return option


def to_mjcf(genome: G.Genome, physics: Physics = Physics(), capacity: G.Capacity | TemplateSpec | None = None) -> str:
    """MJCF text of a genome; with ``capacity`` (a Capacity: its full template; or a
    TemplateSpec), in the padded template form."""
    if capacity is not None:
        capacity = as_spec(capacity)
        capacity.check(genome)
    root = ET.Element("mujoco", model="evojax-morph" + ("-padded" if capacity else ""))
    ET.SubElement(root, "compiler", angle="degree", inertiafromgeom="auto")
    option_element(root, physics)
    _defaults(root, physics)
    _assets(root)
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", directional="true", diffuse=".8 .8 .8", pos="0 0 5", dir="0 0 -1", castshadow="false")
    ET.SubElement(
        world, "geom", name="floor", type="plane", size="40 40 40", material="grid", conaffinity="1", condim="3"
    )
    torso = ET.SubElement(world, "body", name="torso", pos=_f(0, 0, start_height(genome, physics)))
    ET.SubElement(
        torso, "camera", name="track", mode="trackcom", pos="0 -4 1.5", xyaxes="1 0 0 0 0.35 1"
    )
    ET.SubElement(torso, "freejoint", name="root")
    _torso_geoms(torso, genome.body, capacity)
    actuator = ET.SubElement(root, "actuator")
    n_legs = capacity.max_legs if capacity else len(genome.legs)
    for i in range(n_legs):
        leg = genome.legs[i] if i < len(genome.legs) else None
        _leg(torso, actuator, genome.body, leg, i, capacity)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _torso_geoms(torso, b: G.Body, spec: TemplateSpec | None) -> None:
    """The body's geom; the template carries the shapes it keeps, the unused one tiny at the centre."""
    padded = spec is not None
    if b.shape == "sphere" or (padded and spec.sphere):
        radius = b.radius if b.shape == "sphere" else PAD_SIZE
        pad = {} if b.shape == "sphere" else {"margin": _f(PAD_MARGIN)}
        ET.SubElement(torso, "geom", name="torso", type="sphere", size=_f(radius), material="body", **pad)
    if b.shape == "capsule" or (padded and spec.capsule):
        half, radius = (b.length / 2, b.radius) if b.shape == "capsule" else (PAD_SIZE, PAD_SIZE)
        name = "torso_capsule" if padded else "torso"
        pad = {} if b.shape == "capsule" else {"margin": _f(PAD_MARGIN)}
        ET.SubElement(
            torso, "geom", name=name, type="capsule", fromto=_f(-half, 0, 0, half, 0, 0), size=_f(radius),
            material="body", **pad,
        )


def _defaults(root: ET.Element, physics: Physics) -> None:
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "joint", armature="1", damping="1", limited="true")
    # contype 1 / conaffinity 0: body geoms touch the floor (conaffinity 1) only.
    # With self-collision, segments get conaffinity 1 as in the seed's code.
    ET.SubElement(
        default, "geom", contype="1", conaffinity="0", condim="3", density="5.0", friction="1 0.5 0.5",
        margin="0.01", rgba="0.8 0.6 0.4 1",
    )
    ET.SubElement(default, "motor", ctrllimited="true", ctrlrange="-1 1")
    seg = ET.SubElement(default, "default", **{"class": "segment"})
    ET.SubElement(seg, "geom", conaffinity="1" if physics.self_collision else "0", material="leg")


def _assets(root: ET.Element) -> None:
    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset, "texture", name="grid", type="2d", builtin="checker", rgb1=".2 .3 .4", rgb2=".1 .15 .2", width="512",
        height="512", mark="edge", markrgb=".3 .4 .5",
    )
    ET.SubElement(asset, "material", name="grid", texture="grid", texrepeat="8 8", reflectance=".1")
    ET.SubElement(asset, "material", name="body", rgba="0.8 0.6 0.4 1")
    ET.SubElement(asset, "material", name="leg", rgba="0.55 0.7 0.85 1")


def _leg(torso, actuator, body: G.Body, leg: G.Leg | None, i: int, capacity: TemplateSpec | None) -> None:
    """Emit leg ``i``: its connector geom on the torso, then the chain of segment bodies (a
    template's leg whose slots no body of the cohort uses: nothing)."""
    if capacity is not None and not capacity.slot_joints(i, 0):
        return
    if leg is None:  # unused leg slot of the template: everything tiny at the torso centre
        start, attach, direction = (0.0, 0.0, 0.0), (PAD_SIZE, 0.0, 0.0), (1.0, 0.0, 0.0)
        conn_radius, pad = PAD_SIZE, {"margin": _f(PAD_MARGIN)}
    else:
        start, attach, direction = G.connector_start(body, leg.attach), leg.attach, _horizontal_dir(leg.attach)
        conn_radius, pad = leg.segments[0].radius, {}
    ET.SubElement(
        torso, "geom", name=f"leg{i}_connector", type="capsule", fromto=_f(*start, *attach), size=_f(conn_radius),
        material="body", **pad,
    )
    parent, pos = torso, attach
    n_slots = capacity.max_segments if capacity else len(leg.segments)
    if capacity is not None:  # a slot of no joint kind (no body of the cohort uses it) is left out, with those after it
        n_slots = sum(1 for j in range(n_slots) if capacity.slot_joints(i, j))
    for j in range(n_slots):
        seg = leg.segments[j] if leg is not None and j < len(leg.segments) else None
        name = f"leg{i}_seg{j}"
        node = ET.SubElement(parent, "body", name=name, pos=_f(*pos))
        if capacity is None:
            _joint(node, actuator, name, seg)
        else:
            _slot_joints(node, actuator, name, seg, capacity)
        length = seg.length if seg is not None else PAD_SIZE
        tip = tuple(length * d for d in direction)
        if seg is None:
            ET.SubElement(node, "inertial", pos="0 0 0", mass=_f(PAD_MASS), diaginertia=_f(*(PAD_MASS * 1e-2,) * 3))
        ET.SubElement(
            node, "geom", name=name, type="capsule", fromto=_f(0, 0, 0, *tip),
            size=_f(seg.radius if seg is not None else PAD_SIZE), **{"class": "segment"},
            **({} if seg is not None else {"margin": _f(PAD_MARGIN)}),
        )
        parent, pos = node, tip


def _joint(node, actuator, name: str, seg: G.Segment) -> None:
    """A per-genome segment joint: exactly the genome's joint and one motor."""
    attrs = {"name": name, "type": seg.joint, "pos": "0 0 0"}
    if seg.joint == "hinge":
        attrs["axis"] = _f(*seg.axis)
    if seg.range is None:
        attrs["limited"] = "false"
    else:
        attrs["range"] = _f(*seg.range)
    ET.SubElement(node, "joint", **attrs)
    # A ball joint gets one scalar motor about its local x axis, as in the seed.
    ET.SubElement(actuator, "motor", name=name, joint=name, gear=_f(seg.gear))


def _slot_joints(node, actuator, name: str, seg: G.Segment | None, spec: TemplateSpec) -> None:
    """A template slot: one hinge and one ball (those the template keeps), the unused one held at zero."""
    use = seg.joint if seg is not None else None
    hinge = {"name": f"{name}_hinge", "type": "hinge", "pos": "0 0 0"}
    if use == "hinge":
        hinge["axis"] = _f(*seg.axis)
        hinge["range"] = _f(*(seg.range or (-UNBOUNDED_HINGE_DEG, UNBOUNDED_HINGE_DEG)))
    else:
        hinge.update(axis="0 0 1", range=_f(-HELD_RANGE_DEG, HELD_RANGE_DEG), armature=_f(HELD_ARMATURE))
    ball = {"name": f"{name}_ball", "type": "ball", "pos": "0 0 0"}
    if use == "ball":
        ball["range"] = _f(*(seg.range or (0.0, UNBOUNDED_BALL_DEG)))
    else:
        ball.update(range=_f(0.0, HELD_RANGE_DEG), armature=_f(HELD_ARMATURE))
    gear = seg.gear if seg is not None else 0.0
    kinds = spec.slot_joints(*_slot_of(name))
    for kind, attrs in (("hinge", hinge), ("ball", ball)):
        if kind in kinds:
            ET.SubElement(node, "joint", **attrs)
    for kind in ("hinge", "ball"):
        if kind in kinds:
            ET.SubElement(actuator, "motor", name=f"{name}_{kind}", joint=f"{name}_{kind}",
                          gear=_f(gear if use == kind else 0))


def _slot_of(name: str) -> tuple[int, int]:
    """(leg, segment) of a slot body named ``leg{i}_seg{j}``."""
    leg, seg = name.split("_")
    return int(leg[3:]), int(seg[3:])


def compile_model(genome: G.Genome, physics: Physics = Physics(), capacity: G.Capacity | TemplateSpec | None = None):
    """Compile with MuJoCo (imported lazily so genome tools work without it)."""
    import mujoco

    return mujoco.MjModel.from_xml_string(to_mjcf(genome, physics, capacity))


def compile_model_from_xml(xml: str, source: str):
    """Check that MuJoCo accepts the MJCF; a failure becomes a GenomeError naming the file."""
    import mujoco

    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as e:
        detail = "; ".join(line.strip() for line in str(e).splitlines() if line.strip())  # one line
        raise G.GenomeError(f"{source}: MuJoCo rejected the compiled model: {detail}") from None
