"""``ggn-bench render``: draw grasps of a results run (hand posed on the object) to a PNG."""

from __future__ import annotations

import enum
import math
from pathlib import Path
from typing import Annotated

import numpy as np
import pandas as pd
import typer
from rich.console import Console

from ggn_bench.errors import GGNError
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.ranges import STEPS, Range, number_option
from ggn_bench.render.draw import GraspPicture, render_grasps
from ggn_bench.report.frame import success_flags
from ggn_bench.report.labels import method_label
from ggn_bench.store import RunMeta, find_run, load_meta, read_chunks

console = Console(stderr=True, highlight=False, soft_wrap=True)


class Outcome(str, enum.Enum):
    any = "any"
    success = "success"
    failure = "failure"
    both = "both"  # successes and failures, half each (as far as there are)


def select_trials(rows: pd.DataFrame, outcome: Outcome, indices: list[int] | None, count: int) -> pd.DataFrame:
    """The trials to draw: the given grasp indices, else the first ``count`` with ``outcome``.

    Trials that could not be run (a failure reason, no grasp) are never drawn."""
    rows = rows[rows["failure"].isna()].sort_values("grasp_index")
    if indices:
        missing = sorted(set(indices) - set(rows["grasp_index"]))
        if missing:
            raise GGNError(f"grasp index {missing[0]} is not among the trials that ran "
                           f"(0..{int(rows['grasp_index'].max()) if len(rows) else -1})")
        return rows.set_index("grasp_index", drop=False).loc[indices]
    ok = np.asarray(success_flags(rows))
    if outcome is Outcome.both:
        wins, losses = rows[ok], rows[~ok]
        n_wins = min(len(wins), max(count - len(losses), (count + 1) // 2))
        return pd.concat([wins.head(n_wins), losses.head(count - n_wins)])
    keep = {Outcome.any: np.ones(len(rows), bool), Outcome.success: ok, Outcome.failure: ~ok}[outcome]
    return rows[keep].head(count)


def picture_title(row: pd.Series, ok: bool) -> str:
    parts = [f"#{int(row['grasp_index'])} {'success' if ok else 'failure'}"]
    if math.isfinite(row["final_displacement_m"]):
        parts.append(f"moved {100 * row['final_displacement_m']:.1f} cm")
    if math.isfinite(row["penetration_mm"]):
        parts.append(f"pen {row['penetration_mm']:.1f} mm")
    if row["contact_links"] >= 0:
        parts.append(f"{int(row['contact_links'])} links touch")
    return ", ".join(parts)


def figure_title(meta: RunMeta, hand: str, obj: str) -> str:
    """The run's method and options as the report labels them, then the pair drawn."""
    return f"{method_label(meta)}: {hand} on {obj}"


def _some_pairs(df: pd.DataFrame, most: int = 6) -> str:
    pairs = sorted(f"{h} x {o}" for h, o in df[["hand", "object"]].drop_duplicates().itertuples(index=False))
    if not pairs:
        return "no trials"
    return ", ".join(pairs[:most]) + (f", ... ({len(pairs)} pairs)" if len(pairs) > most else "")


def render_command(
    run: Annotated[Path, typer.Argument(help="A results run folder (results/<run_id>).", show_default=False)],
    hand: Annotated[str, typer.Option("--hand", help="Hand of the trials to draw.")],
    object: Annotated[str, typer.Option("--object", help="Object of the trials to draw, e.g. proc40/mug.")],
    grasp: Annotated[list[int] | None, number_option("--grasp", range=STEPS, help=(
        "Grasp index to draw (repeatable)."))] = None,
    outcome: Annotated[Outcome, typer.Option("--outcome", help="Without --grasp: which trials.")] = Outcome.any,
    count: Annotated[int, number_option("--count", range=Range(1, 20), help="Without --grasp: how many.")] = 4,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="PNG to write, '.png' added unless it ends so "
                                              "(default: <hand>-<object>.png here).")] = None,
    hand_source: Annotated[Path | None, typer.Option("--hand-source", help=(
        "As for `run` (default: the run's own)."))] = None,
) -> None:
    """Draw trials of a run: the hand's collision geometry on the object, two views per grasp,
    green for a success and red for a failure."""
    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object, object_args

    run = find_run(run)
    meta = load_meta(run)
    df = read_chunks(run)
    rows = df[(df["hand"] == hand) & (df["object"] == object)]
    if rows.empty:
        raise GGNError(f"{run}: no trials of {hand} on {object} (it has {_some_pairs(df)})")
    chosen = select_trials(rows, outcome, grasp, count)
    if chosen.empty:
        raise GGNError(f"{run}: no {outcome.value} trials of {hand} on {object} to draw")
    if hand_source is None and meta.hand_source is not None:
        hand_source = Path(meta.hand_source)
    model = load_hand(hand, hand_source)
    if (rows["hand_hash"] != model.spec.content_hash()).any():
        console.print(f"warning: {hand} changed since this run (hand hash differs); drawing it as it is now")
    obj = load_object(object, **object_args(meta.object_preset, meta.object_scale, object))
    if (rows["object_hash"] != obj.asset_hash).any():
        console.print(f"warning: {object} was processed differently for this run (object hash differs)")
    batch = GraspBatch(hand, np.stack(chosen["palm_pose"].map(np.asarray)), np.stack(chosen["q"].map(np.asarray)))
    pictures = [GraspPicture(q, T, picture_title(row, bool(ok)), bool(ok))
                for (_, row), q, T, ok in zip(chosen.iterrows(), batch.q, batch.root_poses(model),
                                              success_flags(chosen), strict=True)]
    out = out or Path(f"{hand}-{object.replace('/', '_')}.png")
    written = render_grasps(model, obj.mesh, pictures, out, title=figure_title(meta, hand, object))
    console.print(f"wrote {written} ({len(pictures)} grasps)")
