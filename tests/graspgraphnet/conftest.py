"""Fixtures: synthetic objects and grasps (no CoACD, no simulator), a tiny trained checkpoint."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import torch

from ggn_bench.data.training_set import TrainingSet
from ggn_bench.geometry import matrix_to_pose
from ggn_bench.graspgraphnet.config import ModelConfig, TrainConfig
from ggn_bench.graspgraphnet.flow import start_palms
from ggn_bench.hands import load_hand
from tests.synthetic import point_object

torch.set_num_threads(1)


def synthetic_grasps(hand, obj, n: int, seed: int) -> pd.DataFrame:
    """Palms facing the object just off its surface, random joints: a learnable target set."""
    gen = torch.Generator().manual_seed(seed)
    T = start_palms(torch.as_tensor(obj.points, dtype=torch.float64), n, gen, (0.0, 0.01)).numpy()
    q = np.random.default_rng(seed).uniform(hand.lower, hand.upper, (n, hand.dof))
    return pd.DataFrame({"hand": hand.name, "object": obj.name, "palm_pose": list(matrix_to_pose(T)), "q": list(q)})


@pytest.fixture(scope="session")
def objects() -> dict[str, SimpleNamespace]:
    return {"sphere": point_object("sphere", "sphere", n=1024), "box": point_object("box", "box", 0.03, n=1024, seed=1)}


@pytest.fixture(scope="session")
def hands() -> dict:
    return {name: load_hand(name) for name in ("barrett", "allegro")}


@pytest.fixture(scope="session")
def tiny_set(objects, hands) -> TrainingSet:
    frames = [synthetic_grasps(h, o, 24, seed=i) for i, (h, o) in
              enumerate((h, o) for h in hands.values() for o in objects.values())]
    return TrainingSet.from_frame(pd.concat(frames, ignore_index=True), load=objects.__getitem__)


def tiny_config(out: Path, steps: int = 6, hands=("barrett", "allegro"), **model) -> TrainConfig:
    return TrainConfig(data=(), hands=tuple(hands), out=str(out), steps=steps, objects_per_batch=2,
                       grasps_per_object=8, warmup_steps=1, lr=1e-3, log_every=2, checkpoint_every=1000,
                       model=ModelConfig(**model))


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory, tiny_set, hands) -> Path:
    """A checkpoint trained for a few steps on barrett + allegro (exported, like a shipped one)."""
    from ggn_bench.graspgraphnet.train import Trainer

    out = tmp_path_factory.mktemp("tiny-run")
    Trainer(tiny_config(out, steps=4), tiny_set, hands).run()
    return out / "model.pt"
