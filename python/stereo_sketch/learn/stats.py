"""Small statistics without scipy: the chi-square tail, the G-test and 95% intervals."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Z95 = 1.959963984540054
"""The two-sided 95% normal quantile."""


def _gamma_series(a: float, x: float) -> float:
    """Regularized lower incomplete gamma P(a, x) by its series (good for x < a + 1)."""
    term = total = 1.0 / a
    ap = a
    for _ in range(10_000):
        ap += 1.0
        term *= x / ap
        total += term
        if abs(term) < abs(total) * 1e-15:
            break
    return total * math.exp(-x + a * math.log(x) - math.lgamma(a))


def _gamma_cf(a: float, x: float) -> float:
    """Regularized upper incomplete gamma Q(a, x) by Lentz's continued fraction (x ≥ a + 1)."""
    tiny = 1e-300
    b = x + 1.0 - a
    c = 1.0 / tiny
    d = 1.0 / b
    h = d
    for i in range(1, 10_000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return h * math.exp(-x + a * math.log(x) - math.lgamma(a))


def chi2_sf(x: float, df: int) -> float:
    """P(X ≥ x) for X chi-square with ``df`` degrees of freedom (1 for df = 0)."""
    if df <= 0 or x <= 0.0:
        return 1.0
    a, half = df / 2.0, x / 2.0
    if half < a + 1.0:
        return max(0.0, 1.0 - _gamma_series(a, half))
    return _gamma_cf(a, half)


@dataclass(frozen=True, slots=True)
class GTest:
    """A G-test of independence on a contingency table (rows: contexts, columns: outcomes).

    Attributes:
        g: 2 Σ O ln(O / E), in nats × 2; twice the code length (nats) that knowing the row saves.
        df: (rows − 1)(columns − 1), over rows and columns that hold data.
        n: the table's total.
        p: the chi-square tail of ``g`` at ``df``.
        gain_bits: the description-length gain of coding outcomes given the row, net of the
            cost of the extra parameters at ½ log2 n bits each (> 0: the dependence pays).
    """

    g: float
    df: int
    n: int
    p: float
    gain_bits: float


def g_test(table: NDArray[np.int64]) -> GTest:
    """The G-test of a 2-D count table; empty rows and columns are dropped first."""
    t = np.asarray(table, dtype=np.float64)
    t = t[t.sum(axis=1) > 0][:, t.sum(axis=0) > 0] if t.size else t
    n = float(t.sum())
    if t.ndim != 2 or t.shape[0] < 2 or t.shape[1] < 2 or n <= 0.0:
        return GTest(0.0, 0, int(n), 1.0, 0.0)
    expected = np.outer(t.sum(axis=1), t.sum(axis=0)) / n
    mask = t > 0
    g = float(2.0 * np.sum(t[mask] * np.log(t[mask] / expected[mask])))
    g = max(g, 0.0)
    df = (t.shape[0] - 1) * (t.shape[1] - 1)
    gain = (g / 2.0 - df / 2.0 * math.log(n)) / math.log(2.0)
    return GTest(g, df, int(n), chi2_sf(g, df), gain)


def combine(tests: Sequence[GTest]) -> GTest:
    """Stratified G-tests summed (G and df add across independent strata)."""
    g = sum(t.g for t in tests)
    df = sum(t.df for t in tests)
    n = sum(t.n for t in tests)
    if df == 0:
        return GTest(g, 0, n, 1.0, 0.0)
    gain = sum((t.g / 2.0 - t.df / 2.0 * math.log(max(t.n, 1))) for t in tests) / math.log(2.0)
    return GTest(g, df, n, chi2_sf(g, df), gain)


@dataclass(frozen=True, slots=True)
class Interval:
    """A point estimate with a 95% interval."""

    value: float
    low: float
    high: float

    def to_json(self) -> dict[str, float]:
        """``{"value", "low", "high"}``."""
        return {"value": self.value, "low": self.low, "high": self.high}

    def __str__(self) -> str:
        return f"{self.value:.3g} [{self.low:.3g}, {self.high:.3g}]"


def wilson(successes: int, n: int) -> Interval:
    """The Wilson score 95% interval of a proportion: sane at 0 and n, unlike the normal one."""
    if n <= 0:
        return Interval(math.nan, math.nan, math.nan)
    p = successes / n
    z2 = Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(
    values: Sequence[float], rng: np.random.Generator, resamples: int = 2000
) -> Interval:
    """The mean with a percentile-bootstrap 95% interval (no normality assumed)."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return Interval(math.nan, math.nan, math.nan)
    if v.size == 1:
        return Interval(float(v[0]), float(v[0]), float(v[0]))
    idx = rng.integers(0, v.size, size=(resamples, v.size))
    means = v[idx].mean(axis=1)
    low, high = np.quantile(means, [0.025, 0.975])
    return Interval(float(v.mean()), float(low), float(high))
