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
from tests.baselines.shipped import check_shipped
from tests.synthetic import point_object


def test_the_shipped_checkpoint_is_the_cpu_budget_trained_on_the_training_hands():
    check_shipped(DEFAULT_CHECKPOINT, load_model, cpu_budget(),
                  ("n_robot_points", "n_object_points", "emb_dim", "kernel_hidden", "latent_dim"))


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
