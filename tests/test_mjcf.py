"""Genome -> MJCF: every valid genome compiles (per-genome and padded), the padded template
has one structure for all genomes, the Ant matches Gymnasium's ant.xml, and the CLI."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from evojax_morph.evolve import operators
from evojax_morph.evolve import config as evolve_config
from evojax_morph.body import genome as G
from evojax_morph.body import mjcf

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SETTINGS = settings(max_examples=30, deadline=None, database=None, derandomize=True)
CAP = G.Capacity()


def population(seed: int) -> list[G.Genome]:
    return operators.init_population(np.random.default_rng(seed), evolve_config.EvolveConfig())


def _hinge(axis=(0.0, 1.0, 0.0), rng=(-30.0, 30.0), **kw):
    return G.Segment(kw.pop("length", 0.3), kw.pop("radius", 0.06), "hinge", axis=axis, range=rng, **kw)


def _ball(rng=(0.0, 60.0), **kw):
    return G.Segment(kw.pop("length", 0.3), kw.pop("radius", 0.06), "ball", range=rng, **kw)


HAND_MADE = {
    "sphere_hinge_restricted": G.Genome(G.Body("sphere", 0.2), (G.Leg((0.21, 0.0, 0.0), (_hinge(),)),)),
    "sphere_hinge_unrestricted": G.Genome(G.Body("sphere", 0.2), (G.Leg((0.0, 0.21, 0.0), (_hinge(rng=None),)),)),
    "sphere_ball_restricted": G.Genome(G.Body("sphere", 0.3), (G.Leg((0.0, 0.0, -0.31), (_ball(),)),)),
    "sphere_ball_unrestricted": G.Genome(G.Body("sphere", 0.3), (G.Leg((0.1, -0.3, 0.05), (_ball(rng=None),)),)),
    "capsule_mixed": G.Genome(
        G.Body("capsule", 0.08, 0.8),
        (
            G.Leg((0.4, 0.1, 0.0), (_hinge(axis=(1.0, 2.0, 3.0)), _ball(rng=(0.0, 180.0)), _hinge(rng=None),
                                    _ball(rng=None, gear=30.0))),
            G.Leg((-0.5, 0.0, 0.02), (_ball(),)),  # beyond the capsule's end
            G.Leg((0.0, -0.09, 0.0), (_hinge(rng=(10.0, 20.0), gear=200.0), _hinge(axis=(0.0, 0.0, -1.0)))),
        ),
    ),
    "capsule_full": G.Genome(
        G.Body("capsule", 0.05, 0.3),
        tuple(G.Leg((0.1 * math.cos(k), 0.1 * math.sin(k), 0.05 * (k % 3 - 1)),
                    tuple(_hinge(rng=None) if (k + j) % 2 else _ball() for j in range(4))) for k in range(6)),
    ),
    "readme": G.parse(
        '{"format": "evojax-morph/genome@1", "body": {"shape": "sphere", "radius": 0.25}, "legs": [{"attach": '
        '[0.2, 0.2, 0.0], "segments": [{"length": 0.283, "radius": 0.08, "joint": "hinge", "axis": [0, 0, 1], '
        '"range": [-30, 30], "gear": 150}, {"length": 0.566, "radius": 0.08, "joint": "ball", "range": [0, 60]}]}]}'
    ),
    "ant": G.ant(),
}


def all_genomes() -> list[G.Genome]:
    return [*HAND_MADE.values(), *(g for seed in range(3) for g in population(seed))]


# ---------------------------------------------------------------------------------------
# Every valid genome compiles, in both forms


def _structure(m: mujoco.MjModel):
    """Everything about a compiled model that must not depend on the genome."""
    return (
        (m.nbody, m.njnt, m.ngeom, m.nu, m.nv, m.nq),
        tuple(m.jnt_type), tuple(m.jnt_limited), tuple(m.jnt_bodyid), tuple(m.body_parentid),
        tuple(m.geom_type), tuple(m.geom_bodyid), tuple(m.dof_bodyid),
        tuple(map(tuple, m.actuator_trnid)), tuple(m.actuator_trntype),
    )


def _check_per_genome(g: G.Genome, m: mujoco.MjModel) -> None:
    n = g.num_segments
    hinges = sum(s.joint == "hinge" for leg in g.legs for s in leg.segments)
    balls = n - hinges
    assert m.njnt == 1 + n and m.nu == n
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert m.nq == 7 + hinges + 4 * balls and m.nv == 6 + hinges + 3 * balls
    assert m.nbody == 2 + n  # world, torso, one body per segment
    assert m.ngeom == 1 + 1 + len(g.legs) + n  # floor, torso, connectors, segments
    for i, leg in enumerate(g.legs):
        for j, s in enumerate(leg.segments):
            jnt = m.joint(f"leg{i}_seg{j}")
            want = mujoco.mjtJoint.mjJNT_HINGE if s.joint == "hinge" else mujoco.mjtJoint.mjJNT_BALL
            assert jnt.type[0] == want
            assert m.body(jnt.bodyid[0]).name == f"leg{i}_seg{j}"
            if s.range is None:
                assert jnt.limited[0] == 0
            else:
                assert jnt.limited[0] == 1
                np.testing.assert_allclose(jnt.range, np.radians(s.range), rtol=1e-12, atol=1e-15)
            if s.joint == "hinge":
                axis = np.asarray(s.axis) / np.linalg.norm(s.axis)
                np.testing.assert_allclose(jnt.axis, axis, atol=1e-12)
            act = m.actuator(f"leg{i}_seg{j}")
            assert act.trnid[0] == jnt.id
            assert act.gear[0] == s.gear and not act.gear[1:].any()
            geom = m.geom(f"leg{i}_seg{j}")
            assert geom.type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE
            np.testing.assert_allclose(geom.size[:2], [s.radius, s.length / 2], rtol=1e-12)


def _check_padded(g: G.Genome, m: mujoco.MjModel, per_genome: mujoco.MjModel, cap: G.Capacity = CAP) -> None:
    assert m.njnt == 1 + 2 * cap.slots and m.nu == 2 * cap.slots
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    gears = {per_genome.actuator(a).name: per_genome.actuator_gear[a, 0] for a in range(per_genome.nu)}
    used = 0
    for i in range(cap.max_legs):
        for j in range(cap.max_segments):
            name = f"leg{i}_seg{j}"
            seg = g.legs[i].segments[j] if i < len(g.legs) and j < len(g.legs[i].segments) else None
            hinge, ball = m.joint(f"{name}_hinge"), m.joint(f"{name}_ball")
            assert hinge.type[0] == mujoco.mjtJoint.mjJNT_HINGE and ball.type[0] == mujoco.mjtJoint.mjJNT_BALL
            assert hinge.bodyid[0] == ball.bodyid[0] == m.body(name).id
            assert hinge.limited[0] == ball.limited[0] == 1
            for joint in ("hinge", "ball"):
                act = m.actuator(f"{name}_{joint}")
                assert act.trnid[0] == m.joint(f"{name}_{joint}").id
                if seg is not None and seg.joint == joint:
                    assert act.gear[0] == gears[name] == seg.gear
                    used += 1
                    dof = m.jnt_dofadr[m.joint(f"{name}_{joint}").id]
                    assert m.dof_armature[dof] == 1.0  # the used joint keeps the default armature
                else:
                    assert act.gear[0] == 0.0
                    dof = m.jnt_dofadr[m.joint(f"{name}_{joint}").id]
                    assert m.dof_armature[dof] == mjcf.HELD_ARMATURE
                    held = m.joint(f"{name}_{joint}").range
                    assert np.abs(held).max() <= math.radians(mjcf.HELD_RANGE_DEG) * (1 + 1e-12)
            if seg is not None and seg.joint == "hinge":
                np.testing.assert_allclose(hinge.axis, np.asarray(seg.axis) / np.linalg.norm(seg.axis), atol=1e-12)
                want = seg.range or (-mjcf.UNBOUNDED_HINGE_DEG, mjcf.UNBOUNDED_HINGE_DEG)
                np.testing.assert_allclose(hinge.range, np.radians(want), rtol=1e-12, atol=1e-15)
            if seg is not None and seg.joint == "ball":
                want = seg.range or (0.0, mjcf.UNBOUNDED_BALL_DEG)
                np.testing.assert_allclose(ball.range, np.radians(want), rtol=1e-12, atol=1e-15)
    assert used == g.num_segments == per_genome.nu
    # gear of the padded model, restricted to the used motors, is exactly the genome's
    nonzero = sorted(m.actuator_gear[:, 0][m.actuator_gear[:, 0] != 0])
    assert nonzero == sorted(per_genome.actuator_gear[:, 0])


def _compile_both(g: G.Genome):
    m = mjcf.compile_model(g)
    p = mjcf.compile_model(g, capacity=CAP)
    return m, p


@pytest.mark.parametrize("name", sorted(HAND_MADE))
def test_hand_made_compile(name):
    g = G.validate(HAND_MADE[name], CAP)
    m, p = _compile_both(g)
    _check_per_genome(g, m)
    _check_padded(g, p, m)


@pytest.mark.parametrize("seed", range(3))
def test_population_compiles(seed):
    for g in population(seed):
        m, p = _compile_both(g)
        _check_per_genome(g, m)
        _check_padded(g, p, m)


def test_padded_structure_is_shared():
    padded = [mjcf.compile_model(g, capacity=CAP) for g in all_genomes()]
    first = _structure(padded[0])
    for p in padded[1:]:
        assert _structure(p) == first
    # and it is not trivially shared with the per-genome forms
    assert _structure(mjcf.compile_model(G.ant())) != first


def test_padded_other_capacity():
    cap = G.Capacity(max_legs=4, max_segments=2)
    ant = G.ant()
    p = mjcf.compile_model(ant, capacity=cap)
    _check_padded(ant, p, mjcf.compile_model(ant), cap)
    small = HAND_MADE["sphere_ball_restricted"]
    assert _structure(mjcf.compile_model(small, capacity=cap)) == _structure(p)


def test_padded_rejects_over_capacity():
    with pytest.raises(G.GenomeError, match="^legs: 6 legs exceed the capacity of 5"):
        mjcf.to_mjcf(HAND_MADE["capsule_full"], capacity=G.Capacity(max_legs=5))


def test_padded_same_dynamics_at_rest():
    """The padded Ant's torso mass and initial height equal the per-genome Ant's (pads weigh ~0)."""
    m, p = _compile_both(G.ant())
    torso_m, torso_p = m.body("torso").id, p.body("torso").id
    np.testing.assert_allclose(p.body_subtreemass[torso_p], m.body_subtreemass[torso_m], rtol=1e-6)
    np.testing.assert_allclose(p.body_pos[torso_p], m.body_pos[torso_m])


def test_padded_unused_geoms_never_touch_the_floor():
    """A leg pressed into the floor deeper than its radius minus the contact margins puts the
    unused slots' 1 mm capsules at its tip within reach of the floor: they must not make
    contacts, which the genome's own model does not have (they did: 9.5 mm at 0.5 s for the
    six-legged example on one action sequence, benchmarks/RESULTS.md)."""
    leg = G.Leg((0.3, 0.0, 0.0), (_hinge(length=0.3, radius=0.08),))
    g = G.Genome(G.Body("sphere", 0.25), (leg,))
    m, p = _compile_both(g)
    for model in (m, p):
        d = mujoco.MjData(model)
        d.qpos[2] = 0.08 - 0.07  # leg axis 1 cm above the floor: 7 cm into it
        mujoco.mj_forward(model, d)
        names = {model.geom(int(c.geom[i])).name for c in d.contact[: d.ncon] for i in range(2)}
        assert names == {"floor", "torso", "leg0_seg0", "leg0_connector"}, names
    unused = [p.geom(i).name for i in range(p.ngeom) if p.geom_margin[i] < 0]
    assert "leg0_seg1" in unused and "leg1_connector" in unused and "torso_capsule" in unused


_size = st.floats(min_value=0.01, max_value=1.0)
_coord = st.floats(min_value=-1.0, max_value=1.0)


@st.composite
def _valid_genomes(draw):
    if draw(st.booleans()):
        body = G.Body("sphere", draw(_size))
    else:
        body = G.Body("capsule", draw(_size), draw(_size))
    legs = []
    for _ in range(draw(st.integers(1, CAP.max_legs))):
        segs = []
        for _ in range(draw(st.integers(1, CAP.max_segments))):
            if draw(st.booleans()):
                axis = draw(st.tuples(_coord, _coord, _coord).filter(lambda v: math.hypot(*v) > 1e-3))
                lo = draw(st.floats(-180, 179))
                rng = draw(st.none() | st.just((lo, draw(st.floats(lo + 0.5, 180)))))
                segs.append(G.Segment(draw(_size), draw(_size), "hinge", axis=axis, range=rng,
                                      gear=draw(st.floats(1, 300))))
            else:
                rng = draw(st.none() | st.floats(1, 180).map(lambda c: (0.0, c)))
                segs.append(G.Segment(draw(_size), draw(_size), "ball", range=rng, gear=draw(st.floats(1, 300))))
        legs.append(G.Leg(draw(st.tuples(_coord, _coord, _coord)), tuple(segs)))
    return G.Genome(body, tuple(legs))


@SETTINGS
@given(_valid_genomes())
def test_valid_genomes_compile_property(g):
    try:
        G.validate(g, CAP)
    except G.GenomeError:
        assume(False)
    m, p = _compile_both(g)
    _check_per_genome(g, m)
    _check_padded(g, p, m)
    assert _structure(p) == _structure(mjcf.compile_model(G.ant(), capacity=CAP))
    # the body starts clear of the floor
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    lowest = min(
        d.geom_xpos[k, 2] - m.geom_size[k, 0] for k in range(m.ngeom) if m.geom_type[k] != mujoco.mjtGeom.mjGEOM_PLANE
    )
    assert lowest > 0.0


def test_start_height():
    assert mjcf.start_height(G.ant(), mjcf.Physics()) == 0.75
    tall = G.Genome(G.Body("sphere", 0.9), (G.Leg((0.0, 0.0, -0.95), (_ball(radius=0.1),)),))
    assert mjcf.start_height(tall, mjcf.Physics()) == pytest.approx(0.05 + 1.05)


def test_physics_options_written():
    m = mjcf.compile_model(G.ant(), mjcf.Physics(timestep=0.005, integrator="implicitfast", solver="CG",
                                                 iterations=7, ls_iterations=3, eulerdamp=False))
    assert m.opt.timestep == 0.005
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_CG
    assert m.opt.iterations == 7 and m.opt.ls_iterations == 3
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    for bad in (dict(integrator="Euler2"), dict(solver="PGS"), dict(timestep=0.0), dict(iterations=0)):
        with pytest.raises(ValueError):
            mjcf.Physics(**bad)


def test_self_collision_flag():
    off = mjcf.compile_model(G.ant())
    on = mjcf.compile_model(G.ant(), mjcf.Physics(self_collision=True))
    seg = off.geom("leg0_seg0").id
    assert off.geom_conaffinity[seg] == 0 and on.geom_conaffinity[seg] == 1
    assert on.geom_conaffinity[on.geom("torso").id] == 0


def _candidates(m: mujoco.MjModel) -> set[tuple[str, str]]:
    """The (body, body) names of every geom pair MJX's collision computes each step
    (``collision_driver.geom_pairs``: contype / conaffinity, explicit pairs, parent filter)."""
    from evojax_morph.body._mjx import mjx  # noqa: F401  (quiet: mujoco.mjx without the warp package)
    from mujoco.mjx._src import collision_driver

    name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])  # noqa: E731
    return {tuple(sorted((name(g1), name(g2)))) for g1, g2, _ in collision_driver.geom_pairs(m)}


def test_contacts_are_against_the_floor_only_unless_self_collision():
    """Contact candidates by default: every body geom against the floor, none between the
    body's own geoms (segment-segment or segment-torso), in a mixed cohort's padded template
    (unused torso shape and slot pads included) as in a body's own MJCF; with
    ``self_collision`` segments meet each other and the torso."""
    from evojax_morph.body import template

    genomes = G.examples() + [G.ant()]
    spec = template.fit(genomes, G.Capacity())
    for m in [mjcf.compile_model(genomes[0], capacity=spec)] + [mjcf.compile_model(g) for g in genomes]:
        pairs = _candidates(m)
        assert pairs and all("world" in p for p in pairs), sorted(p for p in pairs if "world" not in p)
        assert len(pairs) == m.nbody - 1  # every body but the world's, once (its geoms: one pair each)
    on = _candidates(mjcf.compile_model(genomes[0], mjcf.Physics(self_collision=True), spec))
    assert ("leg0_seg0", "leg1_seg0") in on and ("leg0_seg1", "torso") in on


# ---------------------------------------------------------------------------------------
# The Ant matches Gymnasium's


@pytest.fixture(scope="module")
def gym_ant():
    gymnasium = pytest.importorskip("gymnasium")
    path = os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets", "ant.xml")
    if not os.path.exists(path):
        pytest.skip(f"gymnasium ships no {path}")
    return mujoco.MjModel.from_xml_path(path)


@pytest.fixture(scope="module")
def our_ant():
    # Gymnasium's Ant uses MuJoCo's pyramidal cone; ours defaults to elliptic (see Physics)
    return mjcf.compile_model(G.ant(), mjcf.Physics(cone="pyramidal"))


def _forward(m):
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return d


def _non_floor_geoms(m):
    return [k for k in range(m.ngeom) if m.geom_type[k] != mujoco.mjtGeom.mjGEOM_PLANE]


def _match(ours: np.ndarray, theirs: np.ndarray, tol: float) -> list[int]:
    """For each of our points the index of the nearest of theirs; checks a 1:1 match within tol."""
    dist = np.linalg.norm(ours[:, None, :] - theirs[None, :, :], axis=-1)
    idx = dist.argmin(axis=1)
    assert dist[np.arange(len(ours)), idx].max() < tol
    assert len(set(idx.tolist())) == len(ours) == len(theirs)
    return idx.tolist()


def test_ant_torso_and_mass(gym_ant, our_ant):
    tg, to = gym_ant.body("torso").id, our_ant.body("torso").id
    np.testing.assert_array_equal(our_ant.body_pos[to], gym_ant.body_pos[tg])
    assert our_ant.body_pos[to][2] == 0.75
    np.testing.assert_allclose(our_ant.body_subtreemass[to], gym_ant.body_subtreemass[tg], rtol=1e-9)


def test_ant_geoms(gym_ant, our_ant):
    dg, do = _forward(gym_ant), _forward(our_ant)
    kg, ko = _non_floor_geoms(gym_ant), _non_floor_geoms(our_ant)
    assert len(kg) == len(ko) == 13
    rel_g = dg.geom_xpos[kg] - dg.xpos[gym_ant.body("torso").id]
    rel_o = do.geom_xpos[ko] - do.xpos[our_ant.body("torso").id]
    match = _match(rel_o, rel_g, 1e-6)
    for a, b in zip(ko, (kg[i] for i in match)):
        assert our_ant.geom_type[a] == gym_ant.geom_type[b]
        np.testing.assert_allclose(our_ant.geom_size[a], gym_ant.geom_size[b], rtol=1e-12, atol=1e-15)
        # same orientation of the capsule axis (the geom frame's z)
        za, zb = do.geom_xmat[a].reshape(3, 3)[:, 2], dg.geom_xmat[b].reshape(3, 3)[:, 2]
        if our_ant.geom_type[a] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            assert abs(np.dot(za, zb)) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_array_equal(our_ant.geom_friction[a], [1.0, 0.5, 0.5])
        np.testing.assert_array_equal(our_ant.geom_friction[a], gym_ant.geom_friction[b])
        assert our_ant.geom_contype[a] == gym_ant.geom_contype[b]
        assert our_ant.geom_conaffinity[a] == gym_ant.geom_conaffinity[b]
        assert our_ant.geom_condim[a] == gym_ant.geom_condim[b]
        assert our_ant.geom_margin[a] == gym_ant.geom_margin[b]
    floor_o, floor_g = our_ant.geom("floor").id, gym_ant.geom("floor").id
    np.testing.assert_array_equal(our_ant.geom_friction[floor_o], gym_ant.geom_friction[floor_g])
    assert our_ant.geom_conaffinity[floor_o] == gym_ant.geom_conaffinity[floor_g] == 1


def _capsule_mass(r, length):
    return 5.0 * (math.pi * r * r * length + 4 / 3 * math.pi * r**3)


def test_ant_masses_are_density_based(gym_ant, our_ant):
    dg, do = _forward(gym_ant), _forward(our_ant)

    def by_position(m, d):
        out = {}
        for b in range(1, m.nbody):
            key = tuple(np.round(d.xpos[b] - d.xpos[m.body("torso").id], 9))
            out[key] = out.get(key, 0.0) + m.body_mass[b]
        return out

    mo, mg = by_position(our_ant, do), by_position(gym_ant, dg)
    assert mo.keys() == mg.keys() and len(mo) == 9
    for k in mo:
        assert mo[k] == pytest.approx(mg[k], rel=1e-9)
    sphere = 5.0 * 4 / 3 * math.pi * 0.25**3
    hip, ankle = _capsule_mass(0.08, math.sqrt(0.08)), _capsule_mass(0.08, math.sqrt(0.32))
    assert our_ant.body("torso").mass[0] == pytest.approx(sphere + 4 * hip, rel=1e-9)
    for i in range(4):
        assert our_ant.body(f"leg{i}_seg0").mass[0] == pytest.approx(hip, rel=1e-9)
        assert our_ant.body(f"leg{i}_seg1").mass[0] == pytest.approx(ankle, rel=1e-9)
    # single-geom bodies also have the same inertia as their Gymnasium twins
    gym_pos = {tuple(np.round(dg.xpos[b], 9)): b for b in range(gym_ant.nbody)}
    for i in range(4):
        for j in range(2):
            b = our_ant.body(f"leg{i}_seg{j}").id
            twin = gym_pos[tuple(np.round(do.xpos[b], 9))]
            np.testing.assert_allclose(our_ant.body_inertia[b], gym_ant.body_inertia[twin], rtol=1e-9)


def _hinge_ids(m):
    return [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]


def _joint_match(gym_ant, our_ant):
    dg, do = _forward(gym_ant), _forward(our_ant)
    jg, jo = _hinge_ids(gym_ant), _hinge_ids(our_ant)
    assert len(jg) == len(jo) == 8 and our_ant.njnt == gym_ant.njnt == 9
    rel_g = dg.xanchor[jg] - dg.xpos[gym_ant.body("torso").id]
    rel_o = do.xanchor[jo] - do.xpos[our_ant.body("torso").id]
    match = _match(rel_o, rel_g, 1e-9)
    return dg, do, dict(zip(jo, (jg[i] for i in match)))


def test_ant_joints(gym_ant, our_ant):
    dg, do, pairs = _joint_match(gym_ant, our_ant)
    for a, b in pairs.items():
        ax_o = do.xaxis[a] / np.linalg.norm(do.xaxis[a])
        ax_g = dg.xaxis[b] / np.linalg.norm(dg.xaxis[b])
        np.testing.assert_allclose(ax_o, ax_g, atol=1e-12)  # same sign too: ranges depend on it
        np.testing.assert_allclose(our_ant.jnt_range[a], gym_ant.jnt_range[b], rtol=1e-12)
        assert our_ant.jnt_limited[a] == gym_ant.jnt_limited[b] == 1
        dof_o, dof_g = our_ant.jnt_dofadr[a], gym_ant.jnt_dofadr[b]
        assert our_ant.dof_armature[dof_o] == gym_ant.dof_armature[dof_g] == 1.0
        assert our_ant.dof_damping[dof_o] == gym_ant.dof_damping[dof_g] == 1.0
    ranges = sorted(tuple(np.round(np.degrees(our_ant.jnt_range[a]), 9)) for a in pairs)
    assert ranges == sorted([(-30.0, 30.0)] * 4 + [(30.0, 70.0)] * 2 + [(-70.0, -30.0)] * 2)
    # the free joint has no armature or damping, like Gymnasium's root
    np.testing.assert_array_equal(our_ant.dof_armature[:6], gym_ant.dof_armature[:6])
    np.testing.assert_array_equal(our_ant.dof_damping[:6], gym_ant.dof_damping[:6])
    assert not our_ant.dof_armature[:6].any() and not our_ant.dof_damping[:6].any()


def test_ant_actuators_and_options(gym_ant, our_ant):
    _, _, pairs = _joint_match(gym_ant, our_ant)
    assert our_ant.nu == gym_ant.nu == 8
    np.testing.assert_array_equal(our_ant.actuator_gear[:, 0], 150.0)
    assert not our_ant.actuator_gear[:, 1:].any()
    np.testing.assert_array_equal(our_ant.actuator_ctrlrange, [[-1.0, 1.0]] * 8)
    np.testing.assert_array_equal(our_ant.actuator_ctrllimited, 1)
    gym_by_joint = {gym_ant.actuator_trnid[a, 0]: a for a in range(gym_ant.nu)}
    for a in range(our_ant.nu):
        twin = gym_by_joint[pairs[our_ant.actuator_trnid[a, 0]]]
        np.testing.assert_array_equal(our_ant.actuator_gear[a], gym_ant.actuator_gear[twin])
        np.testing.assert_array_equal(our_ant.actuator_ctrlrange[a], gym_ant.actuator_ctrlrange[twin])
    assert our_ant.opt.timestep == gym_ant.opt.timestep == 0.01
    assert our_ant.opt.integrator == gym_ant.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert our_ant.opt.solver == gym_ant.opt.solver
    np.testing.assert_array_equal(our_ant.opt.gravity, gym_ant.opt.gravity)


def test_ant_trajectory_matches_gymnasium(gym_ant, our_ant):
    """Same controls (mapped by joint) give the same motion, floor contacts included."""
    _, _, pairs = _joint_match(gym_ant, our_ant)
    q_perm = list(range(7)) + [0] * 8
    v_perm = list(range(6)) + [0] * 8
    for a, b in pairs.items():
        q_perm[our_ant.jnt_qposadr[a]] = gym_ant.jnt_qposadr[b]
        v_perm[our_ant.jnt_dofadr[a]] = gym_ant.jnt_dofadr[b]
    gym_by_joint = {gym_ant.actuator_trnid[a, 0]: a for a in range(gym_ant.nu)}
    u_perm = [gym_by_joint[pairs[our_ant.actuator_trnid[a, 0]]] for a in range(our_ant.nu)]
    dg, do = mujoco.MjData(gym_ant), mujoco.MjData(our_ant)
    rng = np.random.default_rng(0)
    contacts = 0
    for _ in range(100):
        u = rng.uniform(-1, 1, our_ant.nu)
        do.ctrl[:] = u
        dg.ctrl[u_perm] = u
        mujoco.mj_step(gym_ant, dg)
        mujoco.mj_step(our_ant, do)
        contacts += do.ncon
        assert do.ncon == dg.ncon
    assert contacts > 0
    np.testing.assert_allclose(do.qpos, dg.qpos[q_perm], atol=1e-8)
    np.testing.assert_allclose(do.qvel, dg.qvel[v_perm], atol=1e-6)


# ---------------------------------------------------------------------------------------
# Command line


def cli(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "evojax_morph.mjcf", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=60)


ANT_JSON = os.path.join("evojax_morph", "assets", "ant.json")


def _assert_one_line_error(r, *needles):
    assert r.returncode == 2, r
    assert r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in r.stderr
    for needle in needles:
        assert needle in lines[0]


def test_cli_prints_xml():
    r = cli(ANT_JSON)
    assert r.returncode == 0, r.stderr
    assert r.stdout == mjcf.to_mjcf(G.ant())
    m = mujoco.MjModel.from_xml_string(r.stdout)
    assert m.nu == 8


def test_cli_writes_file(tmp_path):
    out = tmp_path / "out.xml"
    r = cli(ANT_JSON, "-o", out)
    assert r.returncode == 0, r.stderr
    assert r.stdout == ""
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nu == 8 and m.njnt == 9
    assert os.listdir(tmp_path) == ["out.xml"]  # no temporary file left
    r = cli(ANT_JSON, "--padded", "6x4", "--output", out)
    assert r.returncode == 0, r.stderr
    assert mujoco.MjModel.from_xml_path(str(out)).nu == 48


def _bad_genome(tmp_path):
    d = G.to_dict(G.ant())
    d["legs"][2]["segments"][0]["radius"] = -0.1
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    return path


def test_cli_invalid_genome(tmp_path):
    bad = _bad_genome(tmp_path)
    out = tmp_path / "out.xml"
    r = cli(bad, "-o", out)
    _assert_one_line_error(r, "legs[2].segments[0].radius", "must be > 0")
    assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == ["bad.json"]
    r = cli(bad)
    _assert_one_line_error(r, "legs[2].segments[0].radius: must be > 0, got -0.1")


def test_cli_invalid_genome_keeps_existing_output(tmp_path):
    bad = _bad_genome(tmp_path)
    out = tmp_path / "out.xml"
    out.write_text("previous")
    before = os.stat(out).st_mtime_ns
    r = cli(bad, "-o", out)
    _assert_one_line_error(r, "legs[2].segments[0].radius")
    assert out.read_text() == "previous" and os.stat(out).st_mtime_ns == before
    assert sorted(os.listdir(tmp_path)) == ["bad.json", "out.xml"]


def test_cli_missing_and_malformed(tmp_path):
    missing = tmp_path / "missing.json"
    _assert_one_line_error(cli(missing), str(missing), "cannot read genome file")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "evojax-morph/genome@1",\n "body": ')
    _assert_one_line_error(cli(bad, "-o", tmp_path / "o.xml"), str(bad), "malformed JSON")
    assert sorted(os.listdir(tmp_path)) == ["bad.json"]
    bad.write_text('{"format": "evojax-morph/genome@1", "body": {"shape": "sphere", "radius": NaN}, "legs": []}')
    _assert_one_line_error(cli(bad), "body.radius: must be finite")


def test_cli_padded_errors():
    _assert_one_line_error(cli(ANT_JSON, "--padded", "2x2"), "legs: 4 legs exceed the capacity of 2")
    _assert_one_line_error(cli(ANT_JSON, "--padded", "six"), "--padded")
    _assert_one_line_error(cli(ANT_JSON, "--padded", "0x4"), "--padded")


def test_cli_mujoco_rejection_is_an_error(tmp_path):
    """A genome that validates but that MuJoCo cannot compile (sizes far below a millimetre)."""
    ant = G.ant()
    tiny = ant.replace(legs=tuple(
        dataclasses.replace(leg, segments=tuple(dataclasses.replace(s, radius=1e-5, length=1e-5) for s in leg.segments))
        for leg in ant.legs
    ))
    path = tmp_path / "tiny.json"
    G.save(tiny, path)
    out = tmp_path / "o.xml"
    _assert_one_line_error(cli(path, "-o", out), str(path), "MuJoCo rejected")
    assert not out.exists()


def test_subnormal_numbers_compile():
    """MuJoCo's XML reader rejects subnormal numbers; a valid genome holding one still compiles."""
    g = G.Genome(G.Body("sphere", 0.2), (G.Leg((0.3, 0.0, 1e-310), (_hinge(axis=(1.0, -5e-324, 0.0)),
                                                                      _ball(rng=(0.0, 60.0)))),))
    G.validate(g, CAP)
    m, p = _compile_both(g)
    _check_per_genome(g, m)
    _check_padded(g, p, m)
    assert m.body("leg0_seg0").pos[2] == 0.0
