"""The project's interval estimates, one of each kind: the percentile interval of resampled values
(bootstraps) and the Student-t interval of paired per-seed differences. Every report row with an
interval comes from one of these two functions, so they read the same everywhere:
{"mean", "ci95_low", "ci95_high"} (plus "n_seeds" for the paired t interval)."""

from __future__ import annotations

import numpy as np


def percentile_interval(
    samples: np.ndarray, point: float, level: float = 0.95, digits: int | None = None
) -> dict[str, float]:
    """{mean: point, ci95_low, ci95_high}: the central `level` percentile interval of `samples`
    (resampled statistics, e.g. bootstrap means), each value rounded to `digits` when given."""
    tail = round((1 - level) / 2, 12)  # 0.025 exactly for level 0.95
    lo, hi = np.quantile(np.asarray(samples), [tail, 1 - tail])
    values = (float(point), float(lo), float(hi))
    if digits is not None:
        values = tuple(round(v, digits) for v in values)
    return dict(zip(("mean", "ci95_low", "ci95_high"), values, strict=True))


def paired_t_interval(a, b, digits: int = 5) -> dict[str, float | int | None]:
    """a - b paired by seed: the mean difference and its 95% Student-t interval (None with one seed)."""
    from scipy.stats import t

    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    n, m = len(d), float(d.mean())
    if n < 2:  # no interval from one seed
        return {"mean": round(m, digits), "ci95_low": None, "ci95_high": None, "n_seeds": n}
    half = float(t.ppf(0.975, n - 1) * d.std(ddof=1) / np.sqrt(n))
    return {
        "mean": round(m, digits),
        "ci95_low": round(m - half, digits),
        "ci95_high": round(m + half, digits),
        "n_seeds": n,
    }
