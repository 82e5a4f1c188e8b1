"""``ggn-bench metrics RUN``: the grasp metrics of a run's stored grasps, without re-simulating.

For each chunk whose rows have no metrics, the grasps are read back (palm pose and joints),
posed on the run's hand and object, and their metrics written as the chunk's metrics sidecar
(``store.py``): atomically, beside the chunks, which are never rewritten. A chunk that already
has them, in its rows or in a readable sidecar, is skipped, so an interrupted call resumes
where it stopped; a damaged sidecar is computed again. The run's writer lock is held
throughout, so a ``run`` still writing to it is never raced.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ggn_bench.errors import GGNError
from ggn_bench.metrics.columns import missing_metrics
from ggn_bench.store import (
    METRICS_SCHEMA,
    Run,
    RunMeta,
    chunk_files,
    load_meta,
    read_chunk,
    read_sidecar,
    sidecar_path,
)


@dataclass
class BackfillSummary:
    """What one ``ggn-bench metrics`` call did to a run."""

    run_dir: Path
    chunks: int = 0
    written: int = 0  # sidecars written
    present: int = 0  # chunks that had their metrics already (rows or sidecar)
    grasps: int = 0  # grasps whose metrics were computed
    redone: list[Path] = field(default_factory=list)  # damaged sidecars computed again

    def line(self) -> str:
        done = f"{self.written} chunks ({self.grasps} grasps) computed, {self.present} had them"
        return f"{self.run_dir}: metrics of {self.chunks} chunks: {done}"


Progress = Callable[[dict[str, Any]], None]


def backfill_run(run_dir: Path, progress: Progress | None = None, hand_source: Path | None = None) -> BackfillSummary:
    """Write the missing metrics sidecars of one run; ``progress`` gets one event per chunk.

    ``hand_source``: the folder of the run's ``--hand-source`` hands where it is elsewhere here
    (default: the path the run recorded)."""
    run_dir = Path(run_dir)
    meta = load_meta(run_dir)
    friction = _friction(meta, run_dir)
    hand_source = _hand_source(meta, run_dir, hand_source)
    summary = BackfillSummary(run_dir)
    run = Run(run_dir, meta)
    run.lock()
    try:
        pairs = _Pairs(meta, hand_source, friction)
        for chunk in chunk_files(run_dir):
            summary.chunks += 1
            _backfill_chunk(run, chunk, pairs, summary)
            (progress or (lambda e: None))({"event": "chunk", "chunk": str(chunk), "done": summary.chunks})
    finally:
        run.close()
    return summary


def _backfill_chunk(run: Run, chunk: Path, pairs: _Pairs, summary: BackfillSummary) -> None:
    rows = read_chunk(chunk)
    need = rows["metrics_version"].isna().to_numpy()
    if not need.any() or _sidecar_covers(chunk, rows, need, summary):
        summary.present += 1
        return
    hand_name, obj_name = str(rows["hand"].iloc[0]), str(rows["object"].iloc[0])
    evaluator = pairs.evaluator(chunk, rows)
    pose, q, posed = _grasps(rows, evaluator.hand.dof)
    values = [missing_metrics() for _ in range(len(rows))]
    todo = np.flatnonzero(need & posed)
    if len(todo):
        from ggn_bench.metrics.evaluate import root_poses_from_palm

        computed = evaluator.evaluate(q[todo], root_poses_from_palm(evaluator.hand, pose[todo]))
        for i, m in zip(todo, computed, strict=True):
            values[i] = dataclasses.asdict(m)
    frame = pd.DataFrame.from_records(values, columns=METRICS_SCHEMA.names[1:])
    frame.insert(0, "grasp_index", rows["grasp_index"].to_numpy())
    run.write_metrics(hand_name, obj_name, frame)
    summary.written += 1
    summary.grasps += len(todo)


def _sidecar_covers(chunk: Path, rows: pd.DataFrame, need: np.ndarray, summary: BackfillSummary) -> bool:
    """A readable sidecar of the chunk's grasps that holds every metric the rows lack."""
    try:
        side = read_sidecar(chunk)
    except GGNError:
        summary.redone.append(sidecar_path(chunk))
        return False
    if side is None or sorted(side["grasp_index"]) != sorted(rows["grasp_index"]):
        return False
    have = side.set_index("grasp_index")["metrics_version"].notna()
    wanted = rows.loc[need, "grasp_index"]
    posed = _grasps(rows, None)[2][need]
    return bool(have.loc[wanted[posed]].all())


def _grasps(rows: pd.DataFrame, dof: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Palm poses (n, 7), joints (n, dof) and whether each row holds a grasp that can be posed
    (the right lengths, finite, a non-zero quaternion); ``dof=None``: any joint count."""
    n = len(rows)
    pose, posed = np.full((n, 7), np.nan), np.zeros(n, dtype=bool)
    lengths = {len(v) for v in rows["q"] if v is not None}
    width = dof if dof is not None else (max(lengths) if lengths else 0)
    q = np.full((n, width), np.nan)
    for i, (p, j) in enumerate(zip(rows["palm_pose"], rows["q"], strict=True)):
        p = np.asarray(p if p is not None else [], dtype=float)
        j = np.asarray(j if j is not None else [], dtype=float)
        if p.shape == (7,) and j.shape == (width,) and np.isfinite(p).all() and np.isfinite(j).all() \
                and np.linalg.norm(p[3:]) > 1e-6:
            pose[i], q[i], posed[i] = p, j, True
    return pose, q, posed


class _Pairs:
    """The run's hands (one load per hand) and the evaluator of each chunk's pair."""

    def __init__(self, meta: RunMeta, hand_source: Path | None, friction: float) -> None:
        self.meta, self.hand_source, self.friction = meta, hand_source, friction
        self._hands: dict[str, Any] = {}

    def evaluator(self, chunk: Path, rows: pd.DataFrame):
        from ggn_bench.hands import load_hand
        from ggn_bench.metrics.evaluate import GraspMetricsEvaluator
        from ggn_bench.objects import load_object, object_args

        hand_name, obj_name = str(rows["hand"].iloc[0]), str(rows["object"].iloc[0])
        try:
            if hand_name not in self._hands:
                self._hands[hand_name] = load_hand(hand_name, self.hand_source)
            hand = self._hands[hand_name]
            obj = load_object(obj_name, **object_args(self.meta.object_preset, self.meta.object_scale, obj_name))
        except GGNError as exc:
            raise GGNError(f"{chunk}: {exc}") from None
        _same(chunk, "hand", hand_name, rows["hand_hash"], hand.spec.content_hash())
        _same(chunk, "object", obj_name, rows["object_hash"], obj.asset_hash)
        return GraspMetricsEvaluator(hand, obj, self.friction)


def _same(chunk: Path, what: str, name: str, stored: pd.Series, now: str) -> None:
    """Refuse a hand or object that changed since the run: the metrics would describe another one."""
    recorded = sorted(set(stored.dropna().astype(str)) - {now})
    if recorded:
        raise GGNError(f"{chunk}: the run's {what} '{name}' had hash {recorded[0]}, the one here has {now}: its "
                       f"metrics would describe another {what}; use the {what} the run was made with")


def _friction(meta: RunMeta, run_dir: Path) -> float:
    value = meta.protocol.get("friction")
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise GGNError(f"{run_dir / 'meta.json'}: the protocol records no friction coefficient (got {value!r}); "
                       f"the force-closure metrics need it")
    return float(value)


def _hand_source(meta: RunMeta, run_dir: Path, given: Path | None) -> Path | None:
    """The folder of the run's hands: ``given``, else the recorded one (None: the shipped hands).
    A changed hand is caught per chunk by its hash."""
    if given is None and meta.hand_source is None:
        return None
    source = Path(given if given is not None else meta.hand_source)
    if not source.is_dir():
        where = "--hand-source" if given is not None else f"{run_dir / 'meta.json'}: the run's --hand-source"
        raise GGNError(f"{where} {source}: not a folder here; the metrics need the hands the run was made with")
    return source
