"""Hand-object contacts of posed grasps, read off the object's signed distance field.

A link touches the object at a threshold ``t`` when one of its surface samples lies within
``t`` of the object's surface, outside or inside (|signed distance| < t), as DexGraspBench
counts a hand body whose MuJoCo contact distance is within the threshold. For the
force-closure metrics each touching link gives one contact, as DexGraspBench averages the
contacts of a body: the mean of its touching samples projected onto the surface, with the
normalised mean of the object's normals there (pointing into the object).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ggn_bench.metrics.wrench import ContactSet

# DexGraspBench config/task/eval.yaml (docs/metrics.md has the lines)
CONTACT_THRESHOLD_M = 0.002  # pene_contact_metrics.contact_threshold: a link counts as a contact
CONTACT_MARGIN_M = 0.01  # pene_contact_metrics.contact_margin: contact distances are capped here
FC_CONTACT_THRESHOLD_M = 0.005  # analytic_fc_metrics.contact_threshold: contacts of Q1, DFC, QP


@dataclass(frozen=True)
class SurfaceReading:
    """The hand's surface samples of B grasps against the object: (B, K, P) and (B, K, P, 3)."""

    points: np.ndarray  # world (object-frame) positions, m
    distance: np.ndarray  # signed distance to the object's surface, m (negative inside)
    normal: np.ndarray  # the object's outward unit normal nearest each sample

    def touching(self, threshold: float) -> np.ndarray:
        """(B, K, P) samples within ``threshold`` of the surface, on either side."""
        return np.abs(self.distance) < threshold


def contact_count(reading: SurfaceReading, threshold: float = CONTACT_THRESHOLD_M) -> np.ndarray:
    """(B,) links touching the object at ``threshold``."""
    return reading.touching(threshold).any(axis=2).sum(axis=1)


def contact_distance(reading: SurfaceReading, finger: np.ndarray, num_fingers: int,
                     margin: float = CONTACT_MARGIN_M) -> np.ndarray:
    """(B,) mean over fingers of each finger's closest signed distance, clipped to [0, margin] m.

    A finger farther than ``margin`` counts as ``margin`` and a penetrating one as 0, as
    DexGraspBench's contact distance does; links off the fingers (the palm) are not used."""
    closest = reading.distance.min(axis=2)  # (B, K)
    per_finger = [closest[:, finger == f].min(axis=1) for f in range(num_fingers) if np.any(finger == f)]
    if not per_finger:
        return np.full(len(closest), np.nan)
    return np.clip(np.stack(per_finger, axis=1), 0.0, margin).mean(axis=1)


def contact_sets(reading: SurfaceReading, threshold: float = FC_CONTACT_THRESHOLD_M) -> list[ContactSet]:
    """Per grasp, one contact per link touching at ``threshold`` (the force-closure contacts)."""
    mask = reading.touching(threshold)[..., None]  # (B, K, P, 1)
    distance = np.where(mask, reading.distance[..., None], 0.0)  # a far sample's distance may be +inf
    on_surface = np.where(mask, reading.points - distance * reading.normal, 0.0)
    count = mask.sum(axis=2)  # (B, K, 1)
    mean_point = on_surface.sum(axis=2) / np.maximum(count, 1)
    mean_normal = np.where(mask, reading.normal, 0.0).sum(axis=2)
    norm = np.linalg.norm(mean_normal, axis=-1, keepdims=True)
    sets = []
    for b in range(len(mask)):
        links = (count[b, :, 0] > 0) & (norm[b, :, 0] > 1e-9)  # opposite normals of a thin link cancel
        sets.append(ContactSet(mean_point[b, links], -mean_normal[b, links] / norm[b, links]))
    return sets
