"""Misbehaving generators for the runner's failure-handling tests (``tests.plugins:Name``)."""

from __future__ import annotations

import time

import numpy as np

from ggn_bench.generators.base import GeneratorBase
from ggn_bench.generators.grasp import GraspBatch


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


class SwallowingSlowGenerator(GeneratorBase):
    """Retries on any Exception, as a method with a defensive retry loop does; slow each time."""

    name = "swallowing-slow"
    version = "1"

    def generate(self, hand, obj, n, seed):
        for _ in range(60):
            try:
                time.sleep(0.5)
            except Exception:  # noqa: BLE001 - the point of the test
                continue
        raise AssertionError("not reached")


class PrepareRaisingGenerator(GeneratorBase):
    """Fails in prepare() for one object only (its name contains 'bad')."""

    name = "prepare-raising"
    version = "1"

    def prepare(self, hand, obj):
        if "bad" in obj.name:
            raise RuntimeError("cannot read the object")

    def generate(self, hand, obj, n, seed):
        pose = np.tile([0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], (n, 1))
        return GraspBatch(hand.name, pose, np.tile(hand.open_q, (n, 1)))


class NoneGenerator(GeneratorBase):
    name = "returns-none"
    version = "1"

    def generate(self, hand, obj, n, seed):
        return None


class TupleGenerator(GeneratorBase):
    name = "returns-tuple"
    version = "1"

    def generate(self, hand, obj, n, seed):
        return np.zeros((n, 7)), np.zeros((n, hand.dof))


class FarGenerator(GeneratorBase):
    """The open hand half a metre from the object: the push carries the untouched object away,
    so every trial fails by metres, on any machine."""

    name = "far"
    version = "1"

    def generate(self, hand, obj, n, seed):
        pose = np.tile([0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], (n, 1))
        pose[:, 0] = np.linspace(0.0, 0.05, n)  # n different trials
        return GraspBatch(hand.name, pose, np.tile(hand.open_q, (n, 1)))
