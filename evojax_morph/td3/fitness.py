"""A body's fitness from its evaluation history: the selection rule ``run.fitness``.

Every body is evaluated at t = 0 (before any update: the untrained policy, or for a
continued survivor or an inheriting child the agent it starts from) and after every
``td3.eval_every`` env steps. Its fitness is one number read off those evaluations:

* ``max`` (the seed's rule, the default): the maximum over the whole history, t = 0
  included. It reproduces the paper, but at short budgets it can rank bodies by how well
  their *untrained* policy stands still: under the seed's reward the untrained Ant scored
  -8.8 and beat every later evaluation through 100k env steps (a CPU parity run, issue 20).
* ``max-trained``: the maximum over the evaluations made after learning started in the
  generation, i.e. at more than ``td3.warmup_steps`` env steps (the warm-up's random
  actions change no weights, so every evaluation up to its end scores the starting policy
  again). It ranks what TD3 taught. The rule is the same for every row of a generation, so
  it is one schedule: a continued survivor (``--run.survivors continue``) and an inheriting
  child (``--run.inherit parent``) start the generation with a trained policy, but that
  policy's score (its t = 0 and warm-up evaluations) does not count either; their fitness
  is what the generation's training made of it (for a continued survivor it may fall below
  the fitness it was kept with). A kept survivor (``keep``) is not trained again and keeps
  the fitness this rule gave it in the generation that trained it.
* ``mean-last``: the mean of the last ``run.fitness_last`` evaluations (all of them when
  there are fewer), so one lucky evaluation cannot make a body; it rewards where training
  ended rather than its best moment.

:func:`select` is the rule over one or more histories, written once for both ``numpy``
(the host: the curves a run writes) and ``jax.numpy`` (the device: the evaluation ring of
``td3.train.EvalHistory``, read on every evaluation chunk); it also returns the env step of
the evaluation that gave the fitness (``mean-last``: the first of those averaged). This
module imports no JAX.
"""

from __future__ import annotations

import dataclasses

import numpy as np

MODES = ("max", "max-trained", "mean-last")


@dataclasses.dataclass(frozen=True)
class FitnessRule:
    """``run.fitness`` (mode), ``run.fitness_last`` (last) and the learner's
    ``td3.warmup_steps``, which ``max-trained`` needs."""

    mode: str = "max"
    last: int = 5
    warmup_steps: int = 0

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"fitness rule: mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.last < 1:
            raise ValueError(f"fitness rule: last must be >= 1, got {self.last}")


def select(xp, returns, steps, count, rule: FitnessRule, best=None):
    """(fitness, step) of histories under ``rule``, on any leading axes.

    returns, steps: (..., H) a ring of the last H evaluations (the one at count - 1 is the
    latest; with count <= H, slot i is evaluation i, as in chronological curves); steps -1
    (or anything) in slots never written. count: (...) evaluations made. best: (...) the
    exact running maximum over all of them (``EvalHistory.best``), used by ``max`` where
    the ring may have dropped older evaluations. Non-finite returns must be -inf (as the
    learner records them). fitness is -inf where no evaluation counts; step -1 where the
    fitness is not finite or its evaluation is no longer in the ring. Ties go to the
    earliest evaluation (a policy that never beat its t = 0 score has its fitness at t = 0)."""
    H = returns.shape[-1]
    count = xp.asarray(count)
    ages = (count[..., None] - 1 - xp.arange(H)) % H  # evaluations ago each slot was written (0: latest)
    held = ages < xp.minimum(count, H)[..., None]
    none = xp.full(count.shape, -1, dtype=steps.dtype)
    if rule.mode == "mean-last":
        used = held & (ages < rule.last)
        n = xp.minimum(count, rule.last)
        f = xp.sum(xp.where(used, returns, 0.0), axis=-1) / xp.maximum(n, 1)
        pick = n - 1  # the age of the first evaluation averaged
        counts = count > 0
    else:
        eligible = held if rule.mode == "max" else held & (steps > rule.warmup_steps)
        vals = xp.where(eligible, returns, -xp.inf)
        f = xp.max(vals, axis=-1)
        if rule.mode == "max" and best is not None:
            f = xp.asarray(best, dtype=f.dtype)
        pick = xp.max(xp.where(eligible & (vals == f[..., None]), ages, -1), axis=-1)  # the oldest of ties
        counts = xp.any(eligible, axis=-1)
    f = xp.where(counts, f, -xp.inf)
    step = xp.sum(xp.where(held & (ages == pick[..., None]), steps, 0), axis=-1)
    step = xp.where(counts & xp.isfinite(f) & (pick >= 0), step, none)
    return f, step


def of_curves(curves, steps, rule: FitnessRule):
    """(fitness, step) per row of chronological curves as a run writes them: (n, k) float
    returns and env steps, NaN where a row has fewer evaluations. step is NaN where none."""
    curves, steps = np.atleast_2d(np.asarray(curves, np.float64)), np.atleast_2d(np.asarray(steps, np.float64))
    written = np.isfinite(steps)
    count = written.sum(axis=-1)
    if curves.shape[-1] == 0:
        return np.full(len(curves), -np.inf), np.full(len(curves), np.nan)
    returns = np.where(written, np.where(np.isnan(curves), -np.inf, curves), np.nan)
    f, step = select(np, returns, np.where(written, steps, -1).astype(np.int64), count, rule)
    return f.astype(np.float64), np.where(step >= 0, step, np.nan).astype(np.float64)


def t0_returns(curves, steps) -> np.ndarray:
    """(n,) each row's evaluation at env step 0 (its first), NaN where a row has none."""
    curves, steps = np.atleast_2d(np.asarray(curves, np.float64)), np.atleast_2d(np.asarray(steps, np.float64))
    if curves.shape[-1] == 0:
        return np.full(len(curves), np.nan)
    return np.where(steps[:, 0] == 0, curves[:, 0], np.nan)


def step_of(fitness, curves, steps) -> np.ndarray:
    """(n,) the env step of each row's first evaluation whose return is exactly its fitness,
    NaN where none is (a mean, or a non-finite fitness): what a run from before the
    fitness_step column can still tell (its rule was a maximum unless it said otherwise)."""
    fitness = np.asarray(fitness, np.float64).reshape(-1)
    curves, steps = np.atleast_2d(np.asarray(curves, np.float64)), np.atleast_2d(np.asarray(steps, np.float64))
    out = np.full(len(fitness), np.nan)
    for i, f in enumerate(fitness):
        hit = np.flatnonzero((curves[i] == f) & np.isfinite(steps[i])) if np.isfinite(f) and i < len(curves) else []
        if len(hit):
            out[i] = steps[i, hit[0]]
    return out


def no_better_than_t0(fitness, t0) -> np.ndarray:
    """(n,) bool: a body whose fitness is not above its t = 0 evaluation (training never
    beat the policy it started with; under ``max`` its fitness is that t = 0 score). False
    where either is missing."""
    fitness, t0 = np.asarray(fitness, np.float64), np.asarray(t0, np.float64)
    with np.errstate(invalid="ignore"):
        return np.isfinite(t0) & ~np.isnan(fitness) & (fitness <= t0)


def t0_note(flags, where: str, mode: str | None) -> str | None:
    """The note when most of the bodies trained (``flags``: :func:`no_better_than_t0` of
    each) never beat their t = 0 evaluation; None otherwise. ``where``: e.g. "gen 0"."""
    flags = np.asarray(flags, bool)
    n, k = flags.size, int(flags.sum())
    if n == 0 or 2 * k <= n:
        return None
    text = (f"note: {where}: {k} of {n} bodies trained never beat their t = 0 evaluation (before the "
            "generation's first update)")
    if mode == "max":
        return text + ("; under run.fitness max that t = 0 score is their fitness, so selection ranks the "
                       "policies they started with (run.fitness max-trained ranks what training taught)")
    return text
