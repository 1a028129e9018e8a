"""The best evolved body against the Ant: :func:`best_over_ant` (a ratio only where it means
something) and :func:`ant_comparison`, the one wording the console, the figures, the queries
and the report use.
"""

from __future__ import annotations

import numpy as np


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
