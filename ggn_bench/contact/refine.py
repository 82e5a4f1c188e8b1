"""Contact refinement: a generated grasp's millimetre errors corrected against the object.

A learned grasp lands near a good one, but the perturbation test is unforgiving of small
errors: a palm or finger a few millimetres inside the object is pushed out by the solver and
throws the object off, and a finger hovering above the surface never touches it (the squeeze
closes only 15 % of the remaining range). The training grasps were settled onto the object
before they were validated (``ggn_bench/contact/settle.py``); this applies the same geometry to a
generator's output, in three deterministic steps against the object's signed distance field
(of its convex parts, the simulator's collision geometry):

1. back the whole hand off along the palm normal until no link outside the fingers is inside;
2. open every finger that enters the object until it no longer does (``FingerSettler.release``);
3. close every finger that does not touch until it does (``FingerSettler.settle``).

It is an option of a method (``--opt refine=true`` for ``graspgraphnet``), timed with it, and
recorded in the run's options: the published method is the unrefined default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ggn_bench.contact.sdf import SDFQuery
from ggn_bench.contact.settle import FingerSettler, least_free
from ggn_bench.hands.model import HandModel


@dataclass(frozen=True)
class RefineParams:
    max_backoff_m: float = 0.05  # the palm moves back at most this far
    steps: int = 12  # coarse sweep of each search
    bisections: int = 4  # then this many halvings


class ContactRefiner:
    """Per-hand refinement; ``refine`` takes palm frames and joints, returns refined ones."""

    def __init__(self, hand: HandModel, params: RefineParams = RefineParams()) -> None:
        self.hand, self.params = hand, params
        # every surface point of a link (synthesis settles on 32 for speed): the penetration the
        # benchmark reports is measured on all 64
        self.settler = FingerSettler(hand, points_per_link=hand.graph.node_points.shape[1])
        has_geometry = np.abs(hand.graph.node_points).sum(axis=(1, 2)) > 0
        self.palm_nodes = np.flatnonzero((self.settler.node_finger < 0) & has_geometry)

    @torch.no_grad()
    def back_off(self, palm_T: np.ndarray, q: np.ndarray, sdf: SDFQuery) -> np.ndarray:
        """Palm frames (n, 4, 4) moved back along -z (the palm normal points into the grasp)
        the least distance that takes every link outside the fingers out of the object.

        The joints do not change, so the hand moves rigidly: its surface points are computed once
        and translated, not re-run through forward kinematics at every step of the search."""
        p = self.params
        palm_T = np.asarray(palm_T, dtype=np.float64)
        if not len(self.palm_nodes):
            return palm_T.copy()
        root = self.hand.root_pose_from_palm(torch.as_tensor(palm_T))
        pts = self.hand.surface_points(torch.as_tensor(q, dtype=torch.float64), root)
        pts = pts[:, self.palm_nodes, : self.settler.points].flatten(1, 2)  # (n, P, 3)
        step = torch.as_tensor(palm_T[:, :3, 2] * p.max_backoff_m)  # (n, 3): alpha = 1

        def inside_at(alpha: np.ndarray) -> np.ndarray:
            moved = pts - torch.as_tensor(alpha)[:, None, None] * step[:, None, :]
            return (sdf.depth(moved.float()) > 0).any(dim=1).numpy()

        alpha = least_free(inside_at, inside_at(np.zeros(len(q))), p.steps, p.bisections)
        out = palm_T.copy()
        out[:, :3, 3] -= alpha[:, None] * palm_T[:, :3, 2] * p.max_backoff_m
        return out

    def refine(self, palm_T: np.ndarray, q: np.ndarray, sdf: SDFQuery) -> tuple[np.ndarray, np.ndarray]:
        """Refined (palm frames (n, 4, 4), joint angles (n, J)); joints stay within limits."""
        p = self.params
        palm_T = self.back_off(palm_T, np.asarray(q, dtype=np.float64), sdf)
        root_T = self.hand.root_pose_from_palm(torch.as_tensor(palm_T)).numpy()
        q = self.settler.release(q, root_T, sdf, p.steps, p.bisections)
        q = self.settler.settle(q, root_T, sdf, p.steps, p.bisections)
        return palm_T, q
