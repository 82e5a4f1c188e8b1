"""The grasp dataset format: Parquet per (hand, object), plus a manifest.

Layout::

    <root>/manifest.json                       name, version, what made it (command, seed, ...)
    <root>/grasps/<hand>/<object>.parquet      one file per (hand, object), GRASP_SCHEMA

One file per pair keeps loading memory-light (a trainer reads one object's grasps at a time)
and makes writers resumable: a pair whose file exists is done, and files are written
atomically. The columns ``hand``, ``object``, ``palm_pose`` and ``q`` are the same as in a
results run, so ``--method replay --opt path=<root>`` re-simulates a dataset.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write
from ggn_bench.store import slug

FORMAT_VERSION = 1

GRASP_SCHEMA = pa.schema(
    [
        ("hand", pa.string()),
        ("hand_hash", pa.string()),
        ("object", pa.string()),
        ("object_hash", pa.string()),
        ("source", pa.string()),  # "synth" | "import:cmap" | ...
        ("palm_pose", pa.list_(pa.float64())),  # 7: xyz + wxyz, canonical palm frame in the object frame
        ("q", pa.list_(pa.float64())),  # actuated joints, radians, the hand's order
        ("energy", pa.float64()),  # total synthesis energy (NaN for imports)
        ("energy_terms", pa.string()),  # JSON {term: value}
        ("sim_success", pa.bool_()),  # protocol success when validated
        ("final_displacement_m", pa.float64()),
        ("penetration_mm", pa.float64()),
        ("contact_links", pa.int64()),
    ]
)


@dataclass(frozen=True)
class PairKey:
    hand: str
    object: str


class GraspDataset:
    """A folder of grasps keyed by (hand, object)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    # ---- manifest -----------------------------------------------------------------------------
    @property
    def manifest_path(self) -> Path:
        return self.root / "manifest.json"

    def manifest(self) -> dict[str, Any]:
        if not self.manifest_path.is_file():
            return {}
        try:
            return json.loads(self.manifest_path.read_text())
        except json.JSONDecodeError as exc:
            raise GGNError(f"{self.manifest_path}: corrupt dataset manifest ({exc})") from None

    def write_manifest(self, info: dict[str, Any]) -> None:
        doc = {"format_version": FORMAT_VERSION, **info}
        atomic_write(self.manifest_path, json.dumps(doc, indent=2, sort_keys=True).encode())

    # ---- pairs --------------------------------------------------------------------------------
    def path(self, hand: str, obj: str) -> Path:
        return self.root / "grasps" / slug(hand) / f"{slug(obj)}.parquet"

    def has(self, hand: str, obj: str) -> bool:
        return self.path(hand, obj).is_file()

    def pairs(self) -> list[PairKey]:
        """Every (hand, object) stored, read from the files (names are not reversible slugs)."""
        out = []
        for f in sorted((self.root / "grasps").glob("*/*.parquet")):
            t = self._read_file(f, columns=["hand", "object"])
            if len(t):
                out.append(PairKey(str(t["hand"].iloc[0]), str(t["object"].iloc[0])))
        return out

    def write(self, hand: str, obj: str, rows: pd.DataFrame) -> Path:
        """Write one pair's grasps atomically (replacing an older file of the pair)."""
        missing = [c for c in GRASP_SCHEMA.names if c not in rows.columns]
        if missing:
            raise GGNError(f"grasp rows for {hand}/{obj} lack columns: {', '.join(missing)}")
        table = pa.Table.from_pandas(rows[GRASP_SCHEMA.names], schema=GRASP_SCHEMA, preserve_index=False)
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink, compression="zstd")
        path = self.path(hand, obj)
        atomic_write(path, sink.getvalue().to_pybytes())
        return path

    def load(self, hand: str, obj: str, columns: list[str] | None = None) -> pd.DataFrame:
        path = self.path(hand, obj)
        if not path.is_file():
            raise GGNError(f"{self.root}: no grasps for hand '{hand}' on object '{obj}'")
        return self._read_file(path, columns)

    def load_all(self, hands: list[str] | None = None, columns: list[str] | None = None) -> pd.DataFrame:
        frames = [self.load(p.hand, p.object, columns) for p in self.pairs() if hands is None or p.hand in hands]
        if not frames:
            return GRASP_SCHEMA.empty_table().to_pandas()
        return pd.concat(frames, ignore_index=True)

    @staticmethod
    def _read_file(path: Path, columns: list[str] | None = None) -> pd.DataFrame:
        try:
            return pq.read_table(path, columns=columns, schema=GRASP_SCHEMA).to_pandas()
        except Exception as exc:  # pyarrow raises several types for damaged files
            raise GGNError(f"{path}: corrupt grasp file ({type(exc).__name__}: {exc})") from None

    def stats(self) -> pd.DataFrame:
        """Per (hand, object): count, validated share, mean penetration."""
        rows = []
        for p in self.pairs():
            df = self.load(p.hand, p.object, ["source", "sim_success", "penetration_mm"])
            rows.append({"hand": p.hand, "object": p.object, "grasps": len(df),
                         "source": ",".join(sorted(set(df["source"]))),
                         "sim_success_pct": 100.0 * df["sim_success"].mean() if len(df) else float("nan"),
                         "penetration_mm_mean": df["penetration_mm"].mean(),
                         "penetration_mm_max": df["penetration_mm"].max()})
        return pd.DataFrame(rows)
