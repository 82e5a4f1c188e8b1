"""A kinematic tree as per-joint constants, and one batched forward kinematics over it.

Both FK users share this core: :class:`~ggn_bench.hands.model.HandModel` runs it over every
kept URDF link, :class:`~ggn_bench.graspgraphnet.handgraph.HandGraph` over the graph's nodes
(geometry-free links folded into the origins). Frames are numbered by the caller; joint ``j``
moves frame ``child[j]`` relative to frame ``parent[j]``, and the one frame that is no joint's
child is the root. FK makes every joint's local transform with one Rodrigues call, then
composes one batched matrix product per tree depth, in any dtype, on any device, with
gradients.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import ArrayLike

from ggn_bench.geometry import axis_angle_to_matrix

JOINT_TYPES = ("fixed", "revolute", "prismatic", "continuous")
REVOLUTE, PRISMATIC, CONTINUOUS = (JOINT_TYPES.index(k) for k in ("revolute", "prismatic", "continuous"))


@dataclass(frozen=True, eq=False)
class Chain:
    """Constant tensors of a kinematic tree, on one device and dtype; made by :func:`build_chain`."""

    parent: torch.Tensor  # (J,) long: the frame each joint hangs from
    child: torch.Tensor  # (J,) long: the frame each joint moves
    origin: torch.Tensor  # (J, 4, 4) parent frame -> joint frame at zero motion
    axis: torch.Tensor  # (J, 3) unit axis in the joint frame
    joint_type: torch.Tensor  # (J,) long: index into JOINT_TYPES
    movable: torch.Tensor  # (J,) long: column of q_movable driving the joint; M (a zero one) if fixed
    mimic: torch.Tensor  # (M, A): q_movable = q @ mimic.T + mimic_offset
    mimic_offset: torch.Tensor  # (M,)
    levels: tuple[tuple[torch.Tensor, torch.Tensor], ...]  # per depth: joints, parents' slots a level up
    frame_slot: torch.Tensor  # (F,) long: each frame's position in the levels' concatenated output

    def to(self, dtype: torch.dtype | None = None, device: torch.device | str | None = None) -> Chain:
        """The chain with float tensors in ``dtype`` and all tensors on ``device``."""

        def move(x):
            if isinstance(x, tuple):
                return tuple(move(v) for v in x)
            return x.to(device=device, dtype=dtype if x.is_floating_point() else None)

        moved = {f.name: move(getattr(self, f.name)) for f in dataclasses.fields(self)}
        return dataclasses.replace(self, **moved)

    def full_q(self, q: torch.Tensor) -> torch.Tensor:
        """Actuated values (B, A) -> movable values (B, M): mimic joints follow their leaders."""
        return q @ self.mimic.T + self.mimic_offset

    def joint_values(self, q_movable: torch.Tensor) -> torch.Tensor:
        """Each joint's value (B, J) from movable values (B, M); 0 on fixed joints."""
        zero = q_movable.new_zeros(q_movable.shape[0], 1)
        return torch.cat([q_movable, zero], dim=1).index_select(1, self.movable)

    def forward_kinematics(self, q_movable: torch.Tensor, root_T: torch.Tensor
                           ) -> tuple[torch.Tensor, torch.Tensor]:
        """Frame rotations (B, F, 3, 3) and positions (B, F, 3) for movable-joint values
        ``q_movable`` (B, M) and root-frame poses ``root_T`` (B, 4, 4)."""
        B = q_movable.shape[0]
        v = self.joint_values(q_movable)
        turns = (self.joint_type == REVOLUTE) | (self.joint_type == CONTINUOUS)
        slides = self.joint_type == PRISMATIC
        axis = self.axis.expand(B, -1, -1)
        R_motion = axis_angle_to_matrix(axis, torch.where(turns, v, torch.zeros_like(v)))
        t_motion = axis * torch.where(slides, v, torch.zeros_like(v)).unsqueeze(-1)
        origin_R, origin_t = self.origin[:, :3, :3], self.origin[:, :3, 3]
        R_local = origin_R @ R_motion  # (B, J, 3, 3)
        t_local = (origin_R @ t_motion.unsqueeze(-1)).squeeze(-1) + origin_t
        R, t = root_T[:, None, :3, :3], root_T[:, None, :3, 3]
        Rs, ts = [R], [t]
        for joints, parent_slot in self.levels:
            R_parent, t_parent = R.index_select(1, parent_slot), t.index_select(1, parent_slot)
            R = R_parent @ R_local.index_select(1, joints)
            t = (R_parent @ t_local.index_select(1, joints).unsqueeze(-1)).squeeze(-1) + t_parent
            Rs.append(R)
            ts.append(t)
        R, t = torch.cat(Rs, dim=1), torch.cat(ts, dim=1)
        return R.index_select(1, self.frame_slot), t.index_select(1, self.frame_slot)


def build_chain(parent: ArrayLike, child: ArrayLike, origin: ArrayLike, axis: ArrayLike, joint_type: ArrayLike,
                movable: ArrayLike, mimic: ArrayLike, mimic_offset: ArrayLike) -> Chain:
    """A float64 CPU chain from per-joint arrays; ``axis`` need not be unit, ``movable`` is -1 for
    fixed joints. Joints may come in any order (URDF order): the levels sort them by depth."""
    parent, child = np.asarray(parent, dtype=np.int64), np.asarray(child, dtype=np.int64)
    movable = np.asarray(movable, dtype=np.int64)
    mimic = torch.as_tensor(mimic, dtype=torch.float64)
    # Row by row: numpy's 1-D norm, whose rounding HandModel.joint_axis has always had.
    axis = np.asarray(axis, dtype=float).reshape(-1, 3)
    unit = np.array([a / np.linalg.norm(a) for a in axis]).reshape(-1, 3)
    levels, frame_slot = _levels(parent, child)
    return Chain(
        parent=torch.as_tensor(parent),
        child=torch.as_tensor(child),
        origin=torch.as_tensor(np.asarray(origin, dtype=float).reshape(-1, 4, 4)),
        axis=torch.as_tensor(unit),
        joint_type=torch.as_tensor(np.asarray(joint_type, dtype=np.int64)),
        movable=torch.as_tensor(np.where(movable >= 0, movable, mimic.shape[0])),
        mimic=mimic,
        mimic_offset=torch.as_tensor(mimic_offset, dtype=torch.float64),
        levels=levels,
        frame_slot=frame_slot,
    )


def _levels(parent: np.ndarray, child: np.ndarray) -> tuple[tuple, torch.Tensor]:
    """Joints grouped by their child's depth, so that FK costs one batched product per depth."""
    up = dict(zip(child.tolist(), parent.tolist()))
    depth = np.zeros(len(child) + 1, dtype=np.int64)
    for f in range(len(depth)):
        g = f
        while g in up:
            g = up[g]
            depth[f] += 1
    slot = np.zeros(len(depth), dtype=np.int64)  # position of a frame within its level
    frame_slot = np.zeros(len(depth), dtype=np.int64)  # position in (root, level 1, level 2, ...)
    levels, start = [], 1
    for d in range(1, int(depth.max()) + 1):
        joints = np.flatnonzero(depth[child] == d)
        slot[child[joints]] = np.arange(len(joints))
        frame_slot[child[joints]] = start + np.arange(len(joints))
        start += len(joints)
        levels.append((torch.as_tensor(joints), torch.as_tensor(slot[parent[joints]])))
    return tuple(levels), torch.as_tensor(frame_slot)
