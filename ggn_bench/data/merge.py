"""Merge synthesis shards (datasets made on other machines or by other runs) into one dataset.

A large set is made in shards: one ``ggn-bench data synth`` per machine or object range, each
into its own folder. A pair's grasps depend only on the config, the seed, the hand and the
object (``synth.py``), so shards made with the same config and seed merge into exactly the set
one run would have made. Every shard file is read and checked before anything is written, so
a damaged shard is refused with its file named and the target is left as it was.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ggn_bench.data.format import GraspDataset
from ggn_bench.data.runner import config_identity
from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write


@dataclass
class MergeSummary:
    out: Path
    pairs_added: int = 0
    pairs_present: int = 0  # already in the target with the same bytes
    grasps_added: int = 0
    shards: list[str] = field(default_factory=list)


def _shard_manifest(ds: GraspDataset) -> dict[str, Any]:
    m = ds.manifest()
    if not m or m.get("kind") != "synth":
        raise GGNError(f"{ds.manifest_path}: not a synthesis manifest (a shard is a `ggn-bench data synth` folder)")
    return m


def merge_datasets(shards: list[Path], out: Path) -> MergeSummary:
    """Copy every pair of ``shards`` into ``out`` (created or extended); refuse on any conflict."""
    target = GraspDataset(out)
    base = target.manifest() or None
    info: dict[str, Any] | None = dict(base) if base else None
    plan: list[tuple[Path, Path, str]] = []  # (source file, target file, pair key)
    reports: dict[str, dict] = {}
    summary = MergeSummary(Path(out))
    for root in sorted(Path(s) for s in shards):
        ds = GraspDataset(root)
        m = _shard_manifest(ds)
        if info is None:
            info = {k: v for k, v in m.items() if k not in ("pairs", "format_version")}
            info.update(name=Path(out).name, pairs={}, shards=[])
        elif config_identity(info["config"]) != config_identity(m["config"]) or info.get("seed") != m.get("seed"):
            raise GGNError(f"{ds.manifest_path}: made with another synthesis config or seed than the shards "
                           "before it (or the target); the shards of one set share both")
        for pair in ds.pairs():  # reads every file: a damaged one raises here, naming it
            key = f"{pair.hand}/{pair.object}"
            src = ds.path(pair.hand, pair.object)
            ds.load(pair.hand, pair.object)  # the whole file, not only two columns
            dst = target.path(pair.hand, pair.object)
            earlier = next((p for p in plan if p[2] == key), None)
            if earlier is not None and earlier[0].read_bytes() != src.read_bytes():
                raise GGNError(f"{src}: pair {key} is also in {earlier[0]} with other grasps; shards must not overlap")
            if dst.is_file() and dst.read_bytes() != src.read_bytes():
                raise GGNError(f"{src}: pair {key} is already in {out} with other grasps")
            if earlier is None:
                plan.append((src, dst, key))
            if key in m.get("pairs", {}):
                reports[key] = m["pairs"][key]
        info["hands"] = sorted(set(info.get("hands", [])) | set(m.get("hands", [])))
        info["objects"] = sorted(set(info.get("objects", [])) | set(m.get("objects", [])))
        info["shards"] = [*info.get("shards", []), str(root)]
        summary.shards.append(str(root))
    if info is None:
        raise GGNError("no shards to merge")
    for src, dst, _key in plan:  # everything checked: now write
        if dst.is_file():
            summary.pairs_present += 1
            continue
        atomic_write(dst, src.read_bytes())
        summary.pairs_added += 1
        summary.grasps_added += len(GraspDataset._read_file(dst, ["hand"]))
    info["pairs"] = {**info.get("pairs", {}), **reports}
    info["pairs"] = dict(sorted(info["pairs"].items()))
    target.write_manifest(json.loads(json.dumps(info)))
    return summary
