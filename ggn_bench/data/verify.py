"""``ggn-bench data verify``: every shard of a dataset checked against its manifest.

A committed training set is only as good as the bytes that reach the next machine. Each shard
is checked for: presence, its SHA-256 and row count as the manifest recorded them, the
current schema, the pair it claims (every row's hand and object), and the dataset identity
it was written under (``format.IDENTITY_KEY``: a shard copied in from a set made with another
config, seed, preset or hand source is named as such, even with a rewritten manifest entry).
Files on disk that the manifest does not list, and pair reports without a shard, are problems
too. Nothing is written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pyarrow.parquet as pq

from ggn_bench.data.format import FORMAT_VERSION, GRASP_SCHEMA, GraspDataset, shard_identity
from ggn_bench.data.runner import dataset_identity
from ggn_bench.errors import GGNError
from ggn_bench.fileio import file_sha256


@dataclass(frozen=True)
class Problem:
    path: Path
    what: str

    def __str__(self) -> str:
        return f"{self.path}: {self.what}"


@dataclass
class VerifyReport:
    root: Path
    shards: int
    rows: int
    problems: list[Problem]

    @property
    def ok(self) -> bool:
        return not self.problems


def _check_shard(ds: GraspDataset, rel: str, entry: dict, identity: str | None) -> list[str]:
    path = ds.root / rel
    if not path.is_file():
        return ["missing (listed in the manifest)"]
    problems = []
    if file_sha256(path) != entry.get("sha256"):
        problems.append(f"damaged: SHA-256 {file_sha256(path)[:12]}... is not the manifest's "
                        f"{str(entry.get('sha256'))[:12]}...")
    try:
        schema = pq.read_schema(path)
    except Exception as exc:  # pyarrow raises several types for damaged files
        return [*problems, f"not readable as Parquet ({type(exc).__name__}: {exc})"]
    if not schema.remove_metadata().equals(GRASP_SCHEMA):
        problems.append("schema differs from the grasp format "
                        f"{FORMAT_VERSION} (columns: {', '.join(f'{f.name}:{f.type}' for f in schema)})")
    if identity is not None and shard_identity(path) != identity:
        problems.append(f"written under dataset identity {shard_identity(path)!r}, not this set's {identity!r} "
                        "(a shard of another config, seed, preset or hand source)")
    try:
        rows = GraspDataset._read_file(path, ["hand", "object"])
    except GGNError as exc:
        return [*problems, str(exc).removeprefix(f"{path}: ")]
    if len(rows) != entry.get("rows"):
        problems.append(f"{len(rows)} rows, the manifest says {entry.get('rows')}")
    wrong = rows[(rows["hand"] != entry.get("hand")) | (rows["object"] != entry.get("object"))]
    if len(wrong):
        problems.append(f"{len(wrong)} rows are not of {entry.get('hand')}/{entry.get('object')} "
                        f"(first: {wrong['hand'].iloc[0]}/{wrong['object'].iloc[0]})")
    if ds.relative(str(entry.get("hand")), str(entry.get("object"))) != rel:
        problems.append(f"listed for {entry.get('hand')}/{entry.get('object')}, whose shard is "
                        f"{ds.relative(str(entry.get('hand')), str(entry.get('object')))}")
    return problems


def verify_dataset(root: Path) -> VerifyReport:
    """Every problem of the dataset at ``root`` (an empty list: it is exactly what its manifest says)."""
    ds = GraspDataset(root)
    if not ds.manifest_path.is_file():
        raise GGNError(f"{ds.manifest_path}: no dataset manifest (is {root} a grasp dataset?)")
    manifest = ds.manifest()
    if manifest.get("format_version") != FORMAT_VERSION or "files" not in manifest:
        raise GGNError(f"{ds.manifest_path}: dataset format {manifest.get('format_version')} records no shard hashes; "
                       f"`ggn-bench data merge {root} --out NEW` writes it as format {FORMAT_VERSION}")
    identity = manifest.get("identity")
    problems: list[Problem] = []
    if manifest.get("kind") == "synth" and identity != dataset_identity(manifest):
        problems.append(Problem(ds.manifest_path, f"identity {identity!r} does not follow from its config "
                                                  f"(expected {dataset_identity(manifest)!r})"))
    files: dict[str, dict] = manifest["files"]
    total = 0
    for rel, entry in sorted(files.items()):
        problems += [Problem(root / rel, p) for p in _check_shard(ds, rel, entry, identity)]
        total += int(entry.get("rows") or 0)
    for f in sorted((ds.root / "grasps").glob("*/*.parquet")):
        if f.relative_to(ds.root).as_posix() not in files:
            problems.append(Problem(f, "not listed in the manifest (a stray or half-recorded shard)"))
    for key, report in sorted(manifest.get("pairs", {}).items()):
        rel = ds.relative(report.get("hand", ""), report.get("object", ""))
        if rel not in files:
            problems.append(Problem(ds.manifest_path, f"pair {key} has a synthesis report but no shard ({rel})"))
        elif files[rel].get("rows") != report.get("kept"):
            problems.append(Problem(root / rel, f"{files[rel].get('rows')} rows, "
                                                f"but its report kept {report.get('kept')}"))
    return VerifyReport(Path(root), len(files), total, problems)
