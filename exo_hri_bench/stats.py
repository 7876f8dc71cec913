"""Statistics of leaderboard cells and learning curves: means and medians with 95 % bootstrap
confidence intervals.

The interval is scipy's ``stats.bootstrap`` (percentile method, 2000 resamples) with a seeded
generator, so the same numbers give the same interval. One value has no spread: its interval is
that value. :func:`mean_ci` drops non-finite values (an episode whose metric is undefined) first
and reports the count that remains; :func:`median_ci` keeps ``None`` and +inf as a band never
reached, larger than every time.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
RESAMPLES = 2000


def mean_ci(values: Sequence[float], seed: int = 0, confidence: float = CONFIDENCE,
            resamples: int = RESAMPLES) -> dict[str, float | int | None]:
    """``{"mean", "ci_low", "ci_high", "n"}`` of the finite ``values`` (None when there are none)."""
    x = np.asarray([v for v in values if v is not None], float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": None, "ci_low": None, "ci_high": None, "n": 0}
    mean = float(x.mean())
    if x.size == 1 or np.all(x == x[0]):
        return {"mean": mean, "ci_low": mean, "ci_high": mean, "n": int(x.size)}
    res = stats.bootstrap((x,), np.mean, confidence_level=confidence, n_resamples=resamples,
                          method="percentile", rng=np.random.default_rng(seed))
    return {"mean": mean, "ci_low": float(res.confidence_interval.low),
            "ci_high": float(res.confidence_interval.high), "n": int(x.size)}


def median_reached(values: Sequence[float | None]) -> float | None:
    """The median where ``None`` (or +inf) — a band never reached — counts as larger than every
    value; ``None`` if the median is such a value."""
    m = float(np.median(np.asarray([np.inf if v is None else v for v in values], float)))
    return None if not np.isfinite(m) else m


def median_ci(values: Sequence[float | None], seed: int = 0, confidence: float = CONFIDENCE,
              resamples: int = RESAMPLES) -> dict[str, float | int | None]:
    """``{"median", "ci_low", "ci_high", "n"}`` of ``values`` where ``None`` (or +inf) is a value
    larger than every other — a band never reached — and any of the three that lands there is
    ``None``. The interval is the same seeded percentile bootstrap as :func:`mean_ci`'s."""
    x = np.asarray([np.inf if v is None else v for v in values], float)
    if x.size == 0 or np.isnan(x).any():
        return {"median": None, "ci_low": None, "ci_high": None, "n": int(x.size)}
    finite = x[np.isfinite(x)]
    top = float(finite.max()) if finite.size else 0.0
    # +inf stands in as a finite value above every other, so the percentiles never interpolate to NaN;
    # a statistic above ``top`` holds a never-reached value, and is None.
    x = np.where(np.isfinite(x), x, top + 1.0)

    def back(v: float) -> float | None:
        return None if v > top else float(v)

    med = median_reached(values)
    if x.size == 1 or np.all(x == x[0]):
        return {"median": med, "ci_low": med, "ci_high": med, "n": int(x.size)}
    res = stats.bootstrap((x,), np.median, confidence_level=confidence, n_resamples=resamples,
                          method="percentile", rng=np.random.default_rng(seed))
    return {"median": med, "ci_low": back(float(res.confidence_interval.low)),
            "ci_high": back(float(res.confidence_interval.high)), "n": int(x.size)}
