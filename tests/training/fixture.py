"""A tiny training fixture for the shared kit: two proc40 objects, a few grasps written here
for Barrett and Allegro, and each learned method's trainer with a tiny network.

Run as a module, it is one stretch of a run in a fresh process:
``python -m tests.training.fixture METHOD STATE_DIR UNTIL`` trains METHOD (its state kept in
STATE_DIR, as ``--state-dir`` does) to step UNTIL, continuing from what STATE_DIR holds.
"""

from __future__ import annotations

import dataclasses
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pandas as pd

HANDS = ("barrett", "allegro")
OBJECTS = ("proc40/cube_small", "proc40/sphere_small")
TOTAL_STEPS = {"graspgraphnet": 4, "dro_grasp": 4, "tro_grasp": 5, "gendexgrasp": 6}


def written_grasps(hand, obj, n: int = 4) -> pd.DataFrame:
    """Palms on the +-x, +-y axes just off the object, palm normal (+z) to its centre, fingers
    half closed (a different fraction of each joint's range per grasp)."""
    from ggn_bench.geometry import matrix_to_pose

    reach = float(np.abs(np.asarray(obj.points)).max()) + 0.01
    rows = []
    for i, (d, x) in enumerate([((1, 0, 0), (0, 0, 1)), ((-1, 0, 0), (0, 0, 1)), ((0, 1, 0), (1, 0, 0)),
                                ((0, -1, 0), (1, 0, 0))][:n]):
        z = -np.asarray(d, float)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, -z * reach
        rows.append((T, hand.lower + (0.3 + 0.1 * i) * (hand.upper - hand.lower)))
    return pd.DataFrame({"hand": hand.name, "object": obj.name,
                         "palm_pose": list(matrix_to_pose(np.stack([r[0] for r in rows]))),
                         "q": [r[1] for r in rows]})


@cache
def hands() -> dict:
    from ggn_bench.hands import load_hand

    return {h: load_hand(h) for h in HANDS}


@cache
def objects() -> dict:
    from ggn_bench.objects import load_object

    return {name: load_object(name, preset="fast") for name in OBJECTS}


def tiny_set(drop_last: bool = False):
    """The training set (``drop_last``: one grasp fewer, so another data hash)."""
    from ggn_bench.data.training_set import TrainingSet

    frames = [written_grasps(h, o) for h in hands().values() for o in objects().values()]
    df = pd.concat(frames, ignore_index=True)
    return TrainingSet.from_frame(df.iloc[:-1] if drop_last else df, load=objects().__getitem__)


def trainer(method: str, folder: Path, data=None, **settings):
    """``method``'s trainer on the tiny set with a tiny network, its state in ``folder`` (as
    ``--state-dir``; the run folder beside it)."""
    run = dict(data=(), hands=HANDS, out=str(Path(folder).parent / f"{Path(folder).name}-out"),
               state_dir=str(folder), val_objects=1, log_every=2, checkpoint_every=2) | settings
    data = tiny_set() if data is None else data
    if method == "graspgraphnet":
        from ggn_bench.graspgraphnet.config import ModelConfig, TrainConfig
        from ggn_bench.graspgraphnet.train import Trainer

        model = ModelConfig(hidden=32, level_width=(16, 32, 32, 32), link_points=16, time_dim=16)
        cfg = TrainConfig(steps=TOTAL_STEPS[method], objects_per_batch=2, grasps_per_object=4, warmup_steps=1,
                          lr=1e-3, model=model, **run)
        return Trainer(cfg, data, hands())
    if method == "dro_grasp":
        from baselines.dro_grasp.config import DROTrainConfig
        from baselines.dro_grasp.train import DROTrainer
        from tests.baselines.test_dro_training import TINY

        return DROTrainer(DROTrainConfig(**run | {"steps": TOTAL_STEPS[method], "batch": 2, "val_batches": 1}),
                          data, hands(), model_config=TINY)
    if method == "tro_grasp":
        from baselines.tro_grasp.config import TROTrainConfig
        from baselines.tro_grasp.train import TROTrainer
        from tests.baselines.test_tro_network import TINY

        cfg = TROTrainConfig(**run | {"steps": TOTAL_STEPS[method] - 2, "vqvae_steps": 2, "batch": 2, "val_batches": 1})
        return TROTrainer(cfg, data, hands(), model_config=TINY)
    from baselines.gendexgrasp.config import GenDexTrainConfig
    from baselines.gendexgrasp.train import GenDexTrainer
    from tests.baselines.test_gendex_training import TINY

    tiny = dataclasses.replace(TINY, batch_size=3, epochs=2)  # 3 batches an epoch: 6 steps
    cache_dir = str(Path(folder).parent / "cmap_cache")
    return GenDexTrainer(GenDexTrainConfig(**run | {"cache_dir": cache_dir}), data, hands(), model_config=tiny)


if __name__ == "__main__":
    import torch

    torch.set_num_threads(1)
    method, state_dir, until = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3])
    run = trainer(method, state_dir)
    run.resume()  # only to say where it starts: run() continues from the state folder unasked
    start = run.step
    res = run.run(until=until)
    print(f"from step {start} to step {res.step}")
