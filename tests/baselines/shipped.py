"""What every shipped baseline checkpoint must be: present, at most 20 MiB, a project checkpoint of
the CPU budget with a step and a data hash, trained on exactly the project's training hands, with
the budget's sizes and finite weights."""

from __future__ import annotations

from pathlib import Path

import torch

from ggn_bench.hands.names import TRAINING_HANDS


def check_shipped(path: Path, load_model, budget_config, fields: tuple[str, ...]):
    """(model, info) of the shipped checkpoint at ``path``, after the checks above."""
    assert path.is_file(), f"{path} is not shipped"
    assert path.stat().st_size <= 20 * 2**20
    model, info = load_model(path)
    assert info.kind == "project" and info.budget == "cpu" and info.step > 0 and info.data_hash
    assert set(info.hands) == set(TRAINING_HANDS)
    for field in fields:
        assert getattr(info.config, field) == getattr(budget_config, field), field
    assert all(torch.isfinite(p).all() for p in model.parameters())
    return model, info
