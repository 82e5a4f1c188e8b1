"""The page's 3-D grasp viewers: plotly ``mesh3d`` scenes of a hand posed on an object.

Which grasps: pairs (hand, object) that two methods both ran come first, so that they sit side
by side, spread over the hands before a second object of any hand; per method the first
successful grasp, else the first that ran. At most ``max_3d`` scenes, since each one is a
WebGL context (browsers keep about 16) and 80 kB or so of geometry.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import pandas as pd

from ggn_bench.errors import GGNError
from ggn_bench.hands.names import hand_sort_key
from ggn_bench.page.assets import Assets, grasp_poses
from ggn_bench.page.drill import meta_of, unknown_run
from ggn_bench.page.mesh import mesh_trace
from ggn_bench.render.cli import picture_title
from ggn_bench.render.draw import posed_hand_mesh
from ggn_bench.report.labels import label_sort_key
from ggn_bench.store import RunMeta

OBJECT_COLOUR = "#b9b9bf"
HAND_COLOUR = {True: "#339e52", False: "#cc4038"}
VIEWER_HEIGHT_PX = 360


@dataclass(frozen=True)
class Viewer:
    """One embedded scene; ``figure`` is plotly's ``{data, layout}``, or None with ``note``."""

    anchor: str
    label: str
    hand: str
    object: str
    caption: str
    success: bool
    figure: dict[str, object] | None
    note: str = ""


def choose_groups(trials: pd.DataFrame, max_3d: int) -> list[tuple[str, str, list[str]]]:
    """``(hand, object, labels)`` groups to show, labels side by side, ``max_3d`` scenes in all."""
    ran = trials[trials["failure"].isna()]
    pairs: dict[tuple[str, str], list[str]] = {}
    for (hand, obj), sub in ran.groupby(["hand", "object"], sort=False):
        pairs[(str(hand), str(obj))] = _two_labels(sub)
    level = {pair: min(len(labels), 2) for pair, labels in pairs.items()}
    rank: dict[tuple[str, str], int] = {}
    for pair in sorted(pairs, key=lambda p: p[1]):  # k-th object of its hand at its level
        rank[pair] = sum(1 for q in rank if q[0] == pair[0] and level[q] == level[pair])
    order = sorted(pairs, key=lambda p: (-level[p], rank[p], hand_sort_key(p[0]), p[1]))
    groups, used = [], 0
    for hand, obj in order:
        labels = pairs[(hand, obj)]
        if used + len(labels) > max_3d:
            continue
        groups.append((hand, obj, labels))
        used += len(labels)
    return groups


def _two_labels(sub: pd.DataFrame) -> list[str]:
    """Up to two labels of a pair, of different methods where there are two methods."""
    labels = sorted(sub["label"].unique(), key=label_sort_key)
    method = dict(zip(sub["label"], sub["method"], strict=True))
    first = labels[:1]
    other = [lab for lab in labels[1:] if method[lab] != method[first[0]]] or labels[1:]
    return first + other[:1]


def pick_grasp(rows: pd.DataFrame) -> pd.Series:
    """The first successful trial that ran, else the first that ran."""
    ran = rows[rows["failure"].isna()].sort_values("grasp_index")
    ok = ran[ran["success"].fillna(False).astype(bool)]
    return (ok if len(ok) else ran).iloc[0]


def build_viewer(anchor: str, row: pd.Series, label: str, meta: RunMeta | None, assets: Assets) -> Viewer:
    """The scene of one stored trial: the object and the hand's collision geometry on it
    (``meta``: its run's, None when the row names no run folder here)."""
    ok = bool(row["success"]) and not isinstance(row["failure"], str)
    caption = f"{label}: {picture_title(row, ok)}"
    hand, obj = str(row["hand"]), str(row["object"])
    if meta is None:
        return Viewer(anchor, label, hand, obj, caption, ok, None, f"not shown: {unknown_run(str(row['run_id']))}")
    try:
        model = assets.hand(hand, meta)
        asset = assets.object(obj, meta)
        q, root = grasp_poses(pd.DataFrame([row]), model)
        hand_mesh = posed_hand_mesh(model, q[0], root[0])
    except GGNError as exc:
        return Viewer(anchor, label, hand, obj, caption, ok, None, f"not shown: {exc}")
    data = [mesh_trace(asset.mesh.vertices, asset.mesh.faces, OBJECT_COLOUR, obj),
            mesh_trace(hand_mesh.vertices, hand_mesh.faces, HAND_COLOUR[ok], hand)]
    hidden = {"visible": False}
    layout = {"height": VIEWER_HEIGHT_PX, "margin": {"l": 0, "r": 0, "t": 0, "b": 0}, "showlegend": False,
              "paper_bgcolor": "#ffffff",
              "scene": {"aspectmode": "data", "xaxis": hidden, "yaxis": hidden, "zaxis": hidden}}
    return Viewer(anchor, label, hand, obj, caption, ok, {"data": data, "layout": layout})


def build_viewers(trials: pd.DataFrame, metas: Mapping[str, RunMeta], assets: Assets,
                  max_3d: int) -> list[list[Viewer]]:
    """The chosen groups, each a row of viewers (one per label) of the same hand and object."""
    out = []
    for g, (hand, obj, labels) in enumerate(choose_groups(trials, max_3d)):
        row_of = []
        for j, label in enumerate(labels):
            rows = trials[(trials["hand"] == hand) & (trials["object"] == obj) & (trials["label"] == label)]
            row = pick_grasp(rows)
            row_of.append(build_viewer(f"v{g}-{j}", row, label, meta_of(row["folder"], metas), assets))
        out.append(row_of)
    return out
