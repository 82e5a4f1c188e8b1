"""Misbehaving generators for the runner's failure-handling tests (``tests.plugins:Name``)."""

from __future__ import annotations

import time

import numpy as np

from ggn_bench.generators.base import GeneratorBase
from ggn_bench.grasp import GraspBatch


class RaisingGenerator(GeneratorBase):
    name = "raising"
    version = "1"

    def generate(self, hand, obj, n, seed):
        raise RuntimeError("model exploded")


class NaNGenerator(GeneratorBase):
    """Half the grasps are NaN, the rest are the open hand far away (valid but failing)."""

    name = "nan"
    version = "1"

    def generate(self, hand, obj, n, seed):
        pose = np.tile([0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], (n, 1))
        q = np.tile(hand.open_q, (n, 1))
        q[::2] = np.nan
        return GraspBatch(hand.name, pose, q)


class WrongShapeGenerator(GeneratorBase):
    name = "wrong-shape"
    version = "1"

    def generate(self, hand, obj, n, seed):
        return GraspBatch(hand.name, np.zeros((n, 7)), np.zeros((n, hand.dof + 1)))


class SlowGenerator(GeneratorBase):
    name = "slow"
    version = "1"

    def generate(self, hand, obj, n, seed):
        time.sleep(30)
        raise AssertionError("not reached")
