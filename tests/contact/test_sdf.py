"""Signed distance grids: exact on a box, cached atomically, recomputed when damaged."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch
import trimesh

from ggn_bench.contact.sdf import SDFQuery, compute_sdf, load_sdf, sdf_cache_path


def _box_object():
    box = trimesh.creation.box(extents=(0.06, 0.04, 0.1))
    return SimpleNamespace(name="box", convex_parts=[box], asset_hash="testbox0123456789")


def test_sdf_of_a_box_matches_the_analytic_distance():
    q = SDFQuery(compute_sdf(_box_object().convex_parts))
    pts = torch.tensor([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.0, 0.07], [0.0, 0.015, 0.0], [0.3, 0.0, 0.0]])
    d, n = q(pts)
    expected = torch.tensor([-0.02, 0.02, 0.02, -0.005, 0.27])
    assert torch.allclose(d, expected, atol=1.5e-3), d
    assert torch.allclose(n[1], torch.tensor([1.0, 0, 0]), atol=0.05)
    assert torch.allclose(n[2], torch.tensor([0, 0, 1.0]), atol=0.05)
    assert torch.allclose(q.depth(pts), torch.relu(-expected).clamp(max=0.02), atol=1.5e-3)


def test_sdf_is_differentiable_in_the_query_points():
    q = SDFQuery(compute_sdf(_box_object().convex_parts))
    p = torch.tensor([[0.045, 0.001, 0.002]], requires_grad=True)
    d, _ = q(p)
    d.sum().backward()
    assert torch.allclose(p.grad[0], torch.tensor([1.0, 0.0, 0.0]), atol=0.1)


def test_sdf_cache_is_reused_and_a_damaged_entry_recomputed():
    obj = _box_object()
    grid = load_sdf(obj, resolution=24)
    path = sdf_cache_path(obj.asset_hash, 24)
    assert path.is_file()
    again = load_sdf(obj, resolution=24)
    assert np.array_equal(grid.values, again.values)
    path.write_bytes(b"damaged")
    assert np.array_equal(load_sdf(obj, resolution=24).values, grid.values)
