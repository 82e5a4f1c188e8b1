"""The Generator interface: every method, built-in or plug-in, is called the same way.

Generators know hands and objects but never the simulator. ``prepare`` may cache per
(hand, object) and is not timed; ``generate`` is timed by the runner (wall time / n).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Protocol, runtime_checkable

import numpy as np
import trimesh

from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.hands.model import HandModel


class GraspObject(Protocol):
    """What a generator may read of an object (ObjectAsset satisfies it)."""

    name: str
    mesh: trimesh.Trimesh
    points: np.ndarray  # (P, 3) surface points, object frame
    normals: np.ndarray  # (P, 3) outward
    convex_parts: list[trimesh.Trimesh]


@runtime_checkable
class Generator(Protocol):
    name: str
    version: str  # recorded with every result; bump when outputs change

    def prepare(self, hand: HandModel, obj: GraspObject) -> None: ...

    # optional (GeneratorBase has it): check_hand(hand) raises a GGNError for a hand it refuses

    def generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch: ...


class GeneratorBase:
    """Convenience base: a no-op prepare (a run records the options itself, in ``RunMeta``)."""

    name = "base"
    version = "0"

    def prepare(self, hand: HandModel, obj: GraspObject) -> None:
        return None

    def check_hand(self, hand: HandModel) -> None:
        """Raise a GGNError naming the hand when this method cannot grasp with it. The runner asks
        for every hand of a grid before any work, so a refused hand stops a run at its start, not
        after the pairs before it."""
        return None


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run a generation at ``n`` torch threads (0: leave as is) and restore the caller's count,
    so that a method's ms/grasp is measured at the thread count it declares."""
    import torch

    previous = torch.get_num_threads()
    if n > 0 and n != previous:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if torch.get_num_threads() != previous:
            torch.set_num_threads(previous)
