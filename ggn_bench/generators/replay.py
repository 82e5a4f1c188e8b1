"""``replay``: grasps read from a file, to validate data and to reproduce results.

Reads any Parquet file or results run folder with columns ``hand``, ``object``,
``palm_pose`` (7) and ``q`` (J): a results run of this benchmark or a grasp dataset.
Grasps are replayed in file order; ``--opt path=FILE``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ggn_bench.errors import GGNError
from ggn_bench.generators.base import GeneratorBase, GraspObject
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.hands.model import HandModel


class ReplayGenerator(GeneratorBase):
    name = "replay"
    version = "1"

    def __init__(self, path: str | None = None) -> None:
        if not path:
            raise GGNError("method 'replay' needs --opt path=FILE (a Parquet grasp file or results run)")
        self.path = Path(path)
        self._table: pd.DataFrame | None = None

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
        return GraspBatch(hand.name, np.stack(sel["palm_pose"].to_numpy()), np.stack(sel["q"].to_numpy()))
