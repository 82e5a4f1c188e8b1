"""Controlled errors on grasps: how precise must a grasp be to hold in the protocol?

A grasp is a palm pose in the object frame and joint values. An error is expressed in the palm
frame (translation and rotation) and in joint space, so that an error measured on one grasp
(a generated grasp against its nearest training grasp) can be applied to another (issue 35).
Random directions come from a generator per component, so that turning one component on never
changes the draws of another.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ggn_bench.errors import GGNError
from ggn_bench.geometry import axis_angle_to_matrix, matrix_to_quat, quat_to_matrix
from ggn_bench.hands.model import HandModel


@dataclass(frozen=True)
class GraspErrors:
    """n errors: ``dt`` (n, 3) metres in the palm frame, ``dR`` (n, 3, 3) palm-frame rotations,
    ``dq`` (n, J) radians."""

    dt: np.ndarray
    dR: np.ndarray
    dq: np.ndarray

    def __len__(self) -> int:
        return len(self.dt)

    def to_frame(self, hand: str) -> pd.DataFrame:
        return pd.DataFrame({"hand": hand, "dt": list(self.dt), "dR": list(self.dR.reshape(-1, 9)),
                             "dq": list(self.dq)})


def _rot(palm_pose: np.ndarray) -> np.ndarray:
    import torch

    return quat_to_matrix(torch.as_tensor(palm_pose[:, 3:7], dtype=torch.float64)).numpy()


def grasp_errors(palm_pose: np.ndarray, q: np.ndarray, ref_pose: np.ndarray, ref_q: np.ndarray) -> GraspErrors:
    """The errors of grasps (``palm_pose``, ``q``) against references: ``palm = ref ∘ error``."""
    R, Rr = _rot(palm_pose), _rot(ref_pose)
    dt = np.einsum("nji,nj->ni", Rr, palm_pose[:, :3] - ref_pose[:, :3])
    return GraspErrors(dt, np.einsum("nji,njk->nik", Rr, R), q - ref_q)


def apply_errors(palm_pose: np.ndarray, q: np.ndarray, err: GraspErrors,
                 lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grasps with ``err`` applied (row i gets error i), joints clipped into the limits."""
    R = _rot(palm_pose)
    out = np.array(palm_pose, dtype=np.float64, copy=True)
    out[:, :3] += np.einsum("nij,nj->ni", R, err.dt)
    turned = ~np.all(err.dR == np.eye(3), axis=(1, 2))  # an exact identity keeps the stored quaternion
    if turned.any():
        out[turned, 3:7] = matrix_to_quat(np.einsum("nij,njk->nik", R[turned], err.dR[turned]))
    return out, np.where(err.dq == 0, q, np.clip(q + err.dq, lower, upper))


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def random_errors(n: int, dof: int, seed: int, translate_m: float = 0.0, rotate_rad: float = 0.0,
                  joint_rad: float = 0.0) -> GraspErrors:
    """Errors of fixed size in random directions: the palm moved by ``translate_m``, turned by
    ``rotate_rad`` about a random axis through its origin, every joint moved by ``joint_rad``
    with a random sign."""
    import torch

    rng_t, rng_r, rng_q = (np.random.default_rng([seed, k]) for k in range(3))
    axes = _unit(rng_r, n)
    dR = axis_angle_to_matrix(torch.as_tensor(axes), torch.full((n,), float(rotate_rad), dtype=torch.float64))
    signs = rng_q.choice([-1.0, 1.0], size=(n, dof))
    return GraspErrors(_unit(rng_t, n) * translate_m, dR.numpy(), signs * joint_rad)


def sampled_errors(table: pd.DataFrame, n: int, dof: int, seed: int, parts: str = "trq") -> GraspErrors:
    """n errors drawn (with replacement) from a measured table (``GraspErrors.to_frame``), keeping
    only the parts named in ``parts``: ``t`` translation, ``r`` rotation, ``q`` joints."""
    if not len(table):
        raise GGNError("no measured errors to draw from")
    if bad := set(parts) - set("trq"):
        raise GGNError(f"error parts must be letters of 'trq', got {''.join(sorted(bad))!r}")
    pick = np.random.default_rng([seed, 3]).integers(0, len(table), size=n)
    rows = table.iloc[pick]
    dq = np.stack(rows["dq"].map(np.asarray))
    if dq.shape[1] != dof:
        raise GGNError(f"measured joint errors have {dq.shape[1]} joints, the hand {dof}")
    dt = np.stack(rows["dt"].map(np.asarray)) if "t" in parts else np.zeros((n, 3))
    dR = np.stack(rows["dR"].map(np.asarray)).reshape(n, 3, 3) if "r" in parts else np.tile(np.eye(3), (n, 1, 1))
    return GraspErrors(dt, dR, dq if "q" in parts else np.zeros_like(dq))


def surface_points(hand: HandModel, palm_pose: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n, N·64, 3) the hand's surface points in the object frame (metres)."""
    import torch

    from ggn_bench.geometry import pose_to_matrix

    palm = pose_to_matrix(torch.as_tensor(palm_pose, dtype=torch.float64))
    pts = hand.surface_points(torch.as_tensor(q, dtype=torch.float64), hand.root_pose_from_palm(palm))
    return pts.reshape(len(q), -1, 3).numpy()


def nearest_references(hand: HandModel, palm_pose: np.ndarray, q: np.ndarray, ref_pose: np.ndarray,
                       ref_q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every grasp the index of the nearest reference grasp and that distance: the mean
    distance between corresponding hand surface points (metres), one physical unit for palm and
    joint errors alike."""
    a, b = surface_points(hand, palm_pose, q), surface_points(hand, ref_pose, ref_q)
    d = np.stack([np.linalg.norm(b - x[None], axis=-1).mean(axis=1) for x in a])
    nearest = d.argmin(axis=1)
    return nearest, d[np.arange(len(a)), nearest]
