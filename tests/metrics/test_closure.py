"""Force-closure metrics on hand-made contact sets with known answers.

Q1 is checked against a closed form (a planar antipodal grasp) and against an independent
computation written here: every supporting hyperplane of the wrench points found by brute
force over all d-subsets (no qhull), whose nearest one to the origin is Q1. The QP residual is
checked against a closed form and against SLSQP.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import minimize

from ggn_bench.metrics.closure import closure_metrics, q1_epsilon, qp_residual
from ggn_bench.metrics.wrench import ContactSet, WrenchFrame, cone_edges, primitive_wrenches


def sphere_contacts(directions: np.ndarray, radius: float = 1.0) -> ContactSet:
    """Contacts on a sphere at ``radius * directions``, pushing towards its centre."""
    d = np.asarray(directions, float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    return ContactSet(radius * d, -d)


def equator(n: int) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)


def brute_force_q1(w: np.ndarray) -> float:
    """Q1 without qhull: the distance to the nearest supporting hyperplane of the points ``w``
    (m, d) through d of them, if the origin is strictly inside all of them; else 0."""
    m, d = w.shape
    subsets = np.array(list(itertools.combinations(range(m), d)))
    p = w[subsets]  # (S, d, d)
    _, s, vt = np.linalg.svd(p[:, 1:] - p[:, :1])  # the normal of the plane through the d points
    spans = s[:, -1] > 1e-9 * np.maximum(1.0, s[:, 0])  # the points span a hyperplane
    normal = vt[spans, -1]
    offset = np.einsum("sd,sd->s", normal, p[spans, 0])
    side = w @ normal.T - offset  # (m, S)
    below, above = np.all(side <= 1e-9, axis=0), np.all(side >= -1e-9, axis=0)
    offset = np.where(above & ~below, -offset, offset)  # orient every supporting plane outwards
    support = below | above
    if not support.any() or np.any(offset[support] <= 1e-12):  # the origin on or outside a face
        return 0.0
    return float(offset[support].min())


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0, 3.0])
def test_planar_antipodal_grasp_matches_the_closed_form(mu):
    """A disk pinched at (+-r, 0): primitive wrenches (-+1, +-mu, +-mu) form a tetrahedron with
    the origin at its centroid, whose faces lie at mu / sqrt(mu^2 + 2) (torque over r)."""
    r = 0.04
    contacts = ContactSet(np.array([[r, 0.0], [-r, 0.0]]), np.array([[-1.0, 0.0], [1.0, 0.0]]))
    m = closure_metrics(contacts, WrenchFrame(mu, np.zeros(2), length=r))
    assert m.q1 == pytest.approx(mu / math.sqrt(mu**2 + 2), rel=1e-9)
    assert m.dfc == pytest.approx(0.0, abs=1e-12)
    assert m.qp_residual == 0.0


def test_planar_frictionless_pinch_is_not_force_closure_but_cancels():
    contacts = ContactSet(np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([[-1.0, 0.0], [1.0, 0.0]]))
    m = closure_metrics(contacts, WrenchFrame(0.0, np.zeros(2)))
    assert m.q1 == 0.0 and m.qp_residual == 0.0  # opposite pushes cancel, yet nothing resists a torque


def test_three_finger_grasp_of_a_sphere_is_force_closure():
    contacts = sphere_contacts(equator(3))
    frame = WrenchFrame(0.5, np.zeros(3))
    m = closure_metrics(contacts, frame)
    assert m.q1 > 0.05
    assert m.qp_residual < 1e-9 and m.dfc == pytest.approx(0.0, abs=1e-12)
    assert m.q1 == pytest.approx(brute_force_q1(primitive_wrenches(contacts, frame)), rel=1e-6)


def test_more_friction_gives_a_larger_q1():
    q1 = [closure_metrics(sphere_contacts(equator(3)), WrenchFrame(mu, np.zeros(3))).q1 for mu in (0.2, 0.5, 1.0)]
    assert 0 < q1[0] < q1[1] < q1[2]


@pytest.mark.parametrize("mu", [0.0, 0.5, 3.0])
def test_a_two_contact_pinch_is_never_force_closure_in_3d(mu):
    """Point contacts cannot resist a torque about the line through them: Q1 = 0 at any friction,
    though the antipodal pushes cancel (QP residual 0)."""
    m = closure_metrics(sphere_contacts(np.array([[1.0, 0, 0], [-1.0, 0, 0]])), WrenchFrame(mu, np.zeros(3)))
    assert m.q1 == 0.0 and m.qp_residual == 0.0


def test_a_right_angle_pinch_leaves_a_net_wrench_without_enough_friction():
    """Contacts at +x and +y of a unit sphere: frictionless, the least net force of unit total
    push is |(-1/2, -1/2, 0)| = sqrt(1/2); the DFC energy is |(-1, -1, 0)| = sqrt(2). Cones of
    half-angle above 45 degrees (mu 1.5) overlap and cancel, still without force closure."""
    contacts = sphere_contacts(np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    m0 = closure_metrics(contacts, WrenchFrame(0.0, np.zeros(3)))
    assert m0.q1 == 0.0
    assert m0.qp_residual == pytest.approx(math.sqrt(0.5), rel=1e-9)
    assert m0.dfc == pytest.approx(math.sqrt(2.0), rel=1e-12)
    low = closure_metrics(contacts, WrenchFrame(0.3, np.zeros(3)))
    high = closure_metrics(contacts, WrenchFrame(1.5, np.zeros(3)))
    assert 0.1 < low.qp_residual < m0.qp_residual and low.q1 == 0.0
    assert high.qp_residual == 0.0 and high.q1 == 0.0


def test_frictionless_contacts_through_the_centre_resist_no_torque():
    m = closure_metrics(sphere_contacts(np.vstack([np.eye(3), -np.eye(3)])), WrenchFrame(0.0, np.zeros(3)))
    assert m.q1 == 0.0 and m.qp_residual == 0.0


def test_coplanar_frictionless_contacts_resist_no_out_of_plane_force():
    """A planar grasp in 3-D: four rim contacts of a disk in the xy-plane, no friction."""
    m = closure_metrics(sphere_contacts(equator(4)), WrenchFrame(0.0, np.zeros(3)))
    assert m.q1 == 0.0


def test_q1_matches_brute_force_on_a_random_force_closure_grasp():
    rng = np.random.default_rng(3)
    contacts = sphere_contacts(rng.normal(size=(4, 3)), radius=0.05)
    frame = WrenchFrame(0.4, np.array([0.01, -0.005, 0.0]), length=0.05, edges=4)
    w = primitive_wrenches(contacts, frame)
    expected = brute_force_q1(w)
    assert expected > 0
    assert q1_epsilon(w) == pytest.approx(expected, rel=1e-6)


def test_qp_residual_matches_an_independent_solver():
    rng = np.random.default_rng(7)
    contacts = ContactSet(rng.normal(size=(3, 3)), rng.normal(size=(3, 3)))  # a poor grasp: a net wrench remains
    w = primitive_wrenches(contacts, WrenchFrame(0.2, np.zeros(3)))
    res = minimize(lambda x: float(np.sum((w.T @ x) ** 2)), np.full(len(w), 1 / len(w)), method="SLSQP",
                   bounds=[(0, None)] * len(w), constraints=[{"type": "eq", "fun": lambda x: x.sum() - 1}],
                   options={"ftol": 1e-14, "maxiter": 500})
    assert res.success
    assert qp_residual(w) > 0.05
    assert qp_residual(w) == pytest.approx(math.sqrt(res.fun), rel=1e-4)


def test_metrics_do_not_change_with_where_or_how_large_the_object_is():
    """Torques over the object's size: moving, or scaling contacts, origin and length together,
    changes nothing."""
    contacts = sphere_contacts(np.array([[1.0, 0.2, 0.1], [-1.0, 0.1, 0.3], [0.1, -1.0, -0.2], [0.0, 0.3, 1.0]]))
    base = closure_metrics(contacts, WrenchFrame(0.5, np.zeros(3), length=1.0))
    shift, k = np.array([0.3, -0.2, 0.5]), 0.04
    moved = closure_metrics(ContactSet(k * contacts.points + shift, contacts.normals),
                            WrenchFrame(0.5, shift, length=k))
    assert base.q1 > 0
    for name in ("q1", "dfc", "qp_residual"):
        assert getattr(moved, name) == pytest.approx(getattr(base, name), rel=1e-9, abs=1e-12)


def test_cone_edges_lie_on_the_friction_cone():
    contacts = sphere_contacts(np.random.default_rng(0).normal(size=(5, 3)))
    f = cone_edges(contacts, 0.7, 8)
    normal_part = np.einsum("nkd,nd->nk", f, contacts.normals)
    tangential = np.linalg.norm(f - normal_part[..., None] * contacts.normals[:, None], axis=-1)
    assert f.shape == (5, 8, 3)
    assert np.allclose(normal_part, 1.0) and np.allclose(tangential, 0.7)


def test_no_contacts_give_no_closure_and_no_energies():
    m = closure_metrics(ContactSet(np.empty((0, 3)), np.empty((0, 3))), WrenchFrame(1.0, np.zeros(3)))
    assert m.q1 == 0.0 and math.isnan(m.dfc) and math.isnan(m.qp_residual)


def test_bad_contact_sets_and_frames_are_refused():
    with pytest.raises(ValueError, match="zero length"):
        ContactSet(np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="friction"):
        WrenchFrame(-0.1, np.zeros(3))
    with pytest.raises(ValueError, match="length"):
        WrenchFrame(0.5, np.zeros(3), length=0.0)
