"""Hands and objects of the page's trials, loaded once each, as the run that made them names them.

A hand or object that cannot be loaded here (a dataset not on this machine, a hand source
gone) does not stop the page: its drawings and viewers say why instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ggn_bench.errors import GGNError
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.hands import load_hand
from ggn_bench.hands.model import HandModel
from ggn_bench.objects import load_object, object_args
from ggn_bench.objects.asset import ObjectAsset
from ggn_bench.objects.sources import is_mesh_path, mesh_path_name
from ggn_bench.store import RunMeta


class AssetUnavailable(GGNError):
    """A hand or object of a trial cannot be loaded on this machine."""


@dataclass
class Assets:
    """Memoised loaders; keys include what the run built them from (hand source, preset, scale).

    An object name that is a mesh file path loads only when the user named that file
    (``report --mesh``): rows come from results folders that may come from elsewhere, and a
    crafted one must not make the page decompose and embed a file the user never pointed at."""

    hands: dict[tuple[str, str | None], HandModel | AssetUnavailable] = field(default_factory=dict)
    objects: dict[tuple[str, str, float | None], ObjectAsset | AssetUnavailable] = field(default_factory=dict)
    mesh_files: frozenset[str] = frozenset()  # resolved paths the user allowed

    def hand(self, name: str, meta: RunMeta) -> HandModel:
        key = (name, meta.hand_source)
        if key not in self.hands:
            self.hands[key] = _try(lambda: load_hand(name, Path(meta.hand_source) if meta.hand_source else None),
                                   f"hand {name}")
        return _value(self.hands[key])

    def object(self, name: str, meta: RunMeta) -> ObjectAsset:
        key = (name, meta.object_preset, meta.object_scale)
        if key not in self.objects and is_mesh_path(name) and mesh_path_name(name) not in self.mesh_files:
            self.objects[key] = AssetUnavailable(f"object {name}: a mesh file named by the run, not by you; "
                                                 f"pass --mesh {name} to draw it")
        if key not in self.objects:
            self.objects[key] = _try(
                lambda: load_object(name, **object_args(meta.object_preset, meta.object_scale, name)),
                f"object {name}")
        return _value(self.objects[key])


def _try(load, what: str):
    try:
        return load()
    except (GGNError, OSError, ValueError) as exc:
        return AssetUnavailable(f"{what}: cannot be loaded here ({exc})")


def _value(entry):
    if isinstance(entry, AssetUnavailable):
        raise entry
    return entry


def grasp_poses(rows: pd.DataFrame, hand: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """Actuated joints (N, J) and root-link poses (N, 4, 4) in the object frame of stored trials."""
    batch = GraspBatch(hand.name, np.stack(rows["palm_pose"].map(np.asarray)), np.stack(rows["q"].map(np.asarray)))
    return batch.q, batch.root_poses(hand)


def hash_warnings(rows: pd.DataFrame, hand: HandModel, obj: ObjectAsset) -> list[str]:
    """What changed since the run: the drawing shows today's hand and object."""
    notes = []
    if (rows["hand_hash"] != hand.spec.content_hash()).any():
        notes.append(f"{hand.name} changed since this run (hand hash differs); drawn as it is now")
    if (rows["object_hash"] != obj.asset_hash).any():
        notes.append("the object was processed differently for this run (object hash differs)")
    return notes
