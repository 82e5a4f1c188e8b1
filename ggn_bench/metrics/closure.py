"""Force-closure metrics of a contact set: Ferrari-Canny Q1, the DFC energy, the QP residual.

All three read the wrenches of :mod:`ggn_bench.metrics.wrench` (unit normal force per cone
edge, torques over a characteristic length), so they are dimensionless and comparable across
objects. Definitions and sources: docs/metrics.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls
from scipy.spatial import ConvexHull, QhullError

from ggn_bench.metrics.wrench import ContactSet, WrenchFrame, normal_wrenches, primitive_wrenches

# below this (relative to the largest wrench) the origin counts as on the hull's boundary
BOUNDARY_TOLERANCE = 1e-9


@dataclass(frozen=True)
class ClosureMetrics:
    """The force-closure numbers of one contact set (NaN: no contact to compute them on)."""

    q1: float  # Ferrari-Canny epsilon: radius of the largest origin-centred ball in the wrench hull
    dfc: float  # || sum of the unit normal wrenches ||
    qp_residual: float  # distance from the origin to the hull: the least net wrench per unit force


NO_CONTACT = ClosureMetrics(q1=0.0, dfc=float("nan"), qp_residual=float("nan"))


def q1_epsilon(wrenches: np.ndarray) -> float:
    """Ferrari-Canny Q1 of primitive wrenches (m, w): the distance from the origin to the
    boundary of their convex hull when the origin is strictly inside it, else 0.

    The origin is added to the points (as DexGraspBench does), so a hull that does not hold
    it in its interior has a facet through it and gives 0; so does a hull of lower dimension
    than the wrench space (too few or degenerate contacts), where no ball fits."""
    w = np.asarray(wrenches, float)
    m, dim = w.shape
    if m <= dim or np.linalg.matrix_rank(w) < dim:
        return 0.0
    try:
        hull = ConvexHull(np.vstack([w, np.zeros((1, dim))]))
    except QhullError:  # flat within qhull's precision
        return 0.0
    # qhull's facets: unit normal a and offset b with a.x + b <= 0 inside; origin at distance -b
    eps = float(np.min(-hull.equations[:, -1]))
    scale = float(np.abs(w).max())
    return eps if eps > BOUNDARY_TOLERANCE * scale else 0.0


def dfc_energy(normal_wrench: np.ndarray) -> float:
    """DFC energy (Liu et al. 2021; DexGraspNet's E_fc, not squared): the norm of the sum of the
    unit normal wrenches, 0 when pushing equally along every normal cancels out."""
    return float(np.linalg.norm(np.asarray(normal_wrench, float).sum(axis=0)))


def qp_residual(wrenches: np.ndarray) -> float:
    """min || sum_i l_i w_i || over l >= 0 with sum_i l_i = 1: the smallest net wrench that forces
    inside the linearised cones with a total normal force of 1 leave (0: they can cancel).

    Solved as non-negative least squares with the sum as an extra row: for any weight on that
    row the optimum is a multiple of the constrained one (the objective is homogeneous), so
    rescaling the NNLS solution to sum 1 gives the exact minimiser."""
    w = np.asarray(wrenches, float)
    weight = float(np.abs(w).max()) or 1.0
    a = np.vstack([w.T, np.full((1, len(w)), weight)])
    b = np.zeros(a.shape[0])
    b[-1] = weight
    lam, _ = nnls(a, b, maxiter=50 * a.shape[1])
    total = lam.sum()
    if total <= 0:  # cannot happen for edges with a unit normal component; be safe
        return float(np.linalg.norm(w, axis=1).min())
    residual = float(np.linalg.norm(w.T @ (lam / total)))
    return residual if residual > BOUNDARY_TOLERANCE * weight else 0.0  # rounding noise is no residual


def closure_metrics(contacts: ContactSet, frame: WrenchFrame) -> ClosureMetrics:
    """Q1, DFC energy and QP residual of a contact set; :data:`NO_CONTACT` for an empty one."""
    if len(contacts) == 0:
        return NO_CONTACT
    edges = primitive_wrenches(contacts, frame)
    residual = qp_residual(edges)
    # a net wrench that no cone forces cancel puts the origin outside the hull: Q1 is 0 without one
    q1 = q1_epsilon(edges) if residual == 0.0 else 0.0
    return ClosureMetrics(q1=q1, dfc=dfc_energy(normal_wrenches(contacts, frame)), qp_residual=residual)
