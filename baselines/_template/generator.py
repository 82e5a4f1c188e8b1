"""``template``: the smallest complete method, to copy and replace.

It approaches the object from a seeded random direction with the open hand, its palm facing the
object's centre a few millimetres beyond the surface: a real (weak) grasp, so ``ggn-bench run``
has something to simulate. Replace ``_generate`` with your model; keep the rest of the shape:

- options are named constructor arguments (a misspelt ``--opt`` is refused with these names);
- ``version`` is recorded with every result: bump it when outputs change;
- constants of a hand or an object are built once with ``self.cached`` (bounded, keyed by
  content), untimed in ``prepare``; ``generate`` is timed by the runner;
- ``generate`` runs ``_generate`` at ``threads`` torch threads without autograd (set
  ``autograd = True`` for a gradient search), and must be deterministic for a seed.
"""

from __future__ import annotations

import numpy as np

from ggn_bench.api import (
    COUNT,
    GGNError,
    GraspBatch,
    GraspObject,
    HandModel,
    LearnedGenerator,
    Range,
    matrix_to_pose,
    object_key,
)

STANDOFF = Range(0, 0.1, unit="metres")


class TemplateGenerator(LearnedGenerator):
    name = "template"
    version = "1"

    def __init__(self, standoff: float = 0.005, threads: int = 1) -> None:
        super().__init__(COUNT.check("template: threads", threads))
        self.standoff = STANDOFF.check("template: standoff", standoff)

    def _surface(self, obj: GraspObject) -> np.ndarray:
        """The object's surface points, centred (a per-object constant: cached by content)."""
        def make() -> np.ndarray:
            pts = np.asarray(obj.points, dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 3 or not np.isfinite(pts).all():
                raise GGNError(f"template: object {obj.name!r} has no finite (P, 3) surface points")
            return pts
        return self.cached("object", object_key(obj), make)

    def prepare(self, hand: HandModel, obj: GraspObject) -> None:
        self._surface(obj)

    def _generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        rng = np.random.default_rng(seed)
        pts = self._surface(obj)
        centre = pts.mean(axis=0)
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)  # object -> palm
        reach = ((pts - centre) @ d.T).max(axis=0) + self.standoff
        # palm frame: +z (the palm normal) points at the object, x any perpendicular
        z = -d
        helper = np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        y = np.cross(z, x)
        R = np.stack([x, y, z], axis=-1)
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3], T[:, :3, 3] = R, centre + d * reach[:, None]
        q = np.tile(np.asarray(hand.open_q, dtype=float), (n, 1))
        return GraspBatch(hand.name, matrix_to_pose(T), q, info={"standoff": self.standoff})
