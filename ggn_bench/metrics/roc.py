"""How well a per-grasp metric predicts simulated success: ROC curve, AUC and its interval.

The AUC is the probability that a random success scores better than a random failure (ties
count half; Mann-Whitney), with the metric oriented so that "better" is its good direction.
A missing score (DFC of a grasp without contacts) ranks as the worst. DexGraspBench draws the
same curves (``src/task/statistic.py``, docs/metrics.md); its AUC is the trapezoid area of a
curve thinned to 100 thresholds, this one is exact.

The interval is a cluster bootstrap over objects, as every interval of the report: trials on
one object are correlated, so objects are resampled with replacement. Resampled AUCs come from
one (objects x objects) table of pairwise wins, so a bootstrap costs a few matrix products.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ggn_bench.stats import percentile_interval


@dataclass(frozen=True)
class ROCCurve:
    """False- and true-positive rates at every threshold, from (0, 0) to (1, 1)."""

    fpr: np.ndarray
    tpr: np.ndarray
    auc: float


@dataclass(frozen=True)
class AUCEstimate:
    """An AUC with its cluster-bootstrap percentile interval (NaN: one class is missing)."""

    auc: float
    low: float
    high: float
    positives: int
    negatives: int


def oriented(scores: np.ndarray, higher_is_better: bool) -> np.ndarray:
    """Scores where larger is better, a missing one (NaN) the worst of all."""
    s = np.asarray(scores, dtype=float)
    s = s if higher_is_better else -s
    return np.where(np.isnan(s), -np.inf, s)


def roc_curve(scores: np.ndarray, positive: np.ndarray, higher_is_better: bool = True) -> ROCCurve:
    """The exact ROC curve of ``scores`` against the boolean ``positive`` (success)."""
    s, y = oriented(scores, higher_is_better), np.asarray(positive, dtype=bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return ROCCurve(np.array([0.0, 1.0]), np.array([0.0, 1.0]), math.nan)
    order = np.argsort(-s, kind="stable")
    s, y = s[order], y[order]
    last = np.r_[np.flatnonzero(s[1:] != s[:-1]), len(s) - 1]  # the last index of each distinct score
    tp, fp = np.cumsum(y)[last], np.cumsum(~y)[last]
    tpr, fpr = np.r_[0.0, tp / n_pos], np.r_[0.0, fp / n_neg]
    return ROCCurve(fpr, tpr, float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2)))  # the trapezoid area


def pairwise_wins(scores: np.ndarray, positive: np.ndarray, group: np.ndarray, groups: int) -> np.ndarray:
    """(G, G): entry (a, b) sums, over successes of group a and failures of group b, 1 when the
    success scores higher and 1/2 on a tie. The AUC of any multiset of groups follows from it."""
    s, y, g = np.asarray(scores, float), np.asarray(positive, bool), np.asarray(group, int)
    wins = np.zeros((groups, groups))
    for b in range(groups):
        neg = np.sort(s[~y & (g == b)])
        if not len(neg):
            continue
        below = np.searchsorted(neg, s[y], side="left")
        ties = np.searchsorted(neg, s[y], side="right") - below
        wins[:, b] = np.bincount(g[y], weights=below + 0.5 * ties, minlength=groups)
    return wins


def auc_interval(scores: np.ndarray, positive: np.ndarray, group: np.ndarray, *, higher_is_better: bool = True,
                 n_boot: int = 2000, seed: int = 0, confidence: float = 0.95) -> AUCEstimate:
    """The AUC of ``scores`` for ``positive`` with a bootstrap over the clusters ``group``
    (object names or ids, one per trial). Seeded, so a report is the same every time."""
    y = np.asarray(positive, dtype=bool)
    labels, g = np.unique(np.asarray(group), return_inverse=True)
    s = oriented(scores, higher_is_better)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return AUCEstimate(math.nan, math.nan, math.nan, n_pos, n_neg)
    k = len(labels)
    wins = pairwise_wins(s, y, g, k)
    pos, neg = np.bincount(g[y], minlength=k), np.bincount(g[~y], minlength=k)
    estimate = float(wins.sum() / (n_pos * n_neg))
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, k, size=(n_boot, k))
    weight = np.zeros((n_boot, k))
    np.add.at(weight, (np.arange(n_boot)[:, None], draws), 1.0)
    pairs = (weight @ pos) * (weight @ neg)
    with np.errstate(invalid="ignore", divide="ignore"):
        boot = np.einsum("bi,ij,bj->b", weight, wins, weight) / pairs
    finite = boot[np.isfinite(boot)]
    low, high = percentile_interval(finite, confidence) if len(finite) else (math.nan, math.nan)
    return AUCEstimate(estimate, low, high, n_pos, n_neg)
