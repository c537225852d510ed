"""Per-condition statistics of a campaign: success counts, Wilson 95 % intervals, medians."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

#: Two-sided 95 % standard normal quantile, ``Phi^-1(0.975)``.
Z95 = 1.959963984540054

#: Touchdown columns whose medians ``summary.csv`` gives (over the runs that touched down).
MEDIAN_COLUMNS = ("time_s", "horizontal_error_m", "vertical_speed_mps", "tilt_deg")


def wilson_interval(successes: int, runs: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927).

    ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = k/n``; it stays in
    ``[0, 1]`` and is not degenerate at ``k = 0`` or ``k = n``. ``(nan, nan)`` for ``n = 0``.

    Parameters
    ----------
    successes, runs : int
        ``k`` and ``n`` (``0 <= k <= n``).
    z : float
        Normal quantile of the two-sided level (default: 95 %).
    """
    if runs <= 0:
        return math.nan, math.nan
    if not 0 <= successes <= runs:
        raise ValueError(f"need 0 <= successes <= runs, got {successes}/{runs}")
    n, p, z2 = float(runs), successes / runs, z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == runs else min(1.0, centre + half)
    return lo, hi


def _median(values: Sequence[float]) -> float:
    xs = sorted(v for v in values if math.isfinite(v))
    if not xs:
        return math.nan
    m = len(xs) // 2
    return xs[m] if len(xs) % 2 else 0.5 * (xs[m - 1] + xs[m])


def condition_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``runs, successes, success_rate, ci_low, ci_high`` and ``median_<column>`` of the rows.

    ``rows`` are one condition's runs with a boolean ``success`` and float touchdown columns
    (NaN where there was no touchdown); medians skip NaN.
    """
    n = len(rows)
    k = sum(1 for r in rows if r["success"])
    lo, hi = wilson_interval(k, n)
    out: dict[str, Any] = {
        "runs": n,
        "successes": k,
        "success_rate": k / n if n else math.nan,
        "ci_low": lo,
        "ci_high": hi,
    }
    for col in MEDIAN_COLUMNS:
        out[f"median_{col}"] = _median([float(r[col]) for r in rows])
    return out
