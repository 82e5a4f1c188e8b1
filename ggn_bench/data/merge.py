"""Merge synthesis shards (datasets made on other machines or by other runs) into one dataset.

A large set is made in shards: one ``ggn-bench data synth`` per machine or object range, each
into its own folder. A pair's grasps depend only on the config, the seed, the object preset,
the hand source, the hand and the object (``synth.py``), so shards that share all of them
(``runner.dataset_identity``) merge into exactly the set one run would have made; a shard that
differs in any is refused, naming what differs. Every shard file is read and checked before
anything is written, so a damaged shard is refused with its file named and the target is left
as it was. Pairs are compared by content, not bytes, and written in the current format with
the target's identity (a format-1 shard is upgraded on the way).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from ggn_bench.data.format import GRASP_SCHEMA, GraspDataset, encode_shard
from ggn_bench.data.runner import dataset_identity, identity_difference
from ggn_bench.errors import GGNError


@dataclass
class MergeSummary:
    out: Path
    pairs_added: int = 0
    pairs_present: int = 0  # already in the target with the same grasps
    grasps_added: int = 0
    shards: list[str] = field(default_factory=list)


def _shard_manifest(ds: GraspDataset) -> dict[str, Any]:
    m = ds.manifest()
    if not m or m.get("kind") != "synth":
        raise GGNError(f"{ds.manifest_path}: not a synthesis manifest (a shard is a `ggn-bench data synth` folder)")
    return m


def _same_grasps(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    """Equal rows in the current schema (float32), whatever format each was stored in."""
    return encode_shard(a, None, "a") == encode_shard(b, None, "b")


def merge_datasets(shards: list[Path], out: Path) -> MergeSummary:
    """Copy every pair of ``shards`` into ``out`` (created or extended); refuse on any conflict."""
    target = GraspDataset(out)
    base = target.manifest() or None
    info: dict[str, Any] | None = dict(base) if base else None
    plan: dict[str, tuple[Path, pd.DataFrame]] = {}  # pair key -> (source file, rows)
    reports: dict[str, dict] = {}
    summary = MergeSummary(Path(out))
    for root in sorted(Path(s) for s in shards):
        ds = GraspDataset(root)
        m = _shard_manifest(ds)
        if info is None:
            info = {k: v for k, v in m.items() if k not in ("pairs", "files", "format_version")}
            info.update(name=Path(out).name, pairs={}, files={}, shards=[])
        elif why := identity_difference(info, m):
            raise GGNError(f"{ds.manifest_path}: made with {why} than the shards before it (or the target); "
                           "the shards of one set share config, seed, object preset and hand source")
        for pair in ds.pairs():  # reads every file: a damaged one raises here, naming it
            key = f"{pair.hand}/{pair.object}"
            src = ds.path(pair.hand, pair.object)
            rows = ds.load(pair.hand, pair.object)  # the whole file, not only two columns
            if key in plan and not _same_grasps(plan[key][1], rows):
                raise GGNError(f"{src}: pair {key} is also in {plan[key][0]} with other grasps; "
                               "shards must not overlap")
            if target.has(pair.hand, pair.object) and not _same_grasps(target.load(pair.hand, pair.object), rows):
                raise GGNError(f"{src}: pair {key} is already in {out} with other grasps")
            plan.setdefault(key, (src, rows))
            if key in m.get("pairs", {}):
                reports[key] = m["pairs"][key]
        info["hands"] = sorted(set(info.get("hands", [])) | set(m.get("hands", [])))
        info["objects"] = sorted(set(info.get("objects", [])) | set(m.get("objects", [])))
        info["shards"] = [*info.get("shards", []), str(root)]
        summary.shards.append(str(root))
    if info is None:
        raise GGNError("no shards to merge")
    info["identity"] = dataset_identity(info)
    files = dict(info.get("files", {}))
    for key, (_src, rows) in sorted(plan.items()):  # everything checked: now write
        hand, obj = key.split("/", 1)
        if target.has(hand, obj) and target.relative(hand, obj) in files:
            summary.pairs_present += 1
            continue
        entry = target.write(hand, obj, rows[GRASP_SCHEMA.names], info["identity"])
        files[target.relative(hand, obj)] = entry.to_dict()
        summary.pairs_added += 1
        summary.grasps_added += entry.rows
    info["files"] = dict(sorted(files.items()))
    info["pairs"] = dict(sorted({**info.get("pairs", {}), **reports}.items()))
    target.write_manifest(json.loads(json.dumps(info)))
    return summary
