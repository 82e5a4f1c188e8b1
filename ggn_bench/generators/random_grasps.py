"""``random``: the sanity floor. Palm anywhere near the object facing anywhere, joints uniform
in their limits. Expected success near 0 %; a benchmark that scores it high is broken."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ggn_bench.generators.base import GeneratorBase, GraspObject
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.hands.model import HandModel


class RandomGenerator(GeneratorBase):
    name = "random"
    version = "1"

    def __init__(self) -> None:  # no options: an --opt is refused, not silently ignored
        pass

    def generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        rng = np.random.default_rng(seed)
        radius = float(np.linalg.norm(obj.points, axis=1).max()) + 0.05
        direction = rng.normal(size=(n, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        xyz = direction * radius * np.cbrt(rng.uniform(size=(n, 1)))
        xyzw = Rotation.random(n, random_state=rng).as_quat()
        wxyz = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
        q = rng.uniform(hand.lower, hand.upper, size=(n, hand.dof))
        return GraspBatch(hand.name, np.concatenate([xyz, wxyz], axis=1), q)
