"""The shipped DRO-Grasp checkpoint: present, small, the CPU budget, trained on the project's
training hands, and usable as the default on a hand it never saw (a finger-removal variant)."""

from __future__ import annotations

import numpy as np
import torch

from baselines.dro_grasp.checkpoint import DEFAULT_CHECKPOINT, load_model
from baselines.dro_grasp.config import cpu_budget
from ggn_bench.generators.grasp import problems
from ggn_bench.generators.registry import create_generator
from ggn_bench.hands import load_hand
from ggn_bench.hands.names import TRAINING_HANDS
from tests.baselines.test_dro_training import point_object


def test_the_shipped_checkpoint_is_the_cpu_budget_trained_on_the_training_hands():
    assert DEFAULT_CHECKPOINT.is_file(), f"{DEFAULT_CHECKPOINT} is not shipped"
    assert DEFAULT_CHECKPOINT.stat().st_size <= 20 * 2**20
    model, info = load_model(DEFAULT_CHECKPOINT)
    assert info.kind == "project" and info.budget == "cpu" and info.step > 0 and info.data_hash
    assert set(info.hands) == set(TRAINING_HANDS)
    base = cpu_budget()
    for field in ("n_robot_points", "n_object_points", "emb_dim", "kernel_hidden", "latent_dim"):
        assert getattr(info.config, field) == getattr(base, field), field
    assert all(torch.isfinite(p).all() for p in model.parameters())


def test_the_default_method_runs_on_a_finger_removal_hand():
    torch.set_num_threads(1)
    hand, obj = load_hand("allegro_wo_f2"), point_object("sphere", "sphere")
    gen = create_generator("dro_grasp", ik_iters=16)
    gen.prepare(hand, obj)
    batch = gen.generate(hand, obj, 3, seed=0)
    assert problems(batch, hand, 3) == [None] * 3
    assert np.isfinite(batch.palm_pose).all() and batch.info["checkpoint_kind"] == "project"
    again = gen.generate(hand, obj, 3, seed=0)
    assert np.array_equal(batch.q, again.q)
