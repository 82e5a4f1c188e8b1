"""ROC curves and AUCs of a metric against success: Mann-Whitney, orientation, missing scores,
and the cluster bootstrap over objects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from ggn_bench.metrics.roc import auc_interval, roc_curve


def sample(n: int = 400, seed: int = 0):
    rng = np.random.default_rng(seed)
    success = rng.random(n) < 0.45
    score = success + rng.normal(0, 1.0, n)
    objects = rng.integers(0, 25, n)
    return score, success, objects


def test_auc_is_the_mann_whitney_statistic_and_the_curve_area():
    score, success, objects = sample()
    u = mannwhitneyu(score[success], score[~success]).statistic / (success.sum() * (~success).sum())
    curve = roc_curve(score, success)
    assert curve.auc == pytest.approx(u, rel=1e-12)
    assert auc_interval(score, success, objects, n_boot=50).auc == pytest.approx(u, rel=1e-12)
    assert curve.fpr[0] == curve.tpr[0] == 0.0 and curve.fpr[-1] == curve.tpr[-1] == 1.0
    assert np.all(np.diff(curve.fpr) >= 0) and np.all(np.diff(curve.tpr) >= 0)


def test_ties_count_half_and_orientation_flips_the_auc():
    success = np.array([True, False, True, False])
    assert roc_curve(np.array([1.0, 1.0, 1.0, 1.0]), success).auc == 0.5
    score = np.array([3.0, 1.0, 2.0, 0.0])
    assert roc_curve(score, success).auc == 1.0
    assert roc_curve(score, success, higher_is_better=False).auc == 0.0


def test_a_missing_score_ranks_worst_in_either_orientation():
    success = np.array([True, True, False, False])
    score = np.array([0.1, 0.2, np.nan, np.nan])
    assert roc_curve(score, success, higher_is_better=True).auc == 1.0
    assert roc_curve(score, success, higher_is_better=False).auc == 1.0


def test_bootstrap_interval_is_seeded_and_holds_the_estimate():
    score, success, objects = sample()
    a = auc_interval(score, success, objects, n_boot=400, seed=1)
    b = auc_interval(score, success, objects, n_boot=400, seed=1)
    assert a == b
    assert a.low < a.auc < a.high and 0.6 < a.auc < 0.85
    assert (a.positives, a.negatives) == (int(success.sum()), int((~success).sum()))


def test_bootstrap_resamples_objects_not_trials():
    """Trials of one object that all succeed or all fail carry one object's worth of evidence:
    the interval over objects is much wider than over independent trials."""
    rng = np.random.default_rng(2)
    objects = np.repeat(np.arange(8), 50)
    success = np.repeat(rng.random(8) < 0.5, 50)
    score = np.repeat(rng.normal(size=8), 50) + 0.01 * rng.normal(size=400)
    clustered = auc_interval(score, success, objects, n_boot=500)
    independent = auc_interval(score, success, np.arange(400), n_boot=500)
    assert (clustered.high - clustered.low) > 2 * (independent.high - independent.low)


def test_one_class_only_gives_no_auc():
    est = auc_interval(np.arange(5.0), np.ones(5, dtype=bool), np.zeros(5), n_boot=10)
    assert math.isnan(est.auc) and est.negatives == 0
    assert math.isnan(roc_curve(np.arange(5.0), np.zeros(5, dtype=bool)).auc)
