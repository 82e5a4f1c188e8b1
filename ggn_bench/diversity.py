"""How varied a set of grasps is, as DRO-Grasp reports it: standard deviations of palm pose and joints.

Used by the report (successful grasps of a method x hand) and by dataset statistics (a training
set per hand), so that both speak of the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Diversity:
    translation_cm: float
    rotation_rad: float
    joints_rad: float


def grasp_diversity(palm_poses: Sequence[Sequence[float]], qs: Sequence[Sequence[float]]) -> Diversity:
    """Spread of a set of grasps; NaN where fewer than two usable grasps."""
    from scipy.spatial.transform import Rotation

    nan = Diversity(math.nan, math.nan, math.nan)
    poses = [np.asarray(p, dtype=float) for p in palm_poses]
    poses = np.array([p for p in poses if p.shape == (7,) and np.all(np.isfinite(p)) and np.linalg.norm(p[3:]) > 0])
    if len(poses) < 2:
        return nan
    translation = float(np.mean(np.std(poses[:, :3], axis=0, ddof=1)) * 100.0)
    rots = Rotation.from_quat(poses[:, [4, 5, 6, 3]])  # wxyz -> scipy's xyzw
    relative = rots.mean().inv() * rots
    rotation = float(np.mean(np.std(relative.as_euler("XYZ"), axis=0, ddof=1)))
    return Diversity(translation, rotation, _joint_std(qs))


def _joint_std(qs: Sequence[Sequence[float]]) -> float:
    arrays = [np.asarray(q, dtype=float) for q in qs]
    if len(arrays) < 2:
        return math.nan
    lengths = pd.Series([len(a) for a in arrays]).mode()
    q = np.array([a for a in arrays if len(a) == lengths.iloc[0]])
    if len(q) < 2 or q.shape[1] == 0:
        return math.nan
    return float(np.nanmean(np.std(q, axis=0, ddof=1)))
