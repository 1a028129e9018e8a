"""The padded template fitted to a generation's bodies: its key, the fit rule, growth, and
which slots of it a genome's segments take.

A template used to be the whole capacity (6 legs x 4 segments, a hinge and a ball joint in
every slot, both torso shapes). A :class:`TemplateSpec` says what a template holds instead:
``legs`` x ``segments`` slots, whether its slots carry a hinge joint, a ball joint (or both),
and whether its torso carries a sphere geom, a capsule geom (or both); and its ``pattern``:
which of those joint kinds each slot carries (hinge, ball, both, or none: a slot no body
uses has no body, dof, geom or contact). It is the key of the compiled program: every genome
it holds compiles into one static structure.

The fit rule (:func:`fit`): the cohort's (every genome trained in the generation, the Ant
baseline included) largest leg count and largest segment count, each rounded up to a size of
:func:`round_up` (every count from 2 up to 6 legs / 4 segments, the default capacity, then
even counts) and capped at ``env.capacity``; a joint kind or torso shape that no genome of the
cohort uses is dropped, and per slot the joint kinds no genome uses there (the slot
pattern, :func:`slot_pattern`). Only a slot that genomes of both kinds use carries both
joints, one of them held for each genome; a template fitted to one genome is its own model.
A template without a pattern (the capacity's, ``run.template full``, and every template
recorded before patterns) carries its kinds in every slot. Why these sizes (``benchmarks/RESULTS.md``, "What the template costs"):
one ``mjx.step`` costs 2.5 MFLOP at 4x2, 11.7 at 4x4, 21.4 at 5x4 and 35.3 at 6x4 (CPU
cost analysis): a leg more costs 65-80% more physics at 4 segments, in every step of every
generation after, while a recompile costs one compile. Rounding 5 legs up to 6 (legs in
{2, 4, 6}) would have made the paper's and the large preset's initial populations (5 legs of
4 segments at their seeds) train in the full template. Growth only (below) already bounds the
programs a run compiles: one per size step, at most ``(6 - 4) + (4 - 2) + 2`` with the Ant's
4 x 2 hinges as the floor, plus one per slot pattern step (a slot gains a kind at most twice;
over 9 generations of random fitness: 2 programs for ``paper``, 7 for ``paper-seeded``, whose
mutated Ants start with few mixed slots; ``benchmarks/RESULTS.md``). Above the default capacity every second size is skipped, so a
larger capacity does not mean more recompiles. Sizes below 2 are raised to 2 (a 1-leg or
1-segment template only ever arises with ``--baseline none`` and saves next to nothing).

Growth (:func:`grow`): within a run the template never shrinks; the next generation's is the
union of the current one and what its cohort needs (per slot: the union of the kinds), so a
run compiles one program per growth
(``run.template full`` keeps the capacity template, the behaviour before fitting). The spec of
each generation is recorded in ``checkpoint.json`` (``EvolutionState.template``: what the
generation about to be trained uses) and in ``gen_GGG/template.json`` (what its actors were
trained in); run directories from before have neither and mean the full capacity template.

A grown template keeps every observation entry and action slot of the old one at new
positions, so a trained agent moves over exactly (``td3/remap.py``, which needs the tasks'
observation layouts). :func:`slot_masks`: which slots of a template a genome's segments
take. Nothing here imports JAX or MuJoCo.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from evojax_morph.body import genome as G

MODES = ("fit", "full")  # run.template
MIN_SIZE = 2
EXACT_LEGS = 6  # every leg count up to this is a template size; above it, even counts
EXACT_SEGMENTS = 4


@dataclass(frozen=True)
class TemplateSpec:
    """What a padded template holds: ``legs`` x ``segments`` slots; hinge / ball: its slots
    carry a hinge / a ball joint (each with its motor); sphere / capsule: its torso carries
    that geom. It stands where a ``genome.Capacity`` is read (``max_legs``, ``max_segments``,
    ``slots``)."""

    legs: int
    segments: int
    hinge: bool = True
    ball: bool = True
    sphere: bool = True
    capsule: bool = True
    pattern: tuple[str, ...] | None = None

    def __post_init__(self):
        if self.pattern is not None:  # a JSON list reads back as the same key
            object.__setattr__(self, "pattern", tuple(self.pattern))
        for name in ("legs", "segments"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"template.{name}: must be an integer >= 1, got {v!r}")
        for name in ("hinge", "ball", "sphere", "capsule"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"template.{name}: must be true or false, got {getattr(self, name)!r}")
        if not (self.hinge or self.ball):
            raise ValueError("template: needs a hinge or a ball joint")
        if not (self.sphere or self.capsule):
            raise ValueError("template: needs a sphere or a capsule torso")
        if self.pattern is not None:
            _check_pattern(self)

    @classmethod
    def full(cls, capacity: G.Capacity) -> "TemplateSpec":
        """The whole capacity with every part: the template of runs before fitting."""
        return cls(capacity.max_legs, capacity.max_segments)

    @property
    def max_legs(self) -> int:
        return self.legs

    @property
    def max_segments(self) -> int:
        return self.segments

    @property
    def slots(self) -> int:
        return self.legs * self.segments

    @property
    def capacity(self) -> G.Capacity:
        return G.Capacity(self.legs, self.segments)

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(k for k in ("hinge", "ball") if getattr(self, k))

    @property
    def shapes(self) -> tuple[str, ...]:
        return tuple(k for k in ("sphere", "capsule") if getattr(self, k))

    def slot_joints(self, leg: int, segment: int) -> tuple[str, ...]:
        """The joint kinds the template's slot (leg, segment) carries: its pattern's, else
        every kind the template keeps; () for a slot the template leaves out."""
        if self.pattern is None:
            return self.joints
        return SLOT_KINDS[self.pattern[leg][segment]]

    def union(self, other: "TemplateSpec") -> "TemplateSpec":
        """The smallest template holding everything either holds (a template without a
        pattern holds every kind it keeps in every slot: so does the union)."""
        legs, segments = max(self.legs, other.legs), max(self.segments, other.segments)
        pattern = None
        if self.pattern is not None and other.pattern is not None:
            a, b = _padded(self.pattern, legs, segments), _padded(other.pattern, legs, segments)
            pattern = tuple("".join(_char(set(SLOT_KINDS[x]) | set(SLOT_KINDS[y])) for x, y in zip(la, lb))
                            for la, lb in zip(a, b))
        return TemplateSpec(legs, segments, self.hinge or other.hinge, self.ball or other.ball,
                            self.sphere or other.sphere, self.capsule or other.capsule, pattern)

    def covers(self, other: "TemplateSpec") -> bool:
        return self.union(other) == self

    def within(self, capacity: G.Capacity) -> bool:
        return self.legs <= capacity.max_legs and self.segments <= capacity.max_segments

    def check(self, genome: G.Genome) -> G.Genome:
        """The genome if this template holds it, else GenomeError naming the first misfit."""
        G.validate(genome, self.capacity)
        if not getattr(self, genome.body.shape):
            raise G.GenomeError(f"body.shape: {genome.body.shape}, but the template {self} has no {genome.body.shape} torso")
        for i, leg in enumerate(genome.legs):
            for j, s in enumerate(leg.segments):
                if not getattr(self, s.joint):
                    raise G.GenomeError(f"legs[{i}].segments[{j}].joint: {s.joint}, but the template {self} has no "
                                        f"{s.joint} joints")
                if s.joint not in self.slot_joints(i, j):
                    raise G.GenomeError(f"legs[{i}].segments[{j}].joint: {s.joint}, but the template {self} has no "
                                        f"{s.joint} joint in that slot")
        return genome

    def holds(self, genome: G.Genome) -> bool:
        try:
            self.check(genome)
            return True
        except G.GenomeError:
            return False

    def to_dict(self) -> dict:
        """As JSON: a template without a pattern is written as one recorded before patterns
        was (no ``pattern`` key), so an old run resumed writes the files it always wrote."""
        data = dataclasses.asdict(self)
        return data if self.pattern is not None else {k: v for k, v in data.items() if k != "pattern"}

    @classmethod
    def from_dict(cls, data) -> "TemplateSpec":
        if not isinstance(data, dict):
            raise ValueError(f"template: must be an object, got {type(data).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        # a template recorded before patterns has none: every slot carries every kind it keeps
        data = {"pattern": None, **data}
        missing = [n for n in names if n not in data]
        if unknown or missing:
            raise ValueError(f"template: fields {', '.join(names)} expected"
                             + (f"; unknown {', '.join(unknown)}" if unknown else "")
                             + (f"; missing {', '.join(missing)}" if missing else ""))
        return cls(**{n: data[n] for n in names})

    def __str__(self) -> str:
        slots = "" if self.pattern is None else f", slots {'/'.join(self.pattern)}"
        return f"{self.legs}x{self.segments} {'+'.join(self.joints)}, {'+'.join(self.shapes)} torso{slots}"


# A slot pattern: one string per leg, one character per segment slot, saying which joints the
# slot carries. A slot of both kinds holds the one a body does not use (body/mjcf.py); one of
# a single kind carries only that joint, no held dofs and no limit rows; an unused one has no
# body, joint, geom or contact at all.
SLOT_KINDS = {"h": ("hinge",), "b": ("ball",), "x": ("hinge", "ball"), "-": ()}


def _char(kinds) -> str:
    return {(): "-", ("hinge",): "h", ("ball",): "b", ("ball", "hinge"): "x"}[tuple(sorted(kinds))]


def _padded(pattern: tuple[str, ...], legs: int, segments: int) -> list[str]:
    return [(p + "-" * segments)[:segments] for p in pattern] + ["-" * segments] * (legs - len(pattern))


def _check_pattern(spec: "TemplateSpec") -> None:
    """ValueError unless the pattern has a string per leg, a known character per segment,
    its used slots a prefix of each leg (as a genome's segments are), and only kinds the
    template keeps."""
    p = spec.pattern
    if len(p) != spec.legs or any(not isinstance(x, str) or len(x) != spec.segments for x in p):
        raise ValueError(f"template.pattern: must be {spec.legs} strings of {spec.segments} characters, got {p!r}")
    if any(c not in SLOT_KINDS for x in p for c in x):
        raise ValueError(f"template.pattern: characters are {'/'.join(SLOT_KINDS)}, got {p!r}")
    if any("-" in x.rstrip("-") for x in p) or p[0][0] == "-":
        raise ValueError(f"template.pattern: a leg's used slots must come first, and the first leg's, got {p!r}")
    used = {k for x in p for c in x for k in SLOT_KINDS[c]}
    if not used <= set(spec.joints):
        raise ValueError(f"template.pattern: uses {'+'.join(sorted(used - set(spec.joints)))} joints, which the "
                         f"template leaves out")


def as_spec(template) -> TemplateSpec:
    """A TemplateSpec as it is; a ``genome.Capacity`` as its full template."""
    if isinstance(template, TemplateSpec):
        return template
    if isinstance(template, G.Capacity):
        return TemplateSpec.full(template)
    raise TypeError(f"expected a TemplateSpec or a genome.Capacity, got {type(template).__name__}")


# ---------------------------------------------------------------------------------------
# The fit rule, and growth


def round_up(n: int, exact: int) -> int:
    """The template size for a count ``n``: at least MIN_SIZE; every count up to ``exact``;
    above it the next even count."""
    n = max(int(n), MIN_SIZE)
    return n if n <= exact else n + n % 2


def needs(genomes: Iterable[G.Genome]) -> TemplateSpec:
    """The smallest template holding every genome: no rounding, no capacity."""
    genomes = list(genomes)
    if not genomes:
        raise ValueError("needs: no genomes")
    joints = {s.joint for g in genomes for leg in g.legs for s in leg.segments}
    shapes = {g.body.shape for g in genomes}
    legs, segments = max(len(g.legs) for g in genomes), max(len(leg.segments) for g in genomes for leg in g.legs)
    return TemplateSpec(legs, segments, "hinge" in joints, "ball" in joints, "sphere" in shapes, "capsule" in shapes,
                        slot_pattern(genomes, legs, segments))


def slot_pattern(genomes: Sequence[G.Genome], legs: int, segments: int) -> tuple[str, ...]:
    """The cohort's joint kinds per slot of a ``legs`` x ``segments`` template ('-': no body uses it)."""
    kinds = [[set() for _ in range(segments)] for _ in range(legs)]
    for g in genomes:
        for i, leg in enumerate(g.legs):
            for j, s in enumerate(leg.segments):
                kinds[i][j].add(s.joint)
    return tuple("".join(_char(k) for k in leg) for leg in kinds)


def fit(genomes: Iterable[G.Genome], capacity: G.Capacity) -> TemplateSpec:
    """The template of the fit rule (module docstring) for a cohort; within ``capacity``."""
    n = needs(genomes)
    if not n.within(capacity):
        raise G.GenomeError(f"a genome of {n.legs} legs x {n.segments} segments exceeds the capacity "
                            f"{capacity.max_legs} x {capacity.max_segments}")
    legs = min(round_up(n.legs, EXACT_LEGS), capacity.max_legs)
    segments = min(round_up(n.segments, EXACT_SEGMENTS), capacity.max_segments)
    return dataclasses.replace(n, legs=legs, segments=segments, pattern=tuple(_padded(n.pattern, legs, segments)))


def grow(current: TemplateSpec | None, genomes: Sequence[G.Genome], capacity: G.Capacity,
         mode: str = "fit") -> TemplateSpec:
    """The template a generation trains in: ``current`` (the run's so far; None before the
    first generation) grown by what ``genomes`` (its cohort) need, never shrunk. ``mode``
    ``full``: the capacity template, whatever the cohort."""
    if mode not in MODES:
        raise ValueError(f"run.template: must be one of {', '.join(MODES)}, got {mode!r}")
    wanted = TemplateSpec.full(capacity) if mode == "full" else fit(genomes, capacity)
    return wanted if current is None else current.union(wanted)


# ---------------------------------------------------------------------------------------
# Which slots of a template a genome's segments take


def slot_masks(genome: G.Genome, capacity: G.Capacity) -> tuple[np.ndarray, np.ndarray]:
    """(hinge, ball): (slots,) float32 masks of the slots holding a hinge / a ball joint.
    Slot ``i * max_segments + j`` is segment j of leg i; hinge + ball is the action mask.
    ``capacity``: a Capacity or a TemplateSpec (its slots)."""
    hinge = np.zeros(capacity.slots, np.float32)
    ball = np.zeros(capacity.slots, np.float32)
    for i, leg in enumerate(genome.legs):
        for j, seg in enumerate(leg.segments):
            (hinge if seg.joint == "hinge" else ball)[i * capacity.max_segments + j] = 1.0
    return hinge, ball


def action_mask(genome: G.Genome, capacity: G.Capacity) -> np.ndarray:
    """(slots,) float32: 1.0 where the slot holds a real segment."""
    hinge, ball = slot_masks(genome, capacity)
    return hinge + ball


# ---------------------------------------------------------------------------------------
# A cohort in a few programs (``run.programs``)

_DOFS = {"h": 1, "b": 3, "x": 4, "-": 0}


def step_proxy(spec: TemplateSpec) -> float:
    """A step's cost from the template's sizes alone (no MuJoCo): Newton's nv x nv Hessian
    over the constraint rows plus a per-row term (fitted to ``benchmarks/template_cost.py``'s sizes and FLOPs, 2026-12-24),
    with nv the free joint's 6 plus the slots' dofs and the rows 4 per geom (a floor contact's
    pyramid) plus a held joint's limit row per slot of both kinds."""
    pattern = spec.pattern or ("".join(_char(spec.joints) for _ in range(spec.segments)),) * spec.legs
    slots = "".join(pattern)
    nv = 6 + sum(_DOFS[c] for c in slots)
    geoms = sum(c != "-" for c in slots) + len(spec.shapes)
    nefc = 4 * geoms + slots.count("x")
    return nefc * (13.4 * nv * nv + 4600.0)


def partition(genomes: Sequence[G.Genome], k: int, capacity: G.Capacity, cost=None) -> list[list[int]]:
    """The cohort in at most ``k`` groups of similar bodies, one program (template) each:
    greedy merging of the pair of groups whose fitted template adds the least to the summed
    cost (``cost(spec, members)``: what a group of ``members`` genomes pays in its fitted
    template ``spec``; default ``len(members) * step_proxy(spec)``: each body pays its
    template's step). Deterministic: the same genomes give the same groups (ties go to the
    first pair). Indices into ``genomes``, each group in increasing order, groups by their
    first index."""
    cost = cost or (lambda spec, members: len(members) * step_proxy(spec))
    if k < 1:
        raise ValueError(f"partition: k must be >= 1, got {k}")

    def priced(group):
        members = [genomes[i] for i in group]
        return cost(fit(members, capacity), members)

    # groups by id, each with its rank (its place in the list of groups: a merge takes the
    # first one's) and cost; the pairs' merges priced once each, so a cohort of n bodies costs
    # O(n^2) fits rather than O(n^3)
    groups = {i: [i] for i in range(len(genomes))}
    rank = {i: i for i in groups}
    costs = {i: priced(g) for i, g in groups.items()}

    def pair(a, b):
        merged = sorted(groups[a] + groups[b])
        c = priced(merged)
        return c - costs[a] - costs[b], c

    merges = {(a, b): pair(a, b) for a in groups for b in groups if a < b}
    new = len(genomes)
    while len(groups) > k:
        a, b = min(merges, key=lambda p: (merges[p][0], *sorted((rank[p[0]], rank[p[1]]))))
        merged_cost = merges[a, b][1]
        groups[new], costs[new], rank[new] = sorted(groups[a] + groups[b]), merged_cost, min(rank[a], rank[b])
        for gone in (a, b):
            del groups[gone], costs[gone], rank[gone]
        merges = {p: v for p, v in merges.items() if a not in p and b not in p}
        merges |= {(other, new): pair(other, new) for other in groups if other != new}
        new += 1
    return [groups[i] for i in sorted(groups, key=rank.get)]
