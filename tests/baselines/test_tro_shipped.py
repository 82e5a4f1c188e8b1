"""The shipped TRO-Grasp checkpoint: present, small, the CPU budget, trained on the project's
training hands, and the default of ``tro_grasp`` on hands it never saw (LEAP and a finger-removal
variant), deterministically."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.tro_grasp.checkpoint import DEFAULT_CHECKPOINT, load_model
from baselines.tro_grasp.config import cpu_budget
from ggn_bench.generators.grasp import problems
from ggn_bench.generators.registry import create_generator
from ggn_bench.hands import load_hand
from tests.baselines.shipped import check_shipped
from tests.synthetic import point_object


def test_the_shipped_checkpoint_is_the_cpu_budget_trained_on_the_training_hands():
    _, info = check_shipped(DEFAULT_CHECKPOINT, load_model, cpu_budget(),
                            ("width", "num_layers", "n_t_training", "sa_mlps", "vq_codebook", "max_link_node"))
    assert info.train_config.get("vqvae_steps", 0) > 0  # the VQ-VAE was pretrained, not left random


@pytest.mark.parametrize("hand_name", ["allegro_wo_f2", "leap"])
def test_the_default_method_runs_on_hands_it_never_saw(hand_name):
    torch.set_num_threads(1)
    hand, obj = load_hand(hand_name), point_object("sphere", "sphere")
    gen = create_generator("tro_grasp", ik_iters=16, batch=3)
    gen.prepare(hand, obj)
    batch = gen.generate(hand, obj, 3, seed=0)
    assert problems(batch, hand, 3) == [None] * 3
    assert np.isfinite(batch.palm_pose).all() and batch.info["checkpoint_kind"] == "project"
    assert str(DEFAULT_CHECKPOINT) == batch.info["checkpoint"]
    again = gen.generate(hand, obj, 3, seed=0)
    assert np.array_equal(batch.q, again.q) and np.array_equal(batch.palm_pose, again.palm_pose)
