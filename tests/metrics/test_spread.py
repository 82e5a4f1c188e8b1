"""DexGraspBench-style diversity: cumulative explained variance of a PCA."""

from __future__ import annotations

import numpy as np
import pytest

from ggn_bench.metrics.spread import cumulative_explained_variance


def test_matches_the_eigenvalues_of_the_covariance():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 6)) @ rng.normal(size=(6, 6))
    eig = np.sort(np.linalg.eigvalsh(np.cov(x.T)))[::-1]
    expected = np.cumsum(eig / eig.sum())[:5]
    assert cumulative_explained_variance(x) == pytest.approx(expected, rel=1e-9)


def test_one_direction_of_spread_is_all_in_the_first_component():
    t = np.linspace(-1, 1, 50)[:, None]
    share = cumulative_explained_variance(t * np.array([[1.0, 2.0, -0.5, 0.0]]))
    assert share == pytest.approx(np.ones(5))


def test_isotropic_spread_needs_every_component_and_scale_does_not_matter():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(20000, 8))
    share = cumulative_explained_variance(x)
    assert share == pytest.approx(np.arange(1, 6) / 8, abs=0.02)
    assert cumulative_explained_variance(1000 * x) == pytest.approx(share, rel=1e-9)


def test_fewer_than_two_grasps_or_no_spread_is_undefined():
    assert np.isnan(cumulative_explained_variance(np.zeros((1, 4)))).all()
    assert np.isnan(cumulative_explained_variance(np.ones((5, 4)))).all()
    assert cumulative_explained_variance(np.array([[0.0, 0.0], [1.0, 1.0]])) == pytest.approx(np.ones(5))
