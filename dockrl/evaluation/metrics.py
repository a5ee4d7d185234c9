"""Summary statistics for evaluation: rates with Wilson intervals, step counts.

>>> round(wilson_interval(8, 10)[0], 3), round(wilson_interval(8, 10)[1], 3)
(0.49, 0.943)
>>> s = step_stats([10, 12, 14])
>>> s.mean, round(s.std, 3), s.n
(12.0, 2.0, 3)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from dockrl.errors import EvaluationError

#: Two-sided 95% normal quantile.
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial rate ``successes / n``.

    Unlike the normal approximation it stays inside [0, 1] and is sensible
    at 0 or n successes, which small evaluation runs produce often.

    >>> wilson_interval(0, 10)[0]
    0.0
    >>> round(wilson_interval(10, 10)[1], 6)
    1.0
    """
    if n < 0 or successes < 0 or successes > n:
        msg = f"wilson_interval: need 0 <= successes <= n, got successes={successes}, n={n}"
        raise EvaluationError(msg)
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class StepStats:
    """Mean, sample standard deviation and 95% CI half-width of step counts.

    ``ci95`` is the half-width ``1.96 * std / sqrt(n)``, the quantity the
    paper's tables call "95%CI" (Table 1: STD 107.59 over 100 trials gives
    21.09).
    """

    n: int
    mean: float
    std: float
    ci95: float

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def step_stats(steps: Sequence[float] | np.ndarray) -> StepStats:
    """Summarise step counts; empty input gives NaNs with n = 0.

    >>> round(step_stats([1.0] * 100).ci95, 6)
    0.0
    >>> step_stats([]).n
    0
    """
    arr = np.asarray(steps, dtype=np.float64)
    n = int(arr.size)
    if n == 0:
        return StepStats(0, math.nan, math.nan, math.nan)
    mean = float(arr.mean())
    std = float(arr.std(ddof=1)) if n > 1 else 0.0
    return StepStats(n, mean, std, Z95 * std / math.sqrt(n))


@dataclass(frozen=True)
class PairedDifference:
    """Difference of two success rates measured on the same episodes, with its 95% interval.

    ``diff = rate(a) - rate(b)``; ``low`` / ``high`` is Newcombe's (1998,
    method 10) score interval for paired proportions, which accounts for the
    correlation of the pairs (common random numbers) and stays in [-1, 1].
    ``wins`` / ``losses``: episodes where only ``a`` / only ``b`` succeeded.
    """

    n: int
    diff: float
    low: float
    high: float
    wins: int
    losses: int

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def paired_difference(a: Sequence[bool], b: Sequence[bool], z: float = Z95) -> PairedDifference:
    """:class:`PairedDifference` of two outcome sequences over the same episodes.

    >>> d = paired_difference([True] * 8 + [False] * 2, [True] * 5 + [False] * 5)
    >>> round(d.diff, 6), d.wins, d.losses, round(d.low, 3), round(d.high, 3)
    (0.3, 3, 0, -0.053, 0.567)
    >>> d = paired_difference([True] * 13 + [False] * 5,
    ...                       [True] * 8 + [False] * 5 + [True] + [False] * 4)
    >>> round(d.low, 4), round(d.high, 4)
    (-0.0485, 0.449)
    >>> paired_difference([True, False], [True, False]).diff
    0.0
    """
    if len(a) != len(b):
        msg = f"paired_difference: need one pair per episode, got {len(a)} and {len(b)} outcomes"
        raise EvaluationError(msg)
    n = len(a)
    if n == 0:
        return PairedDifference(0, math.nan, -1.0, 1.0, 0, 0)
    both = sum(1 for x, y in zip(a, b, strict=True) if x and y)
    wins = sum(1 for x, y in zip(a, b, strict=True) if x and not y)
    losses = sum(1 for x, y in zip(a, b, strict=True) if y and not x)
    neither = n - both - wins - losses
    p1, p2 = (both + wins) / n, (both + losses) / n
    l1, u1 = wilson_interval(both + wins, n, z)
    l2, u2 = wilson_interval(both + losses, n, z)
    denom = (both + wins) * (losses + neither) * (both + losses) * (wins + neither)
    raw = both * neither - wins * losses  # phi's numerator, corrected towards 0
    cross = raw - n / 2 if raw > n / 2 else float(min(raw, 0))  # (Altman et al. 2000, p. 52)
    phi = cross / math.sqrt(denom) if denom > 0 else 0.0
    delta = math.sqrt(max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2))
    eps = math.sqrt(max(0.0, (u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2))
    diff = p1 - p2
    return PairedDifference(n, diff, max(-1.0, diff - delta), min(1.0, diff + eps), wins, losses)


#: Two-sided 95% quantiles of Student's t for 1..30 degrees of freedom.
_T95 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)  # fmt: skip


def mean_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """``(mean, low, high)``: the mean of independent replicates with its 95% t interval.

    For fewer than two values the interval is the mean itself (NaN for none).

    >>> m, lo, hi = mean_interval([0.1, 0.2, 0.3])
    >>> round(m, 3), round(lo, 3), round(hi, 3)
    (0.2, -0.048, 0.448)
    """
    arr = np.asarray(values, dtype=np.float64)
    n = int(arr.size)
    if n == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(arr.mean())
    if n < 2:
        return (mean, mean, mean)
    t = _T95[n - 2] if n - 1 <= len(_T95) else Z95
    half = t * float(arr.std(ddof=1)) / math.sqrt(n)
    return (mean, mean - half, mean + half)
