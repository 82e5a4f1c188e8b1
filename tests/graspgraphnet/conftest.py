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

torch.set_num_threads(1)


def point_object(name: str, kind: str, size: float = 0.04, n: int = 1024, seed: int = 0) -> SimpleNamespace:
    """A centred sphere or box point cloud with outward normals and curvature."""
    rng = np.random.default_rng(seed)
    if kind == "sphere":
        d = rng.normal(size=(n, 3))
        normals = d / np.linalg.norm(d, axis=1, keepdims=True)
        points, curv = normals * size, np.full(n, 1.0 / size)
    else:
        face = rng.integers(0, 6, n)
        axis, sign = face // 2, np.where(face % 2 == 0, 1.0, -1.0)
        points = rng.uniform(-size, size, (n, 3))
        points[np.arange(n), axis] = sign * size
        normals = np.zeros((n, 3))
        normals[np.arange(n), axis] = sign
        curv = np.zeros(n)
    return SimpleNamespace(name=name, points=points.astype(np.float32), normals=normals.astype(np.float32),
                           curvature=curv.astype(np.float32), mesh=None, convex_parts=[])


def synthetic_grasps(hand, obj, n: int, seed: int) -> pd.DataFrame:
    """Palms facing the object just off its surface, random joints: a learnable target set."""
    gen = torch.Generator().manual_seed(seed)
    T = start_palms(torch.as_tensor(obj.points, dtype=torch.float64), n, gen, (0.0, 0.01)).numpy()
    q = np.random.default_rng(seed).uniform(hand.lower, hand.upper, (n, hand.dof))
    return pd.DataFrame({"hand": hand.name, "object": obj.name, "palm_pose": list(matrix_to_pose(T)), "q": list(q)})


@pytest.fixture(scope="session")
def objects() -> dict[str, SimpleNamespace]:
    return {"sphere": point_object("sphere", "sphere"), "box": point_object("box", "box", 0.03, seed=1)}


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
