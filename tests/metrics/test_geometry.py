"""Contacts, contact distance and self-penetration of posed hands, on objects with known shapes."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import trimesh

from ggn_bench.contact.sdf import SDFQuery, compute_sdf
from ggn_bench.hands import load_hand
from ggn_bench.metrics.contacts import SurfaceReading, contact_count, contact_distance, contact_sets
from ggn_bench.metrics.evaluate import GraspMetricsEvaluator, root_poses_from_palm
from ggn_bench.metrics.self_penetration import self_penetration
from ggn_bench.metrics.surface import HandSurface, ObjectField

RADIUS = 0.03


@pytest.fixture(scope="module")
def sphere_field() -> ObjectField:
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=RADIUS)
    return ObjectField(SDFQuery(compute_sdf([sphere], resolution=32)), np.zeros(3), RADIUS)


def sphere_reading(points: np.ndarray) -> SurfaceReading:
    """Exact distances and normals of points (B, K, P, 3) to a sphere of RADIUS at the origin."""
    r = np.linalg.norm(points, axis=-1)
    return SurfaceReading(points, r - RADIUS, points / r[..., None])


def test_contacts_and_distances_follow_the_thresholds():
    """Three one-point 'links' at 1, 4 and 20 mm from the sphere: one contact at 2 mm, two
    force-closure contacts at 5 mm, each projected onto the surface with the inward normal."""
    dirs = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    gaps = np.array([0.001, 0.004, 0.020])
    reading = sphere_reading(((RADIUS + gaps)[:, None] * dirs)[None, :, None, :])
    assert contact_count(reading).tolist() == [1]
    (contacts,) = contact_sets(reading)
    assert len(contacts) == 2
    assert np.allclose(contacts.points, RADIUS * dirs[:2]) and np.allclose(contacts.normals, -dirs[:2])
    # fingers 0 and 1 own the 1 mm and 20 mm links: 1 mm, and 20 mm capped at the 10 mm margin
    d = contact_distance(reading, finger=np.array([0, -1, 1]), num_fingers=2)
    assert d[0] == pytest.approx((0.001 + 0.010) / 2)


def test_a_penetrating_finger_has_contact_distance_zero_but_deep_samples_are_no_contact():
    reading = sphere_reading(np.array([[[[0.02, 0, 0], [0.5, 0, 0]]]]))  # 10 mm deep, and far away
    assert contact_count(reading).tolist() == [0]
    assert contact_distance(reading, np.array([0]), 1).tolist() == [0.0]


@pytest.mark.parametrize("name", ["allegro", "barrett", "leap", "shadow"])
def test_the_open_hand_does_not_penetrate_itself_and_skips_only_touching_pairs(name):
    hand = load_hand(name)
    surface = HandSurface.of(hand)
    assert surface.skip_pairs.diagonal().all() and (surface.skip_pairs == surface.skip_pairs.T).all()
    assert surface.skip_pairs.sum(axis=1).max() < len(surface.names) // 2 + 2  # a link skips few others
    frames = hand.forward_kinematics(torch.as_tensor(hand.open_q[None]))[:, surface.link_index].numpy()
    world = surface.points[None] @ frames[..., :3, :3].transpose(0, 1, 3, 2) + frames[:, :, None, :3, 3]
    assert self_penetration(frames, world, surface).tolist() == [0.0]


def test_links_stacked_on_one_another_penetrate_by_about_their_size():
    hand = load_hand("allegro")
    surface = HandSurface.of(hand)
    frames = np.broadcast_to(np.eye(4), (1, len(surface.names), 4, 4)).copy()  # every link at the origin
    world = surface.points[None] @ frames[..., :3, :3].transpose(0, 1, 3, 2) + frames[:, :, None, :3, 3]
    depth = self_penetration(frames, world, surface)[0]
    assert 0.003 < depth < 0.05


@pytest.mark.parametrize("name", ["allegro", "barrett"])
def test_a_palm_touching_a_sphere_is_one_contact_and_no_closure(name, sphere_field):
    """The open hand's palm 1 mm from a sphere: one contact (the palm), pushing through the
    centre, so Q1 = 0, DFC = 1 and the QP residual is that one unit push, 1."""
    hand = load_hand(name)
    ev = GraspMetricsEvaluator(hand, None, 3.0, field=sphere_field)
    palm = np.array([[0, 0, -(RADIUS + 0.001), 1, 0, 0, 0]])  # palm normal (+z) towards the centre
    near, far = ev.evaluate(np.tile(hand.open_q, (2, 1)),
                            root_poses_from_palm(hand, np.vstack([palm, palm + [0, 0, -0.05, 0, 0, 0, 0]])))
    assert near.contact_count == 1 and near.q1 == 0.0
    assert near.dfc == pytest.approx(1.0, abs=1e-3) and near.qp_residual == pytest.approx(1.0, abs=1e-3)
    assert far.contact_count == 0 and far.q1 == 0.0 and math.isnan(far.dfc) and math.isnan(far.qp_residual)
    assert far.contact_distance_mm == 10.0 and near.contact_distance_mm < 10.0
    assert near.metrics_version == far.metrics_version == 1


def test_object_field_reads_the_assets_centre_and_radius():
    box = trimesh.creation.box(extents=(0.06, 0.04, 0.1))
    obj = SimpleNamespace(name="box", convex_parts=[box], asset_hash="metricsbox000001", center_of_mass=np.zeros(3))
    field = ObjectField.of(obj, resolution=24)
    assert field.radius == pytest.approx(math.sqrt(0.03**2 + 0.02**2 + 0.05**2))
    d, n = field.query(np.array([[0.05, 0.0, 0.0], [0.0, 0.0, 0.3]]), within=0.02)
    assert d[0] == pytest.approx(0.02, abs=2e-3) and n[0] == pytest.approx([1.0, 0, 0], abs=0.05)
    assert d[1] == math.inf and not n[1].any()  # beyond the radius + 2 cm ball: not looked up
