"""One generation in a few numbers, computed once for everyone who shows it: :func:`summarize`
(the fittest evolved body, the evolved bodies' mean, the Ant) for the loop's metrics.csv,
the progress table and TensorBoard, the queries and the figures; :func:`best_over_ant` (a
ratio only where it means something) and :func:`ant_comparison`, the one wording of the best
evolved body against the Ant that the console, the figures, the queries and the report use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from evojax_morph.store.rundir import ROLE_ANT, ROLE_EVOLVED


@dataclass(frozen=True)
class Summary:
    """A generation's evolved bodies against the Ant.

    ``best_index``: the fittest evolved body (NaN counts as -inf, ties go to the lower
    index; None without evolved bodies) and ``best`` its fitness (NaN without one); ``mean``:
    the mean of the evolved bodies' finite fitness values (-inf where none is finite);
    ``ant``: the Ant baseline's fitness (NaN without the Ant)."""

    best_index: int | None
    best: float
    mean: float
    ant: float

    @property
    def ratio(self) -> float | None:
        """best / ant where that means something (:func:`best_over_ant`), else None."""
        return best_over_ant(self.best, self.ant)

    @property
    def versus(self) -> str:
        """The comparison in words (:func:`ant_comparison`)."""
        return ant_comparison(self.best, self.ant)


def summarize(fitness: Sequence[float], roles: Sequence[str]) -> Summary:
    """The :class:`Summary` of one generation's rows (``fitness`` and ``roles``, one per body)."""
    f = np.asarray(fitness, dtype=float).reshape(-1)
    evolved = [i for i, r in enumerate(roles) if r == ROLE_EVOLVED]
    ants = [i for i, r in enumerate(roles) if r == ROLE_ANT]
    key = np.where(np.isnan(f), -np.inf, f)
    best = max(evolved, key=lambda i: (key[i], -i)) if evolved else None
    finite = f[evolved][np.isfinite(f[evolved])] if evolved else np.zeros(0)
    return Summary(best, float(f[best]) if best is not None else math.nan,
                   float(np.mean(finite)) if finite.size else -math.inf, float(f[ants[0]]) if ants else math.nan)


def _real(x) -> bool:
    return x is not None and bool(np.isfinite(x))


def best_over_ant(best: float | None, ant: float | None) -> float | None:
    """best / ant when both are finite and the Ant's fitness is > 0, else None (a ratio of
    returns means nothing when the Ant's return is zero or negative)."""
    return float(best) / float(ant) if _real(best) and _real(ant) and ant > 0 else None


def ant_comparison(best: float | None, ant: float | None) -> str:
    """The best evolved fitness against the Ant's, as shown everywhere (console, report,
    figures, api.summary): ``"best/ant 1.23"`` when :func:`best_over_ant` is defined;
    ``"best - ant = +12.3 (best/ant n/a: Ant <= 0)"`` when both are finite but the Ant's
    fitness is <= 0; ``"best/ant n/a"`` when either is missing or not finite."""
    ratio = best_over_ant(best, ant)
    if ratio is not None:
        return f"best/ant {ratio:.2f}"
    if _real(best) and _real(ant):
        return f"best - ant = {float(best) - float(ant):+.1f} (best/ant n/a: Ant <= 0)"
    return "best/ant n/a"
