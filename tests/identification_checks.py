"""What the identification tests assert on: the worst identifiable combination, not a median.

A base parameter is identifiable from a log when its standard error is a small part of its
value; the tests bound the worst relative error over those (and the worst error in standard
errors over all of them), so one badly estimated combination cannot hide behind the others.
"""

from __future__ import annotations

import numpy as np


def worst_identifiable(beta, truth, std_error, rse_max: float = 0.1
                       ) -> tuple[float, int, float]:
    """(worst relative error over the identifiable combinations, how many there are, worst
    |error| / standard error over all).

    Identifiable: relative standard error std_error / |truth| at most rse_max.
    """
    beta, truth, se = (np.asarray(v, dtype=float) for v in (beta, truth, std_error))
    rel = np.abs(beta - truth) / np.abs(truth)
    ok = se / np.abs(truth) <= rse_max
    worst = float(rel[ok].max()) if ok.any() else float("nan")
    z = np.abs(beta - truth) / np.where(se > 0, se, np.inf)
    return worst, int(ok.sum()), float(z.max())
