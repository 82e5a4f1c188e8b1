"""The ``dro_grasp`` method: registered, clear without a checkpoint, grasps of the right shape
within the limits and reproducible for a seed (trained hands and a finger-removal variant), and
upstream ``network.state_dict()`` files loaded through ``--opt checkpoint=`` or refused by name."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.dro_grasp.config import full
from baselines.dro_grasp.generator import DROGraspGenerator
from baselines.dro_grasp.network import DROGraspNet, build_model
from baselines.dro_grasp.upstream import upstream_key_map
from ggn_bench.errors import GGNError
from ggn_bench.generators.grasp import GraspBatch, problems
from ggn_bench.generators.registry import available_methods, create_generator
from ggn_bench.hands import load_hand
from tests.baselines.test_dro_training import TINY, tiny_run_config
from tests.synthetic import facing_set, point_object


@pytest.fixture(scope="module")
def sphere():
    return point_object("sphere", "sphere")


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory, sphere) -> str:
    from baselines.dro_grasp.train import DROTrainer

    hands = {h: load_hand(h) for h in ("barrett", "allegro")}
    objects = {"sphere": sphere, "box": point_object("box", "box", 0.03, seed=1)}
    out = tmp_path_factory.mktemp("dro-run")
    DROTrainer(tiny_run_config(out, steps=4, val_objects=0), facing_set(hands, objects, 12), hands,
               model_config=TINY).run()
    return str(out / "model.pt")


def test_registered_and_clear_without_a_checkpoint(monkeypatch, tmp_path) -> None:
    import baselines.dro_grasp.generator as generator_module

    assert available_methods()["dro_grasp"] == "baselines.dro_grasp.generator:DROGraspGenerator"
    monkeypatch.setattr(generator_module, "DEFAULT_CHECKPOINT", tmp_path / "missing.pt")  # an incomplete install
    for make in (DROGraspGenerator, lambda: create_generator("dro_grasp")):
        with pytest.raises(GGNError, match=r"ggn-bench train dro_grasp.*--opt checkpoint="):
            make()
    with pytest.raises(GGNError, match="not found"):
        DROGraspGenerator(checkpoint="/nonexistent/dro.pt")


@pytest.mark.parametrize("hand_name", ["allegro", "allegro_wo_f2"])
def test_grasps_have_the_right_shapes_and_are_reproducible(tiny_checkpoint, sphere, hand_name) -> None:
    hand = load_hand(hand_name)
    gen = create_generator("dro_grasp", checkpoint=tiny_checkpoint, batch=3, ik_iters=16)
    gen.prepare(hand, sphere)
    batch = gen.generate(hand, sphere, 5, seed=7)  # two batches: 3 + 2
    assert isinstance(batch, GraspBatch) and batch.hand == hand_name
    assert batch.palm_pose.shape == (5, 7) and batch.q.shape == (5, hand.dof)
    assert np.isfinite(batch.palm_pose).all() and np.isfinite(batch.q).all()
    assert np.allclose(np.linalg.norm(batch.palm_pose[:, 3:], axis=1), 1.0)
    assert (batch.q >= hand.lower - 1e-9).all() and (batch.q <= hand.upper + 1e-9).all()
    assert problems(batch, hand, 5) == [None] * 5
    again = gen.generate(hand, sphere, 5, seed=7)
    assert np.array_equal(batch.palm_pose, again.palm_pose) and np.array_equal(batch.q, again.q)
    other = gen.generate(hand, sphere, 5, seed=8)
    assert not np.allclose(batch.palm_pose, other.palm_pose)
    assert gen.version.startswith("1+") and batch.info["checkpoint_kind"] == "project"


def _as_upstream(model: DROGraspNet) -> dict[str, torch.Tensor]:
    """The model's weights under upstream's ``network.state_dict()`` keys."""
    mine = model.state_dict()
    out = {}
    for up, key in upstream_key_map(model).items():
        if "|" in key:
            a, b = key.split("|")
            out[up] = torch.cat([mine[a], mine[b]], dim=1)
        else:
            out[up] = mine[key].clone()
    return out


def test_an_upstream_state_dict_loads_through_the_option(tmp_path, sphere) -> None:
    src = build_model(full(), seed=3)
    path = tmp_path / "model_3robots.pth"
    torch.save(_as_upstream(src), path)
    gen = create_generator("dro_grasp", checkpoint=str(path), ik_iters=4)
    assert gen.info.kind == "upstream" and gen.cfg.n_robot_points == 512
    a, b = src.state_dict(), gen.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not gen.model.training
    hand = load_hand("allegro")
    batch = gen.generate(hand, sphere, 1, seed=0)  # full size: about a second on one thread
    assert problems(batch, hand, 1) == [None] and batch.info["checkpoint_kind"] == "upstream"


def test_a_wrong_file_is_refused_naming_the_problem(tmp_path) -> None:
    good = _as_upstream(build_model(full(), seed=3))
    missing = dict(good)
    del missing["kernel.mlp.3.weight"]
    torch.save(missing, tmp_path / "missing.pth")
    with pytest.raises(GGNError, match=r"missing\.pth: .*missing key 'kernel\.mlp\.3\.weight'"):
        DROGraspGenerator(checkpoint=str(tmp_path / "missing.pth"))
    shaped = dict(good, **{"encoder_robot.conv1.0.weight": torch.zeros(64, 5, 1, 1)})
    torch.save(shaped, tmp_path / "shaped.pth")
    with pytest.raises(GGNError, match=r"key 'encoder_robot\.conv1\.0\.weight' has shape"):
        DROGraspGenerator(checkpoint=str(tmp_path / "shaped.pth"))
    torch.save({"epoch": 3, "model_state": {}}, tmp_path / "other.pt")
    with pytest.raises(GGNError, match="neither a DRO-Grasp project checkpoint nor an upstream"):
        DROGraspGenerator(checkpoint=str(tmp_path / "other.pt"))
    (tmp_path / "text.pt").write_text("not a checkpoint")
    with pytest.raises(GGNError, match="not a readable DRO-Grasp checkpoint"):
        DROGraspGenerator(checkpoint=str(tmp_path / "text.pt"))
