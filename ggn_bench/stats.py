"""Statistics for success rates: confidence intervals and the regression test used by ``check``.

Pure functions on counts, so the report and the check agree on every number and the
formulas can be tested against hand-computed values.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _sps

Interval = tuple[float, float]


def _z(confidence: float) -> float:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    return float(_sps.norm.ppf(0.5 + confidence / 2.0))


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> Interval:
    """Wilson score interval for ``k`` successes in ``n`` trials, as fractions in [0, 1].

    Chosen over the normal (Wald) interval because it stays inside [0, 1] and keeps its
    coverage near 0% and 100%, where grasp success rates often sit. With ``n == 0`` nothing
    is known and the interval is the whole range ``(0.0, 1.0)``.
    """
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (0.0, 1.0)
    z = _z(confidence)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # at k = 0 and k = n the bound is exactly 0 or 1; set it so rounding cannot show 99.99
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def bootstrap_rate_interval(
    successes: Sequence[int] | np.ndarray,
    trials: Sequence[int] | np.ndarray,
    *,
    confidence: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
) -> Interval:
    """Percentile interval of the pooled success rate under a cluster bootstrap over objects.

    ``successes[i]`` / ``trials[i]`` are the counts of object ``i``. Objects (not trials) are
    resampled with replacement, because trials on one object are correlated: the interval
    answers "how much would the rate move on another draw of objects like these". Seeded,
    so the same counts always give the same interval. No objects gives ``(0.0, 1.0)``.
    """
    k = np.asarray(successes, dtype=np.int64)
    n = np.asarray(trials, dtype=np.int64)
    if k.shape != n.shape or k.ndim != 1:
        raise ValueError("successes and trials must be 1-D arrays of the same length")
    if np.any(k < 0) or np.any(k > n):
        raise ValueError("need 0 <= successes <= trials for every object")
    if len(k) == 0 or n.sum() == 0:
        return (0.0, 1.0)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(k), size=(n_boot, len(k)))
    tot = n[idx].sum(axis=1)
    rates = np.where(tot > 0, k[idx].sum(axis=1) / np.maximum(tot, 1), np.nan)
    rates = rates[~np.isnan(rates)]
    tail = (1.0 - confidence) / 2.0 * 100.0
    lo, hi = np.percentile(rates, [tail, 100.0 - tail])
    return (float(lo), float(hi))


@dataclass(frozen=True)
class DropTest:
    """Result of the one-sided test "current success rate is lower than the reference"."""

    p_value: float
    test: str  # "z" (pooled two-proportion z-test) or "fisher" (Fisher's exact test)


def drop_test(k0: int, n0: int, k1: int, n1: int) -> DropTest:
    """One-sided p-value that the current rate ``k1/n1`` is below the reference ``k0/n0``.

    A pooled two-proportion z-test; when any expected count of the 2x2 table is below 5 the
    normal approximation is poor and Fisher's exact test (``alternative="less"`` on the
    current row) is used instead. An empty side carries no evidence: p = 1.
    """
    for k, n in ((k0, n0), (k1, n1)):
        if n < 0 or k < 0 or k > n:
            raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n0 == 0 or n1 == 0:
        return DropTest(1.0, "none")
    pooled = (k0 + k1) / (n0 + n1)
    expected = [n * pooled for n in (n0, n1)] + [n * (1 - pooled) for n in (n0, n1)]
    if min(expected) < 5:
        table = [[k1, n1 - k1], [k0, n0 - k0]]
        p = _sps.fisher_exact(table, alternative="less").pvalue
        return DropTest(float(p), "fisher")
    se = math.sqrt(pooled * (1 - pooled) * (1 / n0 + 1 / n1))
    z = (k1 / n1 - k0 / n0) / se
    return DropTest(float(_sps.norm.cdf(z)), "z")


def holm_adjust(p_values: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (same order as given; reject where adjusted < alpha).

    Step-down: the i-th smallest p is multiplied by (m - i), then made monotone and capped
    at 1. Controls the family-wise error rate without assuming independence.
    """
    m = len(p_values)
    order = sorted(range(m), key=lambda i: p_values[i])
    adjusted = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p_values[i]))
        adjusted[i] = running
    return adjusted


def _as_matrix(counts: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(successes, trials)`` as int arrays of shape (objects, columns); 1-D is one column."""
    k, n = (np.atleast_2d(np.asarray(a, dtype=np.int64).T).T for a in counts)
    if k.shape != n.shape or k.ndim != 2:
        raise ValueError("successes and trials must be arrays of one (objects, columns) shape")
    if np.any(k < 0) or np.any(k > n):
        raise ValueError("need 0 <= successes <= trials for every object")
    return k, n


def _column_rates(k: np.ndarray, n: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pooled rate of every column per resample ``idx`` (B, objects) -> (B, columns), and
    where the column has trials in that resample."""
    trials = n[idx].sum(axis=1)
    return k[idx].sum(axis=1) / np.maximum(trials, 1), trials > 0


def _mean_over_columns(values: np.ndarray, ok: np.ndarray) -> np.ndarray:
    columns = ok.sum(axis=1)
    return np.where(columns > 0, np.where(ok, values, 0.0).sum(axis=1) / np.maximum(columns, 1), np.nan)


def percentile_interval(stats: np.ndarray, confidence: float) -> Interval:
    """The central ``confidence`` percentile interval of bootstrap statistics (non-finite ones,
    from resamples where the statistic is undefined, left out)."""
    stats = stats[np.isfinite(stats)]
    tail = (1.0 - confidence) / 2.0 * 100.0
    lo, hi = np.percentile(stats, [tail, 100.0 - tail])
    return (float(lo), float(hi))


def bootstrap_mean_rate_interval(
    successes: np.ndarray,
    trials: np.ndarray,
    *,
    confidence: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
) -> tuple[float, Interval]:
    """Mean over columns of each column's pooled success rate, with a cluster-bootstrap interval.

    Arrays of shape (objects, columns), one column per hand (0 trials where a pair is
    missing): the report's Avg with the interval :func:`bootstrap_rate_interval` gives a
    single hand. Objects are resampled, all hands of an object together, since they share
    its difficulty. Seeded. Returns ``(estimate, (lo, hi))``; no trials gives ``(nan, (0, 1))``.
    """
    k, n = _as_matrix((successes, trials))
    if len(k) == 0 or n.sum() == 0:
        return (math.nan, (0.0, 1.0))
    estimate = float(_mean_over_columns(*_column_rates(k, n, np.arange(len(k))[None, :]))[0])
    rng = np.random.default_rng(seed)
    stats = _mean_over_columns(*_column_rates(k, n, rng.integers(0, len(k), size=(n_boot, len(k)))))
    return (estimate, percentile_interval(stats, confidence))


def bootstrap_difference_interval(
    reference: tuple[np.ndarray, np.ndarray],
    variant: tuple[np.ndarray, np.ndarray],
    *,
    confidence: float = 0.95,
    n_boot: int = 2000,
    seed: int = 0,
) -> tuple[float, Interval]:
    """Difference ``variant - reference`` of the mean per-column success rate, with its interval.

    Each side is ``(successes, trials)``, arrays of shape (objects, columns): one column per
    hand, the same objects in the same rows on both sides (0 trials where a pair is missing).
    The statistic is the mean over columns of each column's pooled rate, as in the report's
    Avg. Objects are resampled with replacement *jointly* for both sides, so the interval is
    that of a paired comparison: a variant run on the same objects is not penalised for the
    object-to-object spread that both share. Seeded. Returns ``(estimate, (lo, hi))``.
    """
    ka, na = _as_matrix(reference)
    kb, nb = _as_matrix(variant)
    if ka.shape != kb.shape:
        raise ValueError("successes and trials of both sides must be arrays of one (objects, columns) shape")

    def mean_rate_difference(idx: np.ndarray) -> np.ndarray:
        # idx (B, objects) -> (B,) statistic; a column with no trials in a resample is left out
        (ra, oka), (rb, okb) = _column_rates(ka, na, idx), _column_rates(kb, nb, idx)
        return _mean_over_columns(rb - ra, oka & okb)

    if len(ka) == 0:
        return (math.nan, (-1.0, 1.0))
    estimate = float(mean_rate_difference(np.arange(len(ka))[None, :])[0])
    if not math.isfinite(estimate):
        return (math.nan, (-1.0, 1.0))
    rng = np.random.default_rng(seed)
    stats = mean_rate_difference(rng.integers(0, len(ka), size=(n_boot, len(ka))))
    return (estimate, percentile_interval(stats, confidence))
