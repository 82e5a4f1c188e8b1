"""Synthesis over a grid of (hand, object) pairs: worker processes, resume, manifest.

Each pair is one job (``synthesize_pair``) in a worker process with one torch thread; the
parent writes the pair's Parquet file atomically when it finishes, so a killed run keeps every
finished pair and a rerun of the same command skips them. A pair that ran out of rounds is
written too (with the grasps it has, possibly none) so that a resume does not retry it;
``manifest.json`` holds the config and one report per pair.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import pandas as pd

from ggn_bench.bench.events import send_event
from ggn_bench.bench.grid import check_executor, make_executor
from ggn_bench.bench.provenance import git_commit, package_versions
from ggn_bench.data.format import GraspDataset
from ggn_bench.data.synth import PairReport, SynthConfig, synthesize_pair
from ggn_bench.errors import GGNError
from ggn_bench.fileio import folder_lock


@dataclass(frozen=True)
class SynthJob:
    """What ``ggn-bench data synth`` was asked to do."""

    hands: tuple[str, ...]
    objects: tuple[str, ...]
    out: Path
    config: SynthConfig = dataclasses.field(default_factory=SynthConfig)
    seed: int = 0
    workers: int = 1
    hand_source: Path | None = None
    object_preset: str = "fast"
    executor: str = "process"  # or "ray" (bench.ray_executor); the files are the same either way
    ray_address: str | None = None  # a Ray cluster (--executor ray); None: a local Ray instance


@dataclass
class SynthSummary:
    out: Path
    pairs_total: int
    pairs_done_before: int
    reports: list[PairReport] = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    interrupted: bool = False

    @property
    def candidates(self) -> int:
        return sum(r.candidates for r in self.reports)

    @property
    def kept(self) -> int:
        return sum(r.kept for r in self.reports)


def _pair_job(hand_name: str, obj_name: str, cfg: SynthConfig, seed: int, hand_source: str | None,
              preset: str) -> tuple[pd.DataFrame, PairReport]:
    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object

    hand = load_hand(hand_name, Path(hand_source) if hand_source else None)
    obj = load_object(obj_name, preset=preset)
    return synthesize_pair(hand, obj, cfg, seed, send_event)


# ---- parent side ------------------------------------------------------------------------------
# How many grasps a pair wants is not how they are made: one dataset may hold 100 per pair on
# some objects and 30 on others (each pair's report records its own ``wanted``).
QUANTITY_KEYS = ("per_object", "max_rounds")
# Protocol fields that decide how a trial is run, never its outcome (sim/early_exit.py)
EXECUTION_KEYS = ("early_exit",)


def config_identity(config: dict[str, Any]) -> dict[str, Any]:
    """What must match for two runs to write into one dataset: the config as read back, without quantities."""
    try:
        config = json.loads(json.dumps(SynthConfig.from_dict(config).to_dict()))
    except TypeError:  # a field this version does not know: certainly another config
        pass
    out = {k: v for k, v in config.items() if k not in QUANTITY_KEYS}
    if isinstance(out.get("protocol"), dict):  # the exact early exit changes no stored grasp: only
        out["protocol"] = {k: v for k, v in out["protocol"].items() if k not in EXECUTION_KEYS}  # successes are kept
    return out


# What else decides a pair's grasps besides the config (synth.py): a dataset is one value of each
IDENTITY_FIELDS = ("seed", "object_preset", "hand_source")


def dataset_identity(manifest: dict[str, Any]) -> str:
    """A short hash of what decides every grasp of a synthesized dataset: the config without
    quantities, the seed, the object preset and the hand source. Shards that share it merge
    into exactly the set one run would have made; each shard file records it (format.IDENTITY_KEY)."""
    doc = {"config": config_identity(manifest.get("config") or {}),
           **{k: manifest.get(k, "fast" if k == "object_preset" else None) for k in IDENTITY_FIELDS}}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def identity_difference(a: dict[str, Any], b: dict[str, Any]) -> str | None:
    """The first of config, seed, object preset and hand source that differs between two
    synthesis manifests, as words for an error message (None: the same identity)."""
    if config_identity(a.get("config") or {}) != config_identity(b.get("config") or {}):
        return "another synthesis config"
    for key in IDENTITY_FIELDS:
        va, vb = (m.get(key, "fast" if key == "object_preset" else None) for m in (a, b))
        if va != vb:
            return f"another {key.replace('_', ' ')} ({vb!r}, not {va!r})"
    return None


def _manifest_info(job: SynthJob, ds: GraspDataset) -> dict[str, Any]:
    old = ds.manifest()
    config = json.loads(json.dumps(job.config.to_dict()))  # as it reads back (tuples -> lists)
    new = {"config": config, "seed": job.seed, "object_preset": job.object_preset,
           "hand_source": str(job.hand_source) if job.hand_source else None}
    # read the old config through SynthConfig, so that a field added later at its default matches
    if old.get("config") and (why := identity_difference(old, new)):
        raise GGNError(f"{ds.manifest_path}: this dataset was made with {why} than asked for now; "
                       "use a new --out folder (or delete it) to change settings")
    info = {
        "name": job.out.name,
        "kind": "synth",
        "config": config,
        "seed": job.seed,
        "hands": sorted(set(old.get("hands", [])) | set(job.hands)),
        "objects": sorted(set(old.get("objects", [])) | set(job.objects)),
        "object_preset": job.object_preset,
        "hand_source": str(job.hand_source) if job.hand_source else None,
        "packages": package_versions(),
        "git_commit": git_commit(),
        "created": old.get("created") or datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "pairs": dict(old.get("pairs", {})),
        "files": dict(old.get("files", {})),
    }
    info["identity"] = dataset_identity(info)
    return info


def run_synthesis(job: SynthJob, progress: Callable[[dict], None] | None = None) -> SynthSummary:
    """Synthesize every pair of ``job`` not yet in ``job.out``; returns what was done."""
    if job.config.per_object < 1:
        raise GGNError(f"--per-object must be at least 1, got {job.config.per_object}")
    check_executor(job.executor, job.ray_address)
    busy = ("another ggn-bench data synth (pid {pid}) is writing to this dataset; "
            "wait for it to finish (or stop it), then rerun to resume")
    with folder_lock(job.out, busy):  # two writers would both do every pair
        ds = GraspDataset(job.out)
        info = _manifest_info(job, ds)
        # object-major: a run stopped early has every hand on the objects it reached
        pairs = [(h, o) for o in job.objects for h in job.hands]
        todo = [(h, o) for h, o in pairs if not ds.has(h, o)]
        summary = SynthSummary(job.out, len(pairs), len(pairs) - len(todo))
        emit = progress or (lambda event: None)
        ds.write_manifest(info)
        emit({"event": "start", "pairs": len(pairs), "todo": len(todo), "per_object": job.config.per_object})
        t0 = time.perf_counter()

        def finish(hand: str, obj: str, fut: Future) -> None:
            rows, report = fut.result()
            entry = ds.write(hand, obj, rows, info["identity"])
            summary.reports.append(report)
            info["pairs"][f"{hand}/{obj}"] = dataclasses.asdict(report)
            info["files"][ds.relative(hand, obj)] = entry.to_dict()
            ds.write_manifest(info)  # after the file: a shard in the manifest is always complete
            emit({"event": "pair", **dataclasses.asdict(report)})

        src = str(job.hand_source) if job.hand_source else None
        queued = iter(todo)
        pending: list[tuple[str, str, Future]] = []
        with make_executor(job.executor, job.workers, emit, one_thread_inline=True, address=job.ray_address) as pool:
            while True:
                # keep every worker busy, but queue no more: a kill loses only pairs in flight
                while len(pending) < pool.workers and (nxt := next(queued, None)) is not None:
                    h, o = nxt
                    pending.append((h, o, pool.submit(_pair_job, h, o, job.config, job.seed, src, job.object_preset)))
                if not pending:
                    break
                pool.drain()
                done = [p for p in pending if p[2].done()]
                for p in done:
                    finish(*p)
                    pending.remove(p)
                if not done:
                    time.sleep(0.2)
        summary.interrupted = pool.interrupted
        summary.seconds = time.perf_counter() - t0
        emit({"event": "end", "seconds": summary.seconds, "interrupted": summary.interrupted})
        return summary
