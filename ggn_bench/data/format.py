"""The grasp dataset format: Parquet per (hand, object), plus a manifest.

Layout::

    <root>/manifest.json                       name, version, what made it (config, seed, ...),
                                               and ``files``: every shard's SHA-256 and row count
    <root>/grasps/<hand>/<object>.parquet      one file (shard) per (hand, object), GRASP_SCHEMA

One file per pair keeps loading memory-light (a trainer reads one object's grasps at a time)
and makes writers resumable: a pair whose file exists is done, and files are written
atomically. The columns ``hand``, ``object``, ``palm_pose`` and ``q`` are the same as in a
results run, so ``--method replay --opt path=<root>`` re-simulates a dataset.

Format 2 is sized to be committed (docs/data.md, "Training set v3, committed"): the per-grasp
figures (energy, displacement, penetration) are float32, files carry no pandas metadata (7 KB a
file in format 1), and each file names the dataset identity it was made under
(``IDENTITY_KEY``), so a shard of another config is recognised wherever it is copied. The grasp
itself (palm pose, joints) stays float64: a trial is chaotic, and a grasp rounded to float32 is
another grasp. Format 1 files still read; ``data merge`` writes them again as format 2.
"""

from __future__ import annotations

import hashlib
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

FORMAT_VERSION = 2
IDENTITY_KEY = b"ggn_bench.dataset_identity"  # Parquet key-value metadata of every shard

GRASP_SCHEMA = pa.schema(
    [
        ("hand", pa.string()),
        ("hand_hash", pa.string()),
        ("object", pa.string()),
        ("object_hash", pa.string()),
        ("source", pa.string()),  # "synth" | "import:cmap" | ...
        # the grasp itself stays float64: a replay is exact only from the bits that were simulated
        # (rounded to float32, 5 of 10 Shadow grasps on contactdb+light_bulb no longer hold; docs/data.md)
        ("palm_pose", pa.list_(pa.float64())),  # 7: xyz + wxyz, canonical palm frame in the object frame
        ("q", pa.list_(pa.float64())),  # actuated joints, radians, the hand's order
        ("energy", pa.float32()),  # total synthesis energy (NaN for imports)
        ("energy_terms", pa.string()),  # JSON {term: value}
        ("sim_success", pa.bool_()),  # protocol success when validated
        ("final_displacement_m", pa.float32()),
        ("penetration_mm", pa.float32()),
        ("contact_links", pa.int32()),
    ]
)


@dataclass(frozen=True)
class ShardEntry:
    """What the manifest records of one written shard (``files[<path relative to the root>]``)."""

    hand: str
    object: str
    rows: int
    sha256: str

    def to_dict(self) -> dict[str, Any]:
        return {"hand": self.hand, "object": self.object, "rows": self.rows, "sha256": self.sha256}


def encode_shard(rows: pd.DataFrame, identity: str | None, where: str) -> bytes:
    """One pair's rows as format-2 Parquet bytes (zstd, no pandas metadata)."""
    missing = [c for c in GRASP_SCHEMA.names if c not in rows.columns]
    if missing:
        raise GGNError(f"grasp rows for {where} lack columns: {', '.join(missing)}")
    if len(rows):
        table = pa.Table.from_pandas(rows[GRASP_SCHEMA.names], schema=GRASP_SCHEMA, preserve_index=False)
    else:  # a pair that gave up: an empty frame has no element types to convert
        table = GRASP_SCHEMA.empty_table()
    table = table.replace_schema_metadata({IDENTITY_KEY: identity.encode()} if identity else None)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd", compression_level=9)
    return sink.getvalue().to_pybytes()


def shard_identity(path: Path) -> str | None:
    """The dataset identity a shard was written under (None: format 1, or an import without one)."""
    meta = pq.read_schema(path).metadata or {}
    value = meta.get(IDENTITY_KEY)
    return value.decode() if value is not None else None


def bytes_sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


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
        """Every (hand, object) stored, read from the files (names are not reversible slugs); an
        empty file (a pair that gave up with no grasp) is named by its report in the manifest."""
        reported = {self.path(r["hand"], r["object"]): PairKey(r["hand"], r["object"])
                    for r in self.manifest().get("pairs", {}).values() if "hand" in r and "object" in r}
        out = []
        for f in sorted((self.root / "grasps").glob("*/*.parquet")):
            t = self._read_file(f, columns=["hand", "object"])
            if len(t):
                out.append(PairKey(str(t["hand"].iloc[0]), str(t["object"].iloc[0])))
            elif f in reported:
                out.append(reported[f])
        return out

    def relative(self, hand: str, obj: str) -> str:
        """A shard's key in the manifest's ``files``: its path below the root, with '/'."""
        return self.path(hand, obj).relative_to(self.root).as_posix()

    def write(self, hand: str, obj: str, rows: pd.DataFrame, identity: str | None = None) -> ShardEntry:
        """Write one pair's grasps atomically (replacing an older file of the pair); the caller
        records the returned entry in the manifest's ``files``."""
        data = encode_shard(rows, identity, f"{hand}/{obj}")
        atomic_write(self.path(hand, obj), data)
        return ShardEntry(hand, obj, len(rows), bytes_sha256(data))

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
        """A shard's rows in the current schema (a format-1 file is cast from float64)."""
        try:
            table = pq.read_table(path, columns=columns)
        except Exception as exc:  # pyarrow raises several types for damaged files
            raise GGNError(f"{path}: corrupt grasp file ({type(exc).__name__}: {exc})") from None
        want = pa.schema([GRASP_SCHEMA.field(c) for c in table.column_names if c in GRASP_SCHEMA.names])
        if want.names != table.column_names:
            extra = sorted(set(table.column_names) - set(GRASP_SCHEMA.names))
            raise GGNError(f"{path}: not a grasp file (unknown columns: {', '.join(extra)})")
        try:
            return table.cast(want).to_pandas()
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as exc:
            raise GGNError(f"{path}: grasp file with unexpected column types ({exc})") from None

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
