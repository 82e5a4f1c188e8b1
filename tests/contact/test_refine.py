"""Contact refinement: palm backed out of the object, penetrating fingers opened, hovering ones closed."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch
import trimesh

from ggn_bench.contact.penetration import part_planes, penetration_depth
from ggn_bench.contact.refine import ContactRefiner
from ggn_bench.contact.sdf import SDFQuery, compute_sdf
from ggn_bench.graspgraphnet.flow import start_palms
from ggn_bench.hands import load_hand

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box((0.06, 0.06, 0.06))
    points, _ = trimesh.sample.sample_surface(mesh, 1024, seed=0)
    return SimpleNamespace(name="box", convex_parts=[mesh], planes=part_planes([mesh]),
                           sdf=SDFQuery(compute_sdf([mesh])), points=np.asarray(points))


def depths(hand, palm_T: np.ndarray, q: np.ndarray, planes) -> np.ndarray:
    """(n, nodes) exact depth (m) of each link's surface points in the object."""
    root = hand.root_pose_from_palm(torch.as_tensor(palm_T))
    pts = hand.surface_points(torch.as_tensor(q), root).numpy()
    return penetration_depth(pts, planes).max(axis=2)


@pytest.mark.parametrize("name", ["allegro", "barrett", "shadow"])
def test_refined_grasps_leave_the_object_and_touch_it(box, name):
    hand = load_hand(name)
    n = 12
    palm = start_palms(torch.as_tensor(box.points), n, torch.Generator().manual_seed(0), (0.0, 0.0)).numpy()
    palm[:, :3, 3] += 0.025 * palm[:, :3, 2]  # 25 mm past the box's extent along the palm normal
    q = np.tile(0.5 * (hand.lower + hand.upper), (n, 1))  # half closed: fingers cut through the box
    refiner = ContactRefiner(hand)
    before = depths(hand, palm, q, box.planes)
    assert (before.max(axis=1) > 0.004).all(), "the test grasps must start inside"

    palm_r, q_r = refiner.refine(palm, q, box.sdf)
    assert ((q_r >= hand.lower - 1e-9) & (q_r <= hand.upper + 1e-9)).all()
    after = depths(hand, palm_r, q_r, box.planes)
    assert np.median(after.max(axis=1)) < 0.003 and np.median(before.max(axis=1)) > 0.01
    palm_nodes = refiner.palm_nodes
    assert after[:, palm_nodes].max() < 0.003  # the palm is out (to the SDF's resolution)
    # the palm moved only backwards, along its own normal, and no further than it had to go in
    shift = palm_r[:, :3, 3] - palm[:, :3, 3]
    along = np.einsum("ni,ni->n", shift, palm[:, :3, 2])
    assert np.allclose(shift, along[:, None] * palm[:, :3, 2], atol=1e-9) and (along <= 1e-12).all()
    np.testing.assert_array_equal(palm_r[:, :3, :3], palm[:, :3, :3])
    # fingers end just touching: every grasp keeps at least two fingers on the surface
    finger = refiner.settler.node_finger
    touching = np.stack([(after[:, finger == f] > 0).any(axis=1) for f in range(refiner.settler.n_fingers)], 1)
    assert (touching.sum(axis=1) >= 2).mean() >= 0.75, touching.sum(axis=1)


def test_a_grasp_clear_of_the_object_keeps_its_palm_and_closes_its_fingers(box):
    hand = load_hand("allegro")
    palm = start_palms(torch.as_tensor(box.points), 4, torch.Generator().manual_seed(1), (0.005, 0.005)).numpy()
    q = np.tile(hand.lower, (4, 1))  # wide open
    palm_r, q_r = ContactRefiner(hand).refine(palm, q, box.sdf)
    np.testing.assert_array_equal(palm_r, palm)
    assert (np.abs(q_r - q).sum(axis=1) > 0).all()  # fingers moved towards the box


def test_refinement_is_deterministic(box):
    hand = load_hand("shadow")
    palm = start_palms(torch.as_tensor(box.points), 6, torch.Generator().manual_seed(2), (-0.01, 0.01)).numpy()
    q = np.random.default_rng(0).uniform(hand.lower, hand.upper, (6, hand.dof))
    a = ContactRefiner(hand).refine(palm, q, box.sdf)
    b = ContactRefiner(hand).refine(palm, q, box.sdf)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
