"""A population's diversity (:func:`diversity`, per generation in ``metrics.csv``, the report and
TensorBoard): distinct leg counts; distinct joint patterns (a genome's pattern: the joint
kinds of each leg, the legs sorted, so leg order does not count); and the mean pairwise
genome distance (:func:`genome_distances`): over the legs in a canonical order (most
segments first, then by joint kinds and lengths) and their segment slots, each slot whose
joint kind differs (none, hinge, ball: a missing leg or segment counts) costs 1, plus the
absolute difference of segment lengths in metres (a missing segment has length 0), plus
the body: 1 if the shapes differ, plus the absolute radius and length differences (metres;
a sphere's length is 0). Identical genomes are at distance 0; attachment points and hinge
axes do not count.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from evojax_morph.body import genome as G


_KINDS = {"hinge": 1, "ball": 2}  # 0: no segment in that slot


def _canonical_legs(genome: G.Genome) -> list[G.Leg]:
    """The legs in an order that does not depend on how breeding dealt them: most segments
    first, then by joint kinds, then by segment lengths (longest first)."""
    return sorted(genome.legs, key=lambda leg: (-len(leg.segments), tuple(s.joint for s in leg.segments),
                                                tuple(-s.length for s in leg.segments)))


def descriptor(genomes: Sequence[G.Genome]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fixed-length descriptors of ``genomes`` on the slots of the largest of them (L legs x
    S segments): joint kinds (n, L, S) int (0 none, 1 hinge, 2 ball), segment lengths
    (n, L, S) float (0 where none), body (n, 3) float (capsule 0/1, radius, length)."""
    n = len(genomes)
    legs = max((len(g.legs) for g in genomes), default=0)
    segs = max((len(leg.segments) for g in genomes for leg in g.legs), default=0)
    kinds, lengths, body = np.zeros((n, legs, segs), np.int8), np.zeros((n, legs, segs)), np.zeros((n, 3))
    for k, g in enumerate(genomes):
        body[k] = (g.body.shape == "capsule", g.body.radius, g.body.length or 0.0)
        for i, leg in enumerate(_canonical_legs(g)):
            for j, s in enumerate(leg.segments):
                kinds[k, i, j], lengths[k, i, j] = _KINDS[s.joint], s.length
    return kinds, lengths, body


def genome_distances(genomes: Sequence[G.Genome]) -> np.ndarray:
    """(n, n) genome distances (module docstring): segment slots of another joint kind (a
    missing leg or segment included) + |length differences| (m) + the body's shape (0/1),
    |radius| and |length| differences (m). Symmetric, 0 on the diagonal and between
    identical genomes."""
    kinds, lengths, body = descriptor(genomes)
    d = (kinds[:, None] != kinds[None]).sum(axis=(2, 3)).astype(float)
    d += np.abs(lengths[:, None] - lengths[None]).sum(axis=(2, 3))
    d += np.abs(body[:, None] - body[None]).sum(axis=2)
    return d


def joint_pattern(genome: G.Genome) -> tuple:
    """The joint kinds of every leg, legs sorted: the same for genomes that differ only in
    sizes, axes, ranges, attachment points or leg order."""
    return tuple(sorted(tuple(s.joint for s in leg.segments) for leg in genome.legs))


DIVERSITY_FIELDS = ("distinct_legs", "distinct_joints", "genome_distance")


def diversity(genomes: Sequence[G.Genome]) -> dict:
    """A population's diversity: ``distinct_legs`` (leg counts), ``distinct_joints`` (joint
    patterns, :func:`joint_pattern`) and ``genome_distance`` (the mean over every pair of
    :func:`genome_distances`; 0 for fewer than two genomes)."""
    genomes = list(genomes)
    n = len(genomes)
    mean = float(genome_distances(genomes)[np.triu_indices(n, 1)].mean()) if n > 1 else 0.0
    return {"distinct_legs": len({len(g.legs) for g in genomes}),
            "distinct_joints": len({joint_pattern(g) for g in genomes}), "genome_distance": mean}
