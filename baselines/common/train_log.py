"""The training log of the baselines (``log.jsonl``, one JSON record per line) and its summary,
shared by the DRO-, TRO- and GenDexGrasp trainers."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np


def append_record(path: Path, rec: dict) -> None:
    with open(path, "a") as fh:
        fh.write(json.dumps(rec) + "\n")


def read_log(path: Path, merge_steps: bool = True) -> list[dict]:
    """The records; with ``merge_steps`` merged per step (training and validation of one step; a
    resumed run's re-logged steps keep their latest values)."""
    if not Path(path).is_file():
        return []
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    if not merge_steps:
        return rows
    by_step: dict[int, dict] = {}
    for r in rows:
        by_step.setdefault(r["step"], {}).update(r)
    return [by_step[s] for s in sorted(by_step)]


def loss_summary(rows: list[dict], key: str = "total") -> dict[str, Any]:
    """First, first-10 % and last-10 % means of ``key`` over the training records, step time, NaN drops."""
    rows = [r for r in rows if key in r]
    if not rows:
        return {}
    k = max(1, len(rows) // 10)
    losses = [r[key] for r in rows]
    out = {"records": len(rows), "last_step": rows[-1]["step"], "first_loss": losses[0],
           "first_10pct_mean": float(np.mean(losses[:k])), "last_10pct_mean": float(np.mean(losses[-k:])),
           "median_s_per_step": float(np.median([r["s_per_step"] for r in rows]))}
    if any("nan_dropped" in r for r in rows):
        out["nan_dropped"] = int(sum(r.get("nan_dropped", 0) for r in rows))
    return out


def validation_summary(rows: list[dict], key: str = "val_total", at: str = "step") -> dict[str, Any]:
    """Last and best held-out loss ``key`` and where (``at``: the record's step or epoch) the best was."""
    val = [r for r in rows if key in r]
    if not val:
        return {}
    best = min(val, key=lambda r: r[key])
    name = key.removeprefix("val_")
    name = "loss" if name == "total" else name
    return {f"last_val_{name}": val[-1][key], f"best_val_{name}": best[key], f"best_val_{at}": best[at]}
