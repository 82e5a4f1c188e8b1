"""The perturbation test: far and open hands fail, a closed grasp holds, penetration is
measured, results repeat exactly, and the squeeze follows the published rule."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import trimesh

from ggn_bench.contact.penetration import part_planes, penetration_depth
from ggn_bench.contact.squeeze import squeeze_targets
from ggn_bench.generators.heuristic import close_until_contact
from ggn_bench.hands import load_hand
from ggn_bench.sim.protocol import Protocol
from ggn_bench.sim.sapien_eval import GraspEvaluator


@pytest.fixture(scope="module")
def cylinder():
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=32)
    pts, _ = trimesh.sample.sample_surface(mesh, 1024, seed=0)
    return SimpleNamespace(name="cylinder", mesh=mesh, convex_parts=[mesh], points=np.asarray(pts))


def side_palm(distance: float) -> np.ndarray:
    """Palm frame facing the cylinder from +x (normal -x), fingers along +y around the axis."""
    T = np.eye(4)
    x_axis, z_axis = np.array([0.0, 1.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    T[:3, :3] = np.stack([x_axis, np.cross(z_axis, x_axis), z_axis], axis=1)
    T[:3, 3] = [distance, 0.0, 0.0]
    return T


def run_one(hand, obj, q, palm_T, protocol=None):
    root = hand.root_pose_from_palm(torch.as_tensor(palm_T[None]))[0].numpy()
    return GraspEvaluator(hand, obj, protocol).run(np.asarray(q)[None], root[None])[0]


def test_protocol_defaults_are_the_published_ones():
    p = Protocol()
    assert (p.dt, p.substeps, p.gravity, p.friction, p.density) == (0.01, 2, 0.0, 3.0, 500.0)
    assert (p.stiffness, p.damping, p.squeeze_steps, p.push_steps) == (1000.0, 200.0, 100, 100)
    assert (p.outer_fraction, p.inner_fraction, p.force_per_mass, p.threshold_m) == (0.25, 0.15, 0.5, 0.02)
    assert len(p.push_directions) == 6 and p.hash == Protocol().hash
    assert p.replace(friction=1.0).hash != p.hash


def test_protocol_read_back_from_a_run_keeps_its_hash():
    for p in (Protocol(), Protocol(friction=1.5, push_directions=((1, 0, 0), (0.5, 0.5, 0.0)))):
        back = Protocol.from_dict(json.loads(json.dumps(p.to_dict())))
        assert back.hash == p.hash and back == p


def test_hand_far_away_fails(cylinder):
    hand = load_hand("allegro")
    r = run_one(hand, cylinder, hand.open_q, side_palm(0.2 + 0.03))
    assert not r.success and r.contact_links == 0 and r.final_displacement_m > 0.5


def test_open_hand_at_grasp_pose_fails(cylinder):
    hand = load_hand("allegro")
    r = run_one(hand, cylinder, hand.open_q, side_palm(0.03 + 0.004))
    assert not r.success


def rolled(palm_T: np.ndarray, roll: float) -> np.ndarray:
    """The palm frame turned by ``roll`` about its normal (roll = pi/2 turns side_palm's +y fingers to +z)."""
    c, s = np.cos(roll), np.sin(roll)
    out = palm_T.copy()
    out[:3, :2] = palm_T[:3, :2] @ np.array([[c, s], [-s, c]])
    return out


# (hand, object, its radius, palm gap, roll about the palm normal): grasps that hold with a
# wide margin, chosen because they held with the palm moved by 1 um in each of 12 random
# directions (largest displacement: Allegro 0.03 mm, Barrett 6.0 mm; no Barrett grasp of a
# cylinder did). PhysX's last bits differ between machines, and a borderline grasp's outcome
# differs with them (docs/reproducibility.md).
CLEAR_GRASPS = [("allegro", "cylinder", 0.03, 0.002, np.pi / 2), ("barrett", "sphere", 0.03, 0.003, np.pi / 2)]


@pytest.mark.parametrize("name,shape,radius,gap,roll", CLEAR_GRASPS)
def test_closed_grasp_succeeds_with_a_margin(name, shape, radius, gap, roll):
    mesh = (trimesh.creation.cylinder(radius=radius, height=0.12, sections=32) if shape == "cylinder"
            else trimesh.creation.icosphere(subdivisions=3, radius=radius))
    obj = SimpleNamespace(name=shape, mesh=mesh, convex_parts=[mesh])
    hand = load_hand(name)
    palm = rolled(side_palm(radius + gap), roll)
    q = close_until_contact(hand, part_planes(obj.convex_parts), palm[None])[0]
    palms = np.repeat(palm[None], 5, axis=0)
    palms[1:, :3, 3] += 1e-6 * np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [-0.6, 0.0, 0.8]])
    roots = hand.root_pose_from_palm(torch.as_tensor(palms)).numpy()
    results = GraspEvaluator(hand, obj).run(np.repeat(q[None], 5, axis=0), roots)
    moved_mm = [round(r.final_displacement_m * 1000, 2) for r in results]
    assert all(r.success for r in results) and max(moved_mm) < 10.0, moved_mm  # half the 20 mm threshold
    assert results[0].contact_links >= 3 and results[0].penetration_mm < 5


def test_penetrating_grasp_is_measured(cylinder):
    hand = load_hand("allegro")
    palm = side_palm(0.03 - 0.02)  # palm 2 cm inside the object
    ev = GraspEvaluator(hand, cylinder)
    root = hand.root_pose_from_palm(torch.as_tensor(palm[None])).numpy()
    pen = ev.penetration_mm(hand.open_q[None], root)[0]
    assert 15.0 < pen < 30.0


def test_penetration_depth_of_points():
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    planes = part_planes([box])
    d = penetration_depth(np.array([[0, 0, 0], [0.04, 0, 0], [0.2, 0, 0]]), planes)
    np.testing.assert_allclose(d, [0.05, 0.01, 0.0], atol=1e-12)


def test_results_identical_across_runs(cylinder):
    hand = load_hand("allegro")
    palm = side_palm(0.03 + 0.004)
    q = close_until_contact(hand, part_planes(cylinder.convex_parts), palm[None])[0]
    a = run_one(hand, cylinder, q, palm)
    b = run_one(hand, cylinder, q, palm)
    assert a.final_displacement_m == b.final_displacement_m
    assert a.squeeze_displacement_m == b.squeeze_displacement_m


@pytest.mark.parametrize("name", ["allegro", "barrett"])  # barrett: mimic joints
def test_a_trial_does_not_depend_on_the_trials_before_it(cylinder, name):
    """The evaluator reuses its parsed hand across scenes: each grasp's outcome must be the
    same whether it runs first, after other grasps, or in an evaluator of its own."""
    hand = load_hand(name)
    palms = np.stack([side_palm(0.03 + 0.004), side_palm(0.03 + 0.012), side_palm(0.03 + 0.002)])
    qs = close_until_contact(hand, part_planes(cylinder.convex_parts), palms)
    qs[1] = hand.open_q
    roots = hand.root_pose_from_palm(torch.as_tensor(palms)).numpy()
    together = GraspEvaluator(hand, cylinder).run(qs, roots)
    reverse = GraspEvaluator(hand, cylinder).run(qs[::-1].copy(), roots[::-1].copy())[::-1]
    alone = [GraspEvaluator(hand, cylinder).run(qs[i:i + 1], roots[i:i + 1])[0] for i in range(3)]
    key = [(r.success, r.final_displacement_m, r.squeeze_displacement_m, r.contact_links) for r in together]
    assert key == [(r.success, r.final_displacement_m, r.squeeze_displacement_m, r.contact_links) for r in reverse]
    assert key == [(r.success, r.final_displacement_m, r.squeeze_displacement_m, r.contact_links) for r in alone]
    assert len({k[1] for k in key}) == 3  # three different trials, not one repeated


def test_squeeze_closes_towards_object():
    """Squeeze targets move every non-abduction joint towards the object and leave abduction alone."""
    hand = load_hand("allegro")
    palm = side_palm(0.03)
    root = hand.root_pose_from_palm(torch.as_tensor(palm[None])).numpy()
    q = hand.open_q[None]
    outer, inner, up = squeeze_targets(hand, q, root, 0.25, 0.15)
    abd = [hand.actuated_joint_names.index(j) for j in hand.spec.abduction_joints]
    np.testing.assert_array_equal(outer[0, abd], q[0, abd])
    np.testing.assert_array_equal(inner[0, abd], q[0, abd])
    tips = lambda qq: hand.fingertips(torch.as_tensor(qq), torch.as_tensor(root))[0].norm(dim=-1)  # noqa: E731
    # flexing fingers bring fingertips closer to the object origin than opening them
    assert (tips(inner)[:3] < tips(outer)[:3]).all()


def test_penetration_depth_matches_the_direct_half_space_test_in_chunks(monkeypatch):
    """Bounding-box culling and chunking change memory, never the depths."""
    import ggn_bench.contact.penetration as pen

    parts = [trimesh.creation.box((0.1, 0.06, 0.04)),
             trimesh.creation.icosphere(subdivisions=2, radius=0.03).apply_translation((0.05, 0.0, 0.0))]
    planes = part_planes(parts)
    pts = np.random.default_rng(0).uniform(-0.09, 0.09, size=(5000, 3))
    direct = np.zeros(len(pts))
    for p in planes:
        direct = np.maximum(direct, (p.offsets[None] - pts @ p.normals.T).min(axis=1).clip(min=0.0))
    monkeypatch.setattr(pen, "CHUNK_POINTS", 97)
    got = penetration_depth(pts.reshape(50, 100, 3), planes)
    assert got.shape == (50, 100)
    np.testing.assert_array_equal(got.reshape(-1), direct)
    assert (direct > 0).sum() > 200  # the test points do reach inside both parts


def test_giving_up_on_a_lost_object_changes_no_success(monkeypatch):
    """``give_up_beyond_m`` (synthesis only) ends failing trials early; a held grasp is simulated
    in full, so its result is the same to the bit. Steps are counted, not timed."""
    from ggn_bench.sim.sapien_eval import new_scene

    name, shape, radius, gap, roll = CLEAR_GRASPS[0]
    mesh = trimesh.creation.cylinder(radius=radius, height=0.12, sections=32)
    obj = SimpleNamespace(name=shape, mesh=mesh, convex_parts=[mesh])
    hand = load_hand(name)
    held = rolled(side_palm(radius + gap), roll)
    q_held = close_until_contact(hand, part_planes(obj.convex_parts), held[None])[0]
    palms = np.stack([held, side_palm(0.2 + radius)])  # the second touches nothing: the pushes carry it off
    qs = np.stack([q_held, hand.open_q])
    roots = hand.root_pose_from_palm(torch.as_tensor(palms)).numpy()
    ev = GraspEvaluator(hand, obj, Protocol(early_exit=False))  # synthesis' heuristic alone
    p = ev.protocol
    squeeze_steps, all_steps = p.squeeze_steps * p.substeps, (p.squeeze_steps + 6 * p.push_steps) * p.substeps

    scene_type = type(new_scene(p))
    step, counted = scene_type.step, []

    def counting_step(self):
        counted[-1] += 1
        return step(self)

    monkeypatch.setattr(scene_type, "step", counting_step)

    def trial(i: int, give_up: float | None):
        counted.append(0)
        return ev.run(qs[i:i + 1], roots[i:i + 1], give_up_beyond_m=give_up)[0], counted[-1]

    (full_held, n_full_held), (early_held, n_early_held) = trial(0, None), trial(0, 0.10)
    assert full_held.success and early_held.success and n_full_held == n_early_held == all_steps
    assert early_held.final_displacement_m == full_held.final_displacement_m
    (full_lost, n_full_lost), (early_lost, n_early_lost) = trial(1, None), trial(1, 0.10)
    assert not full_lost.success and not early_lost.success and n_full_lost == all_steps
    assert full_lost.contact_links == 0 and full_lost.final_displacement_m > 0.10
    assert n_early_lost == squeeze_steps  # nothing held it after the squeeze: no push simulated
    # the squeeze itself moves the held object by more than 0.1 mm: that trial ends in the squeeze
    squeezed, n_squeezed = trial(0, 1e-4)
    assert 1e-4 < full_held.squeeze_displacement_m
    assert not squeezed.success and squeezed.final_displacement_m > 1e-4 and n_squeezed < squeeze_steps
