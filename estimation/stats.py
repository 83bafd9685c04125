"""Median, mean and standard deviation of the small 1-D samples a frame takes dozens of, as numpy computes them, without its overhead.

``np.median`` costs ~18 µs a call whatever the size (axis handling, a NaN check, a mean of the two middle
values) and ``ndarray.mean`` or ``std`` ~4–10 µs, where the arithmetic on a few to a few hundred samples is a fraction of
a microsecond: the brightness samples of the pad's parts, the rim's residuals, the tilt terms, the colour samples. All give the
same floating-point result as numpy's, bit for bit: the same middle values averaged the same way, the same
reduction divided by the same count, the same squares of the same deviations.
"""

from __future__ import annotations

import math

import numpy as np


def median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D float64 or integer array: the middle value, or the mean of the two middle ones; NaN if any value is NaN
    or there are none (as numpy's, but without its warning for an empty sample)."""
    n = len(values)
    if n == 0:
        return math.nan
    half = n // 2
    # The largest value is placed too: NaN sorts last, which is how numpy's median finds one.
    part = np.partition(values, (half, n - 1) if n % 2 else (half - 1, half, n - 1))
    if math.isnan(part[n - 1]):
        return math.nan
    # numpy sums from +0.0, so a median of -0.0 comes back as 0.0.
    return 0.0 + float(part[half]) if n % 2 else (0.0 + float(part[half - 1]) + float(part[half])) / 2


def mean(values: np.ndarray) -> float:
    """``np.mean`` of a 1-D float64 or boolean array (a boolean one's share of True); NaN for none."""
    n = len(values)
    if n == 0:
        return math.nan
    if values.dtype == np.bool_:
        return np.count_nonzero(values) / n
    return float(values.sum()) / n


def std(values: np.ndarray) -> float:
    """``np.std`` of a 1-D float64 array (the population's, ``ddof`` 0); NaN for none."""
    n = len(values)
    if n == 0:
        return math.nan
    deviation = values - float(values.sum()) / n
    return math.sqrt(float((deviation * deviation).sum()) / n)
