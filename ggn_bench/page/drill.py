"""Drill-downs: one per (method, hand, object), with why its trials failed and drawings of them.

The drawings are ``ggn-bench render``'s views (the hand's collision geometry posed on the
object, two sides of the palm, green success / red failure), re-encoded as a scaled JPEG so
that dozens of them keep the page a few MB.
"""

from __future__ import annotations

import hashlib
import io
import math
import tempfile
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import pandas as pd
from PIL import Image

from ggn_bench.errors import GGNError
from ggn_bench.page.assets import Assets, grasp_poses, hash_warnings
from ggn_bench.render.cli import Outcome, figure_title, picture_title, select_trials
from ggn_bench.render.draw import GraspPicture, render_grasps
from ggn_bench.report.frame import success_flags
from ggn_bench.store import RunMeta

JPEG_SCALE = 0.6  # of render's 110 dpi: legible, about 40 kB a drawing of two grasps
JPEG_QUALITY = 80
MOST_TRIALS_LISTED = 20


@dataclass(frozen=True)
class Drill:
    """What a drill-down shows; ``image`` is a JPEG, or None with ``image_note`` saying why."""

    anchor: str
    label: str
    hand: str
    object: str
    run: str  # folder of the run
    successes: int
    trials: int
    reasons: list[tuple[str, int]]
    failed: pd.DataFrame  # grasp_index, moved_cm, penetration_mm, contact_links, reason
    image: bytes | None = None
    image_note: str = ""
    notes: list[str] = field(default_factory=list)


def drill_anchor(label: str, hand: str, obj: str) -> str:
    """A stable HTML id for a (label, hand, object): labels and object names hold any character."""
    return "d" + hashlib.sha1(f"{label}\0{hand}\0{obj}".encode()).hexdigest()[:10]


def failure_reason(row: pd.Series, threshold_m: float | None) -> str:
    """Why one trial failed, in the protocol's terms (None-safe for trials that never ran)."""
    if isinstance(row["failure"], str):
        text = row["failure"].strip()
        return (text.splitlines()[0] if text else "(empty)")[:120]
    if row["contact_links"] == 0:
        return "no hand link touches the object after the squeeze"
    moved = row["final_displacement_m"]
    limit = f" ({100 * threshold_m:g} cm)" if threshold_m else ""
    if not math.isfinite(moved) or threshold_m is None or moved > threshold_m:
        return f"the object moved more than the threshold{limit} under the perturbation"
    return "unsuccessful by the protocol (within the displacement threshold)"


def make_drill(rows: pd.DataFrame, ok: pd.Series, label: str, run: str, meta: RunMeta | None) -> Drill:
    """The drill-down of one (label, hand, object) from its trial rows and success flags
    (``meta``: their run's, None when the rows name no run folder here)."""
    hand, obj = str(rows["hand"].iloc[0]), str(rows["object"].iloc[0])
    threshold = meta.protocol.get("threshold_m") if meta is not None else None
    lost = rows[~ok.to_numpy()]
    reasons = [failure_reason(r, threshold) for _, r in lost.iterrows()]
    failed = pd.DataFrame({
        "grasp": lost["grasp_index"].astype(int).to_numpy(),
        "moved (cm)": (100 * lost["final_displacement_m"]).round(2).to_numpy(),
        "penetration (mm)": lost["penetration_mm"].round(2).to_numpy(),
        "links touching": lost["contact_links"].to_numpy(),
        "reason": reasons,
    }).sort_values("grasp", kind="stable").head(MOST_TRIALS_LISTED)
    return Drill(drill_anchor(label, hand, obj), label, hand, obj, run, int(ok.sum()), len(rows),
                 Counter(reasons).most_common(), failed)


def draw(drill: Drill, rows: pd.DataFrame, meta: RunMeta | None, assets: Assets, count: int) -> Drill:
    """``drill`` with the drawing of up to ``count`` trials (successes and failures, half each)."""
    if meta is None:
        return _note(drill, f"not drawn: {unknown_run(drill.run)}")
    try:
        chosen = select_trials(rows, Outcome.both, None, count)
        if chosen.empty:
            return _note(drill, "no trial ran, so none can be drawn")
        model = assets.hand(drill.hand, meta)
        obj = assets.object(drill.object, meta)
        q, root = grasp_poses(chosen, model)
        flags = [bool(f) for f in success_flags(chosen)]
        pictures = [GraspPicture(qi, Ti, picture_title(row, ok), ok)
                    for (_, row), qi, Ti, ok in zip(chosen.iterrows(), q, root, flags, strict=True)]
        with tempfile.TemporaryDirectory() as tmp:
            png = render_grasps(model, obj.mesh, pictures, Path(tmp) / "grasps.png",
                                title=figure_title(meta, drill.hand, drill.object))
            image = to_jpeg(png)
    except GGNError as exc:
        return _note(drill, f"not drawn: {exc}")
    return replace(drill, image=image, notes=[*drill.notes, *hash_warnings(rows, model, obj)])


def meta_of(folder: object, metas: Mapping[str, RunMeta]) -> RunMeta | None:
    """The metadata of a trial's run folder; None for a row that names no run folder here
    (its ``folder`` is NaN: see ``build.page_trials``)."""
    return metas[folder] if isinstance(folder, str) else None


def unknown_run(run_id: str) -> str:
    """Why trials whose run is not here cannot be drawn (the hand source and preset are its meta's)."""
    return (f"its rows name run '{run_id}', which is neither a run folder here nor the id of one's meta.json "
            "(renamed, and meta.json edited after the run?), so how its hands and objects were built is unknown")


def _note(drill: Drill, note: str) -> Drill:
    return replace(drill, image_note=note)


def to_jpeg(png: Path, scale: float = JPEG_SCALE, quality: int = JPEG_QUALITY) -> bytes:
    """The PNG scaled by ``scale`` as JPEG bytes (deterministic for the same PNG)."""
    with Image.open(png) as im:
        rgb = im.convert("RGB")
    size = (max(1, round(rgb.width * scale)), max(1, round(rgb.height * scale)))
    buf = io.BytesIO()
    rgb.resize(size, Image.Resampling.LANCZOS).save(buf, format="JPEG", quality=quality, optimize=True)
    return buf.getvalue()
