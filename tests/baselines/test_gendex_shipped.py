"""The shipped GenDexGrasp CVAE: present, small, the CPU budget trained on the project's training
hands with every deviation from upstream recorded, and the default of ``--method gendexgrasp`` on a
hand it never saw (a finger-removal variant)."""

from __future__ import annotations

import numpy as np
import torch

from baselines.gendexgrasp.checkpoint import load_model
from baselines.gendexgrasp.config import cpu_budget
from baselines.gendexgrasp.generator import SHIPPED
from ggn_bench.generators.grasp import problems
from ggn_bench.generators.registry import create_generator
from ggn_bench.hands import load_hand
from tests.baselines.shipped import check_shipped
from tests.synthetic import mesh_object


def test_the_shipped_checkpoint_is_the_cpu_budget_trained_on_the_training_hands():
    _, info = check_shipped(SHIPPED, load_model, cpu_budget(),
                            ("latent_dim", "encoder_dims", "decoder_dims", "train_points", "epochs"))
    assert info.epoch == info.config.epochs  # the whole schedule ran (the KL weight reached its end)
    assert list(info.config.deviations) == list(cpu_budget().deviations)


def test_the_default_method_runs_on_a_finger_removal_hand():
    torch.set_num_threads(1)
    hand, obj = load_hand("allegro_wo_f2"), mesh_object("sphere", "sphere")
    gen = create_generator("gendexgrasp", particles=4, iterations=5)
    gen.prepare(hand, obj)
    batch = gen.generate(hand, obj, 2, seed=0)
    assert problems(batch, hand, 2) == [None] * 2
    assert np.isfinite(batch.palm_pose).all() and np.isfinite(batch.q).all()
    again = gen.generate(hand, obj, 2, seed=0)
    assert np.array_equal(batch.q, again.q) and np.array_equal(batch.palm_pose, again.palm_pose)
