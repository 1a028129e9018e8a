"""Did a generation's bodies learn? A verdict whose rule and numbers are fixed here, before the
runs it judges.

A trained body **learned** when the mean fitness return of its last :data:`LAST` evaluations beats
its own t = 0 evaluation (the policy it started with, before any update) by at least
:data:`LEARN_MARGIN`, and beats standing still (:data:`STANDING`, about 0 under the paper's
fitness) by as much: a body whose untrained policy thrashed and fell, and which only learnt to
stand, gains on its t = 0 without walking. The Ant **reaches** :data:`ANT_TARGET` when its best
evaluation is at or above it (the paper's and the TD3 paper's max-over-history reading of "the Ant reaches 3000"). Both read
the fitness return (``curves.csv``'s ``fitness_return``: for the ``paper*`` presets the paper's
reward of the same episodes), so the numbers are in the paper's fitness units. The report shows
the verdict for generation 0, the one whose bodies all start untrained.

    rows = verdict(load_generation(run_dir, 0))
    for line in lines(rows): print(line)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evojax_morph.store.generation import GenerationRecord
from evojax_morph.store.rundir import ROLE_ANT, ROLE_EVOLVED
from evojax_morph.view import query

LAST = 3
"""Evaluations averaged for a body's last fitness: a mean, so that one lucky evaluation cannot make
a body learned, over the end of its training, so that a body must keep what it learnt."""

LEARN_MARGIN = 25.0
"""How far above both its t = 0 fitness and :data:`STANDING` a body's last fitness must be, in the
paper's fitness (forward reward summed over the episode, i.e. metres walked x 20 at dt 0.05, less
0.05 x the summed squared controls): 25 is walking 1.25 m further over an episode. Fixed before
the GPU runs from what scores without walking (``python benchmarks/standing_fitness.py --starts
10``, a one-off script until b7adbdb, the ``paper`` preset's first 10 bodies and the Ant in CPU
MuJoCo, 2026-12-25): zero actions
from 10 starts each, 110 episodes, all lasting the 1000 steps, score -8.1 to 8.8 (a spread of
16.8); one episode of uniform random actions per body ends within 27-587 steps (one body's lasts
the 1000) and scores -68.2 to 39.9. So 25 is 1.5 x the standing spread and 3 x the largest
standing score; it is also the margin ``benchmarks/parity.py`` applies to the same fitness
(``LEARN_MARGIN["walk"]``), so the two verdicts agree. A gain from a t = 0 that thrashed (random
actions reach -68) to standing is what :data:`STANDING` keeps out."""

STANDING = 0.0
"""The paper's fitness of a body that stands still: 0 give or take 9 (above), since the paper's
reward pays nothing for staying up."""

ANT_TARGET = 3000.0
"""The paper's Ant: about 3000 under its reward (as the TD3 paper's Ant under Gymnasium's)."""


@dataclass(frozen=True)
class Body:
    """One trained body of a generation: its t = 0 and last fitness (NaN where missing), its best
    evaluation and whether it learned (:data:`LEARN_MARGIN`). ``evals``: its evaluations."""

    individual: int
    role: str
    t0: float
    last: float
    best: float
    evals: int

    @property
    def gain(self) -> float:
        return self.last - self.t0

    @property
    def learned(self) -> bool:
        """Its last fitness beat its t = 0 and standing still by the margin; False with fewer than
        LAST + 1 evaluations (the last ones would include t = 0)."""
        return (self.evals > LAST and bool(np.isfinite(self.gain)) and self.gain >= LEARN_MARGIN
                and self.last >= STANDING + LEARN_MARGIN)


def verdict(g: GenerationRecord) -> list[Body]:
    """Every trained body of ``g`` (a kept survivor was not trained in it: left out), in order."""
    rows = query.trained_rows(g)
    return bodies(rows, [g.roles[i] for i in rows], g.curves[rows], g.env_steps[rows])


def bodies(individuals, roles, curves, env_steps) -> list[Body]:
    """The verdict of trained rows: their individuals and roles, (n, k) fitness returns and env
    steps, NaN past a row's evaluations (a written generation's, or ``store.generation.SoFar``'s:
    the evaluations so far of one that did not finish)."""
    out = []
    for i, role, row, at in zip(individuals, roles, np.asarray(curves, np.float64), np.asarray(env_steps, np.float64)):
        written = np.isfinite(at)
        curve, steps = row[written], at[written]
        t0 = float(curve[0]) if len(curve) and steps[0] == 0 else float("nan")
        tail = curve[-LAST:]
        last = float(np.mean(tail)) if len(tail) and np.all(np.isfinite(tail)) else float("nan")
        best = float(np.nanmax(curve)) if np.any(np.isfinite(curve)) else float("nan")
        out.append(Body(int(i), role, t0, last, best, len(curve)))
    return out


def _num(v: float) -> str:
    return f"{v:.1f}" if np.isfinite(v) else "n/a"


def table(rows: list[Body]) -> list[dict]:
    """The verdict as table rows (the report's HTML table, the console's lines)."""
    return [{"individual": b.individual, "role": b.role, "t0_fitness": _num(b.t0),
             f"last_{LAST}_mean": _num(b.last), "gain": _num(b.gain), "best": _num(b.best), "evaluations": b.evals,
             "learned": "yes" if b.learned else "no"} for b in rows]


def summary_lines(rows: list[Body]) -> list[str]:
    """The verdict in two lines: k of N evolved bodies learned; the Ant against ANT_TARGET."""
    evolved = [b for b in rows if b.role == ROLE_EVOLVED]
    k = sum(b.learned for b in evolved)
    out = [f"{k} of {len(evolved)} evolved bodies learned (the mean fitness of their last {LAST} evaluations "
           f">= {LEARN_MARGIN:g} + the larger of their t = 0 fitness and standing still's {STANDING:g})"]
    for ant in (b for b in rows if b.role == ROLE_ANT):
        reached = "reached" if np.isfinite(ant.best) and ant.best >= ANT_TARGET else "did not reach"
        out.append(f"the Ant {reached} {ANT_TARGET:g}: best evaluation {_num(ant.best)}, last {LAST} mean "
                   f"{_num(ant.last)}, t = 0 {_num(ant.t0)} ({'learned' if ant.learned else 'not learned'})")
    return out


def lines(rows: list[Body]) -> list[str]:
    """The verdict for a terminal: one line per body, then :func:`summary_lines`."""
    head = f"{'body':>4} {'role':<12} {'t = 0':>8} {f'last {LAST}':>8} {'gain':>8} {'best':>8} {'evals':>5}  learned"
    body = [f"{b.individual:>4} {b.role:<12} {_num(b.t0):>8} {_num(b.last):>8} {_num(b.gain):>8} {_num(b.best):>8} "
            f"{b.evals:>5}  {'yes' if b.learned else 'no'}" for b in rows]
    return [head, *body, *summary_lines(rows)]
