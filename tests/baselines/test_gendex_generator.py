"""The ``gendexgrasp`` method: registered, clear without a checkpoint, grasps of the right shape within
the limits and reproducible for a seed (a trained hand, LEAP and a finger-removal variant), the
sharp lift, and upstream's state dict through ``--opt checkpoint=``."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.gendexgrasp.generator import SHIPPED, GenDexGraspGenerator, sharp_lift
from baselines.gendexgrasp.train import GenDexTrainer
from ggn_bench.errors import GGNError
from ggn_bench.generators.grasp import GraspBatch, problems
from ggn_bench.generators.registry import available_methods, create_generator
from ggn_bench.hands import load_hand
from tests.baselines.test_gendex_training import TINY, run_config, upstream_layout_state_dict
from tests.synthetic import facing_set, mesh_object


@pytest.fixture(scope="module")
def sphere():
    return mesh_object("sphere", "sphere")


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory, sphere) -> str:
    hands = {h: load_hand(h) for h in ("barrett", "allegro")}
    objects = {"sphere": sphere, "box": mesh_object("box", "box", 0.03)}
    out = tmp_path_factory.mktemp("gdx-run")
    GenDexTrainer(run_config(out, epochs=1, val_objects=0), facing_set(hands, objects, 3), hands,
                  model_config=TINY).run()
    return str(out / "best.pt")


def test_registered_and_clear_without_a_checkpoint(tmp_path) -> None:
    assert available_methods()["gendexgrasp"] == "baselines.gendexgrasp.generator:GenDexGraspGenerator"
    with pytest.raises(GGNError, match=r"ggn-bench train gendexgrasp.*--opt checkpoint="):
        GenDexGraspGenerator(checkpoint=str(tmp_path / "none.pt"))
    if not SHIPPED.is_file():
        with pytest.raises(GGNError, match="no CVAE checkpoint"):
            create_generator("gendexgrasp")


def test_sharp_lift_follows_upstream() -> None:
    c = torch.tensor([0.1, 0.45, 0.7, 0.95])
    # g = min(max c, 0.5) = 0.5: values > 0.4 gain 0.5, then clamp at 1
    torch.testing.assert_close(sharp_lift(c), torch.tensor([0.1, 0.95, 1.0, 1.0]))
    low = torch.tensor([0.1, 0.42])  # max 0.42 < 0.5: lift by 1 - 0.42
    torch.testing.assert_close(sharp_lift(low), torch.tensor([0.1, 1.0]))


@pytest.mark.parametrize("hand_name", ["allegro_wo_f2", "leap", "barrett"])
def test_grasps_have_the_right_shapes_and_are_reproducible(tiny_checkpoint, sphere, hand_name) -> None:
    hand = load_hand(hand_name)
    gen = create_generator("gendexgrasp", checkpoint=tiny_checkpoint, particles=4, iterations=3)
    gen.prepare(hand, sphere)
    batch = gen.generate(hand, sphere, 2, seed=7)
    assert isinstance(batch, GraspBatch) and batch.hand == hand_name
    assert batch.palm_pose.shape == (2, 7) and batch.q.shape == (2, hand.dof)
    assert problems(batch, hand, 2) == [None, None]
    again = gen.generate(hand, sphere, 2, seed=7)
    np.testing.assert_array_equal(batch.palm_pose, again.palm_pose)
    np.testing.assert_array_equal(batch.q, again.q)
    other = gen.generate(hand, sphere, 2, seed=8)
    assert not np.array_equal(batch.q, other.q)
    assert batch.info["deviations"] == list(gen.search.deviations())
    assert "particles 32 -> 4" in batch.info["deviations"] and batch.info["search"] == "fast"


def test_search_options_batching_and_deviations(tiny_checkpoint, sphere) -> None:
    """search=exact is upstream's (no deviation); the batch size changes nothing in the grasps;
    every option away from upstream is listed."""
    hand = load_hand("barrett")
    exact = create_generator("gendexgrasp", checkpoint=tiny_checkpoint, search="exact", iterations=2,
                             particles=3, object_points=64)
    assert exact.search.penetration == "points" and exact.search.contact_refresh == 1
    assert exact.deviations == ["particles 32 -> 3", exact.search.deviations()[1],
                                exact.search.deviations()[2]] and len(exact.deviations) == 3
    one = create_generator("gendexgrasp", checkpoint=tiny_checkpoint, iterations=2, particles=3, batch=1)
    three = create_generator("gendexgrasp", checkpoint=tiny_checkpoint, iterations=2, particles=3, batch=3)
    one.prepare(hand, sphere)
    a, b = one.generate(hand, sphere, 3, seed=4), three.generate(hand, sphere, 3, seed=4)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.palm_pose, b.palm_pose)
    assert a.info["batch"] == 1 and b.info["batch"] == 3 and a.info["penetration"] == "sdf"
    assert problems(a, hand, 3) == [None, None, None]
    for bad, match in (({"search": "slow"}, "search="), ({"penetration": "mesh"}, "penetration="),
                       ({"contact_refresh": 0}, "contact_refresh must be >= 1"), ({"batch": "x"}, "integer"),
                       ({"object_points": 4096}, "exceeds")):
        with pytest.raises(GGNError, match=match):
            GenDexGraspGenerator(checkpoint=tiny_checkpoint, **bad)


def test_clamp_option_and_bad_options(tiny_checkpoint, sphere) -> None:
    hand = load_hand("allegro")
    gen = GenDexGraspGenerator(checkpoint=tiny_checkpoint, particles=2, iterations=2, clamp_joints="true")
    assert gen.clamp_joints and any("clamped" in d for d in gen.deviations)
    assert problems(gen.generate(hand, sphere, 1, seed=0), hand, 1) == [None]
    with pytest.raises(GGNError, match="clamp_joints"):
        GenDexGraspGenerator(checkpoint=tiny_checkpoint, clamp_joints="maybe")
    with pytest.raises(GGNError, match="particles must be >= 1"):
        GenDexGraspGenerator(checkpoint=tiny_checkpoint, particles=0)


def test_upstream_state_dict_through_the_checkpoint_option(tmp_path, sphere) -> None:
    path = tmp_path / "pointnet_cvae_model.pth"
    torch.save(upstream_layout_state_dict(seed=3), path)
    gen = create_generator("gendexgrasp", checkpoint=str(path), particles=2, iterations=1)
    assert gen.info.kind == "upstream" and gen.cfg.n_object_points == 2048 and gen.cfg.latent_dim == 128
    hand = load_hand("barrett")
    batch = gen.generate(hand, sphere, 1, seed=0)
    assert problems(batch, hand, 1) == [None]
