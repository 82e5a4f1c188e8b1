"""Training data: annotated grasps per (hand, object) from grasp datasets or results runs.

A source is a :class:`~ggn_bench.data.format.GraspDataset` folder (``grasps/<hand>/*.parquet``),
a results run (``chunks/<hand>/*.parquet``) or a folder of results runs; the columns
``hand``, ``object``, ``palm_pose`` and ``q`` are the same in all of them. Only grasps that
passed the protocol (``sim_success`` / ``success``) with penetration <= the limit are kept.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import torch

from ggn_bench.errors import GGNError
from ggn_bench.geometry import pose_to_matrix

COLUMNS = ["hand", "object", "palm_pose", "q"]


def _parquet_files(source: Path) -> tuple[list[Path], str]:
    if (source / "grasps").is_dir():
        return sorted((source / "grasps").glob("*/*.parquet")), "dataset"
    if (source / "chunks").is_dir():
        return sorted((source / "chunks").glob("*/*.parquet")), "run"
    runs = sorted(p for p in source.glob("*/chunks") if p.is_dir())
    if runs:
        return [f for r in runs for f in sorted(r.glob("*/*.parquet"))], "run"
    if source.is_file() and source.suffix == ".parquet":
        return [source], "run"
    return [], "none"


def read_grasps(sources: Iterable[str | Path], hands: Iterable[str] | None = None, require_success: bool = True,
                max_penetration_mm: float | None = 5.0) -> pd.DataFrame:
    """One row per usable grasp: hand, object, palm_pose (7), q (J)."""
    hands = set(hands) if hands is not None else None
    frames = []
    for src in sources:
        path = Path(src)
        files, kind = _parquet_files(path)
        if not files:
            raise GGNError(f"{path}: no training grasps (expected a grasp dataset with grasps/<hand>/*.parquet "
                           f"or a results run with chunks/<hand>/*.parquet)")
        for f in files:
            df, ok_col = _read_file(f)
            if hands is not None:
                df = df[df["hand"].isin(hands)]
            if "failure" in df:
                df = df[df["failure"].isna()]
            if require_success and ok_col is not None:
                df = df[df[ok_col].fillna(False).astype(bool)]
            if max_penetration_mm is not None and "penetration_mm" in df:
                pen = df["penetration_mm"]
                df = df[pen.isna() | (pen <= max_penetration_mm)]
            if len(df):
                frames.append(df[COLUMNS])
    if not frames:
        return pd.DataFrame(columns=COLUMNS)
    out = pd.concat(frames, ignore_index=True)
    return out.sort_values(["hand", "object"], kind="stable").reset_index(drop=True)


def _read_file(f: Path) -> tuple[pd.DataFrame, str | None]:
    """The grasp columns of one Parquet file and the name of its success column; a damaged or
    foreign file is one error naming it (pyarrow's own errors do not)."""
    try:
        names = set(pq.read_schema(f).names)
        ok_col = "sim_success" if "sim_success" in names else "success" if "success" in names else None
        cols = COLUMNS + [c for c in (ok_col, "penetration_mm", "failure") if c and c in names]
        return pq.read_table(f, columns=cols).to_pandas(), ok_col
    except Exception as exc:  # pyarrow raises several types (ArrowInvalid, OSError, KeyError) for such files
        raise GGNError(f"{f}: unreadable training grasps ({type(exc).__name__}: {exc})") from None


def data_hash(df: pd.DataFrame) -> str:
    """Content hash of the grasps used for training (order-independent within a pair)."""
    h = hashlib.sha256()
    for (hand, obj), g in df.groupby(["hand", "object"], sort=True):
        arr = np.concatenate([np.stack(g["palm_pose"].to_numpy()), np.stack(g["q"].to_numpy())], axis=1)
        arr = arr[np.lexsort(arr.T[::-1])]
        h.update(f"{hand}|{obj}|".encode())
        h.update(np.round(arr, 9).astype(np.float64).tobytes())
    return h.hexdigest()[:16]


@dataclass
class PairGrasps:
    """The annotated grasps of one (hand, object), ready for pairing."""

    object: str
    palm_T: torch.Tensor  # (m, 4, 4) float64, metres, object frame
    q: torch.Tensor  # (m, J) float64, radians


@dataclass
class TrainingSet:
    """Grasps per hand and object, plus the objects themselves."""

    pairs: dict[str, list[PairGrasps]]  # hand -> pairs with at least one grasp
    objects: dict[str, object]  # object name -> ObjectAsset-like (points, normals, curvature)
    hash: str
    num_grasps: int

    @classmethod
    def from_frame(cls, df: pd.DataFrame, load: Callable[[str], object] | None = None,
                   dofs: dict[str, int] | None = None) -> TrainingSet:
        if load is None:
            from ggn_bench.objects import load_object as load
        pairs: dict[str, list[PairGrasps]] = {}
        objects: dict[str, object] = {}
        for (hand, obj), g in df.groupby(["hand", "object"], sort=True):
            pp = torch.as_tensor(np.stack(g["palm_pose"].to_numpy()), dtype=torch.float64)
            q = torch.as_tensor(np.stack(g["q"].to_numpy()), dtype=torch.float64)
            if dofs is not None and q.shape[1] != dofs[hand]:
                raise GGNError(f"training grasps of '{hand}' on '{obj}' have {q.shape[1]} joints; "
                               f"the hand has {dofs[hand]}")
            if obj not in objects:
                objects[obj] = load(obj)
            pairs.setdefault(hand, []).append(PairGrasps(obj, pose_to_matrix(pp), q))
        return cls(pairs, objects, data_hash(df) if len(df) else "empty", len(df))

    def summary(self) -> dict:
        return {"hash": self.hash, "grasps": self.num_grasps, "objects": len(self.objects),
                "pairs": {h: {"objects": len(p), "grasps": int(sum(len(x.q) for x in p))}
                          for h, p in self.pairs.items()}}


def split_objects(data: TrainingSet, n_val: int, seed: int) -> tuple[dict[str, list], dict[str, list]]:
    """Per hand, the pairs of training objects and of ``n_val`` held-out objects (the same
    objects for every hand, drawn by ``seed``), so validation sees shapes training never did."""
    names = sorted(data.objects)
    if n_val < 0 or (n_val and n_val >= len(names)):
        raise GGNError(f"--val-objects {n_val}: the data has {len(names)} objects; hold out fewer")
    held = set(np.random.default_rng(seed).choice(names, size=n_val, replace=False).tolist()) if n_val else set()
    train = {h: [p for p in pairs if p.object not in held] for h, pairs in data.pairs.items()}
    val = {h: [p for p in pairs if p.object in held] for h, pairs in data.pairs.items()}
    return train, {h: v for h, v in val.items() if v}
