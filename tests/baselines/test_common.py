"""baselines.common: FPS/kNN, multilateration, Kabsch, the robot cloud and the position IK,
each checked against an independent reference (numpy FPS, scipy rotations, the hand's FK,
autograd) on seeded random data."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from baselines.common import (
    IKConfig,
    PositionIK,
    RobotCloud,
    fps,
    kabsch,
    knn,
    multilaterate,
    per_link_kabsch,
)
from ggn_bench.geometry import farthest_point_indices
from ggn_bench.hands.registry import load_hand

F64 = torch.float64
CLOUD_HANDS = ["allegro", "shadow", "barrett", "leap", "allegro_wo_f2"]


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _random_root(n: int, seed: int, trans: float = 0.1) -> torch.Tensor:
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    T[:, :3, 3] = np.random.default_rng(seed).normal(0.0, trans, (n, 3))
    return torch.as_tensor(T)


def _perturbed_root(root: torch.Tensor, seed: int, max_angle: float, trans: float) -> torch.Tensor:
    """``root`` turned by up to ``max_angle`` about random axes and shifted by N(0, trans)."""
    g = np.random.default_rng(seed)
    n = len(root)
    axis = g.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    turn = Rotation.from_rotvec(axis * g.uniform(0, max_angle, (n, 1))).as_matrix()
    out = root.clone()
    out[:, :3, :3] = torch.as_tensor(turn) @ root[:, :3, :3]
    out[:, :3, 3] += torch.as_tensor(g.normal(0.0, trans, (n, 3)))
    return out


@pytest.fixture(scope="module")
def clouds() -> dict[str, RobotCloud]:
    return {name: RobotCloud.from_hand(load_hand(name)) for name in CLOUD_HANDS}


# ---- point-cloud utilities ---------------------------------------------------------------
def test_fps_is_deterministic_distinct_and_matches_the_numpy_reference():
    x = torch.rand(3, 400, 3, generator=_gen(0), dtype=F64)
    idx = fps(x, 64, start=7)
    assert idx.shape == (3, 64)
    assert torch.equal(idx, fps(x, 64, start=7))
    for b in range(3):
        assert idx[b, 0] == 7
        assert len(set(idx[b].tolist())) == 64
        assert idx[b].tolist() == farthest_point_indices(x[b].numpy(), 64, 7).tolist()
    assert torch.equal(fps(x[1], 64, start=7), idx[1])  # unbatched (N, 3)
    assert fps(x[0], 1).tolist() == [0]


def test_fps_spreads_points_out():
    """Each FPS pick is the farthest from those before it: the cover radius only shrinks and
    beats a random subset's."""
    x = torch.rand(1, 1000, 3, generator=_gen(1), dtype=F64)
    idx = fps(x, 50)[0]
    cover = torch.cdist(x[0], x[0, idx]).min(1).values.max()
    rand = torch.randperm(1000, generator=_gen(2))[:50]
    assert cover < torch.cdist(x[0], x[0, rand]).min(1).values.max()


def test_knn_includes_self_first_at_distance_zero():
    x = torch.rand(2, 64, 3, generator=_gen(3), dtype=F64)
    x[:, 10] = x[:, 11]  # a duplicate point: self must still come first
    idx = knn(x, 8)
    assert idx.shape == (2, 64, 8)
    assert torch.equal(idx[..., 0], torch.arange(64).expand(2, 64))
    d = (x[:, :, None] - x[:, None]).norm(dim=-1)  # exact pairwise distances
    got = torch.gather(d, 2, idx)
    assert torch.all(got[..., 0] == 0)
    # the same neighbour distances as a full sort
    assert torch.allclose(got, d.sort(-1).values[..., :8], atol=1e-7)
    no_self = knn(x, 8, include_self=False)
    assert not torch.any(no_self == torch.arange(64)[None, :, None])
    assert torch.allclose(torch.gather(d, 2, no_self), d.sort(-1).values[..., 1:9], atol=1e-7)


# ---- multilateration -----------------------------------------------------------------------
def test_multilateration_recovers_points_exactly():
    g = _gen(4)
    anchors = torch.rand(3, 16, 3, generator=g, dtype=F64) * 0.2 - 0.1
    points = torch.rand(3, 100, 3, generator=g, dtype=F64) * 0.4 - 0.2
    est = multilaterate(anchors, torch.cdist(points, anchors))
    assert est.shape == points.shape
    assert (est - points).abs().max() < 1e-9
    # four non-coplanar anchors are enough
    tetra = torch.tensor([[0.0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], dtype=F64)[None]
    est4 = multilaterate(tetra, torch.cdist(points[:1], tetra))
    assert (est4 - points[:1]).abs().max() < 1e-9
    # wrong ranges give wrong points: the answer comes from the ranges
    assert (multilaterate(anchors, torch.cdist(points, anchors) + 0.01) - points).abs().max() > 1e-3


# ---- Kabsch --------------------------------------------------------------------------------
def test_kabsch_recovers_a_rigid_transform_with_weights():
    R_true = torch.as_tensor(Rotation.random(4, random_state=5).as_matrix())
    t_true = torch.randn(4, 3, generator=_gen(5), dtype=F64)
    src = torch.randn(4, 30, 3, generator=_gen(6), dtype=F64)
    dst = src @ R_true.mT + t_true[:, None]
    R, t = kabsch(src, dst)
    assert torch.allclose(R, R_true, atol=1e-10) and torch.allclose(t, t_true, atol=1e-10)
    # zero-weight outliers do not move the fit
    w = torch.ones(4, 30, dtype=F64)
    w[:, :5] = 0
    dst_bad = dst.clone()
    dst_bad[:, :5] += 1.0
    Rw, tw = kabsch(src, dst_bad, w)
    assert torch.allclose(Rw, R_true, atol=1e-10) and torch.allclose(tw, t_true, atol=1e-10)


def test_kabsch_never_returns_a_reflection():
    src = torch.randn(3, 40, 3, generator=_gen(7), dtype=F64)
    mirror = torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=F64))
    R0 = torch.as_tensor(Rotation.random(3, random_state=8).as_matrix())
    dst = src @ (R0 @ mirror).mT  # an improper map: the unfixed SVD answer has det -1
    sc, dc = src - src.mean(1, keepdim=True), dst - dst.mean(1, keepdim=True)
    U, _, Vh = torch.linalg.svd(sc.mT @ dc)
    assert torch.all(torch.linalg.det(Vh.mT @ U.mT) < 0)
    R, _ = kabsch(src, dst)
    assert torch.allclose(torch.linalg.det(R), torch.ones(3, dtype=F64))
    assert torch.allclose(R @ R.mT, torch.eye(3, dtype=F64).expand(3, 3, 3), atol=1e-12)
    for b in range(3):  # the best proper rotation, as scipy finds it
        ref, _ = Rotation.align_vectors(dc[b].numpy(), sc[b].numpy())
        assert np.allclose(R[b].numpy(), ref.as_matrix(), atol=1e-8)
    # planar points: a rank-2 covariance, fixed rotation recovered exactly with det +1
    flat = src.clone()
    flat[..., 2] = 0
    R_flat, _ = kabsch(flat, flat @ R0.mT)
    assert torch.allclose(R_flat, R0, atol=1e-10)


@pytest.mark.parametrize("name", ["allegro", "shadow"])
def test_per_link_kabsch_recovers_fk_link_frames(clouds, name):
    cloud = clouds[name]
    hand = cloud.hand
    q = torch.as_tensor(hand.random_q(6, seed=9))
    root = _random_root(6, seed=10)
    pts = cloud.posed(q, root)
    poses = per_link_kabsch(cloud.local_points, pts, cloud.link_index, len(hand.link_names))
    assert poses.transforms.shape == (6, len(hand.link_names), 4, 4)
    counts = torch.bincount(cloud.link_index, minlength=len(hand.link_names))
    assert torch.equal(poses.valid, counts >= 3)
    assert poses.valid.sum() >= 0.7 * len(cloud.link_names)
    fk = hand.forward_kinematics(q, root)
    v = poses.valid
    assert torch.allclose(poses.transforms[:, v], fk[:, v], atol=1e-9)
    assert torch.equal(poses.transforms[:, ~v], torch.eye(4, dtype=F64).expand(6, int((~v).sum()), 4, 4))


# ---- robot cloud ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", CLOUD_HANDS)
def test_robot_cloud(clouds, name):
    cloud = clouds[name]
    hand = cloud.hand
    meshes = hand.collision_meshes
    assert cloud.n_points == 512 and cloud.local_points.shape == (512, 3)
    used = set(cloud.link_index.tolist())
    assert used <= set(range(len(hand.link_names)))
    assert all(hand.link_names[i] in meshes for i in used)  # geometry-free links carry none
    assert len(used) >= 0.8 * len(meshes)  # FPS over the union reaches most links
    # grouped by link, in link order
    assert torch.all(cloud.link_index[1:] >= cloud.link_index[:-1])
    # each point lies on its link's mesh, in the link frame
    for link, p in cloud.links_pc().items():
        _, dist, _ = meshes[link].nearest.on_surface(p.numpy())
        assert dist.max() < 1e-6, link
    # posed == each link's points moved by that link's FK frame
    q = torch.as_tensor(hand.random_q(3, seed=11))
    root = _random_root(3, seed=12)
    posed = cloud.posed(q, root)
    assert posed.shape == (3, 512, 3)
    fk = hand.forward_kinematics(q, root)
    for link, p in cloud.links_pc().items():
        i = hand.link_names.index(link)
        homog = torch.cat([p, torch.ones(len(p), 1, dtype=F64)], 1)
        expected = (homog @ fk[:, i].mT)[..., :3]
        assert torch.allclose(posed[:, cloud.link_index == i], expected, atol=1e-12)
    assert cloud.posed(q.float(), root.float()).dtype == torch.float32


def test_robot_cloud_is_deterministic_and_seeded(clouds):
    hand = clouds["allegro"].hand
    again = RobotCloud.from_hand(hand)
    assert torch.equal(again.local_points, clouds["allegro"].local_points)
    assert torch.equal(again.link_index, clouds["allegro"].link_index)
    other = RobotCloud.from_hand(hand, seed=1)
    assert not torch.equal(other.local_points, again.local_points)
    small = RobotCloud.from_hand(hand, n_points=128, points_per_link=64, exclude_links=["base_link"])
    assert small.n_points == 128 and "base_link" not in small.link_names


def test_robot_cloud_fps_ran_at_the_canonical_pose(clouds):
    """At q = 0.75 lower + 0.25 upper, identity root, the selected points are spread: the
    smallest gap between two of them beats that of the same number of raw samples."""
    cloud = clouds["allegro"]
    hand = cloud.hand
    q = torch.as_tensor(0.75 * hand.lower + 0.25 * hand.upper)[None]
    assert torch.allclose(cloud.canonical_q, q[0])
    pts = cloud.posed(q)[0]
    d = torch.cdist(pts, pts) + torch.eye(512, dtype=F64)
    assert d.min() > 2e-3


# ---- IK ------------------------------------------------------------------------------------
def test_ik_jacobian_matches_autograd():
    hand = load_hand("shadow")  # mimic-free, 22 joints; barrett below carries mimic joints
    for h in (hand, load_hand("barrett")):
        ik = PositionIK(h, list(range(len(h.link_names))))
        q = torch.as_tensor(h.random_q(1, seed=13))
        root = _random_root(1, seed=14)
        _, J = ik.jacobian(q, root)

        def positions(x, h=h, ik=ik, q=q, root=root):
            v, w, dq = x[:3], x[3:6], x[6:]
            z = torch.zeros((), dtype=F64)
            skew = torch.stack([z, -w[2], w[1], w[2], z, -w[0], -w[1], w[0], z]).reshape(3, 3)
            T = torch.cat([torch.cat([torch.linalg.matrix_exp(skew) @ root[0, :3, :3],
                                      (root[0, :3, 3] + v)[:, None]], 1), root[0, 3:]], 0)
            return ik.positions(q + dq, T[None])[0]

        ref = torch.autograd.functional.jacobian(positions, torch.zeros(6 + h.dof, dtype=F64))
        assert torch.allclose(J[0], ref, atol=1e-10), h.name


@pytest.mark.parametrize(("name", "min_share"), [("shadow", 0.9), ("allegro", 0.9), ("barrett", 0.85)])
def test_ik_reaches_reachable_targets(name, min_share):
    """Targets: every link origin of a random in-limit q and random root. Start: another random
    in-limit q and the root turned by up to 30 deg and shifted ~5 cm. Measured share under
    2 mm (this seed, batch 25): shadow 1.00, allegro 1.00, barrett 0.96."""
    hand = load_hand(name)
    ik = PositionIK(hand, hand.link_names)
    B = 25
    q_true = torch.as_tensor(hand.random_q(B, seed=15))
    root_true = _random_root(B, seed=16)
    targets = ik.positions(q_true, root_true)
    q0 = torch.as_tensor(hand.random_q(B, seed=17))
    root0 = _perturbed_root(root_true, seed=18, max_angle=np.pi / 6, trans=0.05)
    start_err = (ik.positions(q0, root0) - targets).norm(dim=-1).amax(-1)
    assert torch.all(start_err > 0.01)  # a genuinely different start
    res = ik.solve(targets, q0, root0)
    share = (res.max_error < 2e-3).double().mean().item()
    assert share >= min_share, share
    lo, hi = torch.as_tensor(hand.lower), torch.as_tensor(hand.upper)
    assert torch.all(res.q >= lo) and torch.all(res.q <= hi)
    assert torch.allclose(res.root_T[:, :3, :3] @ res.root_T[:, :3, :3].mT,
                          torch.eye(3, dtype=F64).expand(B, 3, 3), atol=1e-9)
    # the reported residual is the error of the returned state
    err = (ik.positions(res.q, res.root_T) - targets).norm(dim=-1)
    assert torch.allclose(res.residual, err.mean(-1)) and torch.allclose(res.max_error, err.amax(-1))
    assert 1 <= res.iterations <= 64


def test_ik_keeps_joints_within_limits_for_unreachable_targets():
    """Targets made with joints beyond their limits: the solution stays inside, at the bound."""
    hand = load_hand("allegro")
    ik = PositionIK(hand, hand.link_names)
    lo, hi = torch.as_tensor(hand.lower), torch.as_tensor(hand.upper)
    q_out = (hi + 0.4).expand(4, -1)
    root = _random_root(4, seed=19)
    res = ik.solve(ik.positions(q_out, root), torch.as_tensor(hand.random_q(4, seed=20)), root,
                   IKConfig(stop_step_norm=None, max_iters=30))
    assert torch.all(res.q >= lo) and torch.all(res.q <= hi)
    assert torch.mean((res.q > hi - 1e-3).double()) > 0.5  # pushed against the upper bounds


def test_ik_tolerance_stops_early_and_float32_works():
    hand = load_hand("allegro")
    ik = PositionIK(hand, hand.link_names)
    q_true = torch.as_tensor(hand.random_q(8, seed=21))
    root = _random_root(8, seed=22)
    targets = ik.positions(q_true, root)
    q0 = torch.as_tensor(hand.random_q(8, seed=23))
    root0 = _perturbed_root(root, seed=24, max_angle=np.pi / 6, trans=0.05)
    cfg = IKConfig(stop_step_norm=None, tol=1e-4)
    res = ik.solve(targets.float(), q0.float(), root0.float(), cfg)
    assert res.q.dtype == res.root_T.dtype == torch.float32
    assert torch.all(res.max_error < 1e-4)
    assert res.iterations < 64  # without the tolerance it runs all 64
    assert ik.solve(targets, q0, root0, IKConfig(stop_step_norm=None)).iterations == 64


def test_ik_with_fewer_targets_than_dof():
    """Fingertips and the base only (15 coordinates, 22 unknowns): an exact fit exists."""
    hand = load_hand("allegro")
    ik = PositionIK(hand, ["link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip", "base_link"])
    q_true = torch.as_tensor(hand.random_q(8, seed=25))
    root = _random_root(8, seed=26)
    targets = ik.positions(q_true, root)
    res = ik.solve(targets, torch.as_tensor(hand.random_q(8, seed=27)),
                   _perturbed_root(root, seed=28, max_angle=np.pi / 6, trans=0.05))
    assert (res.max_error < 2e-3).double().mean() >= 0.75


@pytest.mark.parametrize("solver", ["newton", "lm"])
def test_both_ik_solvers_refuse_inputs_of_the_wrong_shape_naming_them(solver):
    from baselines.common import LMPositionIK

    hand = load_hand("allegro")
    links = ["link_3.0_tip", "link_7.0_tip"]
    ik = PositionIK(hand, links) if solver == "newton" else LMPositionIK(hand, links)
    q0, root0 = torch.zeros(4, hand.dof, dtype=torch.float64), torch.eye(4, dtype=torch.float64).repeat(4, 1, 1)
    with pytest.raises(ValueError, match="targets has 3 frames, the solver was built for 2"):
        ik.solve(torch.zeros(4, 3, 3, dtype=torch.float64), q0, root0)
    with pytest.raises(ValueError, match=rf"q0 must be \(B, {hand.dof}\) .* for B = 4, got \(4, 3\)"):
        ik.solve(torch.zeros(4, 2, 3, dtype=torch.float64), q0[:, :3], root0)
    with pytest.raises(ValueError, match=r"got .*, \(3, 4, 4\)"):
        ik.solve(torch.zeros(4, 2, 3, dtype=torch.float64), q0, root0[:3])
    res = ik.solve(torch.zeros(4, 2, 3, dtype=torch.float64), q0, root0)  # the right shapes run
    assert res.q.shape == (4, hand.dof)
