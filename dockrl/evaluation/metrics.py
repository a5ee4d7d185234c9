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
