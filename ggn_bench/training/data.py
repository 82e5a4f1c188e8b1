"""The grasps a run trains on: its data folders read and filtered as its settings say."""

from __future__ import annotations

from ggn_bench.data.training_set import TrainingSet, read_grasps
from ggn_bench.training.config import RunConfig


def load_training_set(cfg: RunConfig, hands: dict) -> TrainingSet:
    """``cfg.data`` for ``cfg.hands`` (only protocol successes, penetration capped, when asked)."""
    df = read_grasps(cfg.data, hands=cfg.hands, require_success=cfg.require_success,
                     max_penetration_mm=cfg.max_penetration_mm)
    return TrainingSet.from_frame(df, dofs={h: m.dof for h, m in hands.items()})
