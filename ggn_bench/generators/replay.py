"""``replay``: grasps read from a file, to validate data and to reproduce results.

Reads any Parquet file or results run folder with columns ``hand``, ``object``,
``palm_pose`` (7) and ``q`` (J): a results run of this benchmark or a grasp dataset.
Grasps are replayed in file order; ``--opt path=FILE``.

With ``translate_mm``, ``rotate_deg`` or ``joint_rad`` every grasp is replayed with an error of
that size in a random direction (drawn from the run's seed), and with ``errors=FILE`` with an
error drawn from a measured table (``parts`` picks its translation, rotation and joint parts):
the precision map of issue 35 (``scripts/precision_map.py``, docs/graspgraphnet.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ggn_bench.errors import GGNError
from ggn_bench.generators.base import GeneratorBase, GraspObject
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.generators.perturb import apply_errors, random_errors, sampled_errors
from ggn_bench.hands.model import HandModel
from ggn_bench.ranges import Range

ERROR_SIZE = Range(0)  # the size of a perturbation: none or more


class ReplayGenerator(GeneratorBase):
    name = "replay"
    version = "1"

    def __init__(self, path: str | None = None, translate_mm: float = 0.0, rotate_deg: float = 0.0,
                 joint_rad: float = 0.0, errors: str | None = None, parts: str = "trq") -> None:
        if not path:
            raise GGNError("method 'replay' needs --opt path=FILE (a Parquet grasp file or results run)")
        for key, value in (("translate_mm", translate_mm), ("rotate_deg", rotate_deg), ("joint_rad", joint_rad)):
            ERROR_SIZE.check(f"replay: {key}", value)
        if errors is not None and (translate_mm or rotate_deg or joint_rad):
            raise GGNError("method 'replay': errors=FILE draws measured errors; it does not combine "
                           "with translate_mm, rotate_deg or joint_rad")
        if not parts or set(parts) - set("trq"):
            raise GGNError("method 'replay': parts must be letters of 'trq' (translation, rotation, joints), "
                           f"got {parts!r}")
        self.path = Path(path)
        self.translate_m, self.rotate_rad = translate_mm / 1000.0, np.deg2rad(rotate_deg)
        self.joint_rad, self.parts = float(joint_rad), parts
        self._errors = self._read_errors(Path(errors)) if errors is not None else None
        self._table: pd.DataFrame | None = None

    def _read_errors(self, path: Path) -> pd.DataFrame:
        try:
            table = pd.read_parquet(path, columns=["hand", "dt", "dR", "dq"])
        except Exception as exc:
            raise GGNError(f"{path}: not a readable error table ({exc})") from None
        if not len(table):
            raise GGNError(f"{path}: the error table is empty")
        return table

    def _rows(self) -> pd.DataFrame:
        if self._table is None:
            files = sorted(self.path.glob("**/*.parquet")) if self.path.is_dir() else [self.path]
            if not files or not all(f.is_file() for f in files):
                raise GGNError(f"{self.path}: no grasp file found")
            try:
                frames = [pd.read_parquet(f, columns=["hand", "object", "palm_pose", "q"]) for f in files]
            except Exception as exc:
                raise GGNError(f"{self.path}: not a readable grasp file ({exc})") from None
            self._table = pd.concat(frames, ignore_index=True)
        return self._table

    def generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        rows = self._rows()
        sel = rows[(rows["hand"] == hand.name) & (rows["object"] == obj.name)]
        if len(sel) < n:
            raise GGNError(f"{self.path}: {len(sel)} grasps for {hand.name} on {obj.name}, {n} requested")
        sel = sel.iloc[:n]
        palm, q = np.stack(sel["palm_pose"].to_numpy()), np.stack(sel["q"].to_numpy())
        if self._errors is not None:
            mine = self._errors[self._errors["hand"] == hand.name]
            if not len(mine):
                raise GGNError(f"the error table has no errors of hand {hand.name}")
            palm, q = apply_errors(palm, q, sampled_errors(mine, n, hand.dof, seed, self.parts), hand.lower, hand.upper)
        elif self.translate_m or self.rotate_rad or self.joint_rad:
            err = random_errors(n, hand.dof, seed, self.translate_m, self.rotate_rad, self.joint_rad)
            palm, q = apply_errors(palm, q, err, hand.lower, hand.upper)
        return GraspBatch(hand.name, palm, q)
