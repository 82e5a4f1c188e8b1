"""The training log (``log.jsonl``, one JSON record per line), the record of a window of steps,
and the summary every checkpoint carries; the same for every learned method."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ggn_bench.errors import GGNError

# per-step values a window adds up rather than averages
COUNTS = ("nan_dropped", "samples")


def append_record(path: Path, rec: dict) -> None:
    """Append one record; a torn last line (a kill during an earlier append) is cut off first,
    so the new record starts a line of its own."""
    path = Path(path)
    if path.is_file() and path.stat().st_size:
        with open(path, "rb+") as fh:
            fh.seek(-1, 2)
            if fh.read(1) != b"\n":
                fh.seek(0)
                _warn_torn(path)
                fh.truncate(fh.read().rfind(b"\n") + 1)
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(rec) + "\n")


def _warn_torn(path: Path) -> None:
    print(f"warning: {path}: dropped a torn last line (the process was killed while writing it)", file=sys.stderr)


def read_log(path: Path, merge_steps: bool = True) -> list[dict]:
    """The records; with ``merge_steps`` merged per step (training and validation of one step; a
    resumed run's re-logged steps keep their latest values).

    A torn last line (killed mid-append) is dropped with a warning; damage elsewhere is an
    error naming the file and line."""
    if not Path(path).is_file():
        return []
    lines = Path(path).read_bytes().decode("utf-8", errors="replace").splitlines()
    numbered = [(i, line) for i, line in enumerate(lines, 1) if line.strip()]
    rows = []
    for k, (i, line) in enumerate(numbered):
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            rec = None
        if not isinstance(rec, dict):
            if k == len(numbered) - 1:
                _warn_torn(Path(path))
                break
            raise GGNError(f"{path}:{i}: not a training log record (one JSON object per line)")
        rows.append(rec)
    if not merge_steps:
        return rows
    by_step: dict[int, dict] = {}
    for r in rows:
        by_step.setdefault(r["step"], {}).update(r)
    return [by_step[s] for s in sorted(by_step)]


def window_record(step: int, window: list[dict[str, float]]) -> dict[str, Any]:
    """One record for the steps of ``window``: the mean of each value the last step reported,
    counts summed, seconds per step and samples per second."""
    keys = [k for k in window[-1] if k not in COUNTS and k != "seconds"]
    rows = [w for w in window if all(k in w for k in keys)]
    seconds = sum(w["seconds"] for w in window)
    rec: dict[str, Any] = {"step": step, **{k: float(np.mean([w[k] for w in rows])) for k in keys}}
    if any("nan_dropped" in w for w in window):
        rec["nan_dropped"] = int(sum(w.get("nan_dropped", 0) for w in window))
    rec["s_per_step"] = round(seconds / len(window), 4)
    if any("samples" in w for w in window):
        rec["samples_per_s"] = round(sum(w.get("samples", 0) for w in window) / max(seconds, 1e-9), 2)
    return rec


def loss_summary(rows: list[dict], key: str = "total") -> dict[str, Any]:
    """First, first-10 % and last-10 % means of ``key`` over the training records, step time, NaN drops."""
    rows = [r for r in rows if key in r]
    if not rows:
        return {}
    k = max(1, len(rows) // 10)
    losses = [r[key] for r in rows]
    out = {"records": len(rows), "last_step": rows[-1]["step"], "first_loss": losses[0],
           "first_10pct_mean": float(np.mean(losses[:k])), "last_10pct_mean": float(np.mean(losses[-k:])),
           "min_loss": float(min(losses))}
    if all("s_per_step" in r for r in rows):
        out["median_s_per_step"] = float(np.median([r["s_per_step"] for r in rows]))
    if all("samples_per_s" in r for r in rows):
        out["median_samples_per_s"] = float(np.median([r["samples_per_s"] for r in rows]))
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
