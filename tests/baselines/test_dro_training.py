"""DRO-Grasp training: the batches (upstream's sampling), a tiny run that learns, exact resume,
the NaN-gradient guard, checkpoint provenance, and the ``ggn-bench train dro_grasp`` command.

Synthetic data (point-cloud spheres and boxes, palms facing them, random in-limit joints) and a
tiny network, so the file runs in seconds on one thread.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from baselines.dro_grasp.checkpoint import read_checkpoint
from baselines.dro_grasp.cli import DROTrainConfig
from baselines.dro_grasp.config import DROConfig
from baselines.dro_grasp.data import OBJECT_NOISE_STD, DROSampler
from baselines.dro_grasp.train import DROTrainer, read_log
from ggn_bench.data.training_set import TrainingSet
from ggn_bench.errors import GGNError
from ggn_bench.hands import load_hand
from tests.synthetic import facing_grasps, facing_set, point_object

TINY = DROConfig(name="tiny", emb_dim=32, latent_dim=8, n_robot_points=96, n_object_points=64, k_encoder=8,
                 encoder_conv_dims=(8, 8, 16, 16, 32), k_cvae=6, cvae_conv_dims=(8, 8, 16, 16),
                 cvae_head_dims=(32, 16), transformer_heads=2, transformer_ff_dim=64, kernel_hidden=(24, 12),
                 kernel_chunk=32, lr=1e-3)
HANDS = ("barrett", "allegro")


def tiny_run_config(out: Path, steps: int = 8, **kw) -> DROTrainConfig:
    base = dict(data=(), hands=HANDS, out=str(out), steps=steps, batch=4, val_objects=1, val_batches=1,
                log_every=2, checkpoint_every=4)
    base.update(kw)
    return DROTrainConfig(**base)


@pytest.fixture(scope="module")
def objects() -> dict:
    objs = [point_object("sphere", "sphere"), point_object("box", "box", 0.03, seed=1),
            point_object("ball", "sphere", 0.05, seed=2)]
    return {o.name: o for o in objs}


@pytest.fixture(scope="module")
def hands() -> dict:
    return {h: load_hand(h) for h in HANDS}


@pytest.fixture(scope="module")
def tiny_set(hands, objects) -> TrainingSet:
    return facing_set(hands, objects, 12)


def _trainer(tmp: Path, tiny_set, hands, **kw) -> DROTrainer:
    return DROTrainer(tiny_run_config(tmp, **kw), tiny_set, hands, model_config=TINY)


# ---- batches ------------------------------------------------------------------------------------
def test_batches_mix_hands_and_follow_upstream_sampling(tiny_set, hands, objects) -> None:
    s = DROSampler(tiny_set.pairs, objects, hands, n_robot_points=96, n_object_points=64)
    b = s.sample(12, torch.Generator().manual_seed(0))
    assert b.robot_pc.shape == b.target_pc.shape == b.link_points.shape == (12, 96, 3)
    assert b.object_pc.shape == (12, 64, 3) and b.D_gt.shape == (12, 96, 64)
    assert b.surface_points.shape == b.surface_normals.shape == (12, 512, 3)
    assert set(b.hands) == set(HANDS) and b.n_links == max(len(h.link_names) for h in hands.values())
    assert torch.allclose(b.D_gt, torch.cdist(b.target_pc, b.object_pc))
    assert b.robot_pc.mean(dim=1).abs().max() < 1e-5  # centred initial cloud
    for i, name in enumerate(b.hands):  # per-sample link labels and link-frame points of its own hand
        cloud = next(h.cloud for h in s.hand_data if h.name == name)
        assert torch.equal(b.link_index[i], cloud.link_index)
        assert torch.allclose(b.link_points[i], cloud.local_points.float())
    # object points: random surface points + N(0, 0.002^2) noise
    pool = torch.as_tensor(objects[b.objects[0]].points)
    nearest = torch.cdist(b.object_pc[0], pool).amin(dim=1)
    assert 0.5 * OBJECT_NOISE_STD < float(nearest.pow(2).mean().sqrt()) < 2.5 * OBJECT_NOISE_STD
    again = s.sample(12, torch.Generator().manual_seed(0))
    assert torch.equal(again.robot_pc, b.robot_pc) and torch.equal(again.object_pc, b.object_pc)


def test_grasps_are_drawn_grasp_weighted_after_a_uniform_hand(hands, objects) -> None:
    """Upstream: random.choice over the hand's (q, object) records, so an object with 3x the grasps
    is drawn 3x as often; the hand itself uniformly (CMapDataset.py:85-91)."""
    frames = [facing_grasps(hands["barrett"], objects["sphere"], 30, 0),
              facing_grasps(hands["barrett"], objects["box"], 10, 1),
              facing_grasps(hands["allegro"], objects["box"], 4, 2)]
    ts = TrainingSet.from_frame(pd.concat(frames, ignore_index=True), load=objects.__getitem__)
    s = DROSampler(ts.pairs, objects, hands, n_robot_points=96, n_object_points=64)
    draws = s._draw(4000, torch.Generator().manual_seed(1))
    hand_share = np.mean([s.hand_data[h].name == "allegro" for h, _, _ in draws])
    barrett = [s.hand_data[h].pairs[p].object for h, p, _ in draws if s.hand_data[h].name == "barrett"]
    assert abs(hand_share - 0.5) < 0.04
    assert abs(np.mean([o == "sphere" for o in barrett]) - 0.75) < 0.04


# ---- training ----------------------------------------------------------------------------------------
def test_a_tiny_run_lowers_the_loss_and_records_its_provenance(tmp_path, tiny_set, hands) -> None:
    tr = _trainer(tmp_path, tiny_set, hands, steps=30, log_every=5, checkpoint_every=10)
    res = tr.run()
    assert res.step == 30 and not res.stopped_early
    rows = [r for r in read_log(tmp_path / "log.jsonl") if "total" in r]
    first, last = np.mean([r["total"] for r in rows[:2]]), np.mean([r["total"] for r in rows[-2:]])
    assert last < 0.7 * first, (first, last)
    val = [r["val_total"] for r in read_log(tmp_path / "log.jsonl") if "val_total" in r]
    assert len(val) == 3 and val[-1] < val[0]
    for name in ("last.pt", "model.pt", "best.pt", "log_summary.json", "config.json"):
        assert (tmp_path / name).is_file(), name
    doc = read_checkpoint(tmp_path / "last.pt")
    assert doc["step"] == 30 and doc["data_hash"] == tiny_set.hash and doc["budget"] == "tiny"
    assert set(doc["hands"]) == set(HANDS)
    cfg = DROConfig.from_dict(doc["dro_config"])
    assert cfg.batch_size == 4 and cfg.seed == 0 and cfg.detach_robot_encoder is False
    assert any("pretraining skipped" in d for d in cfg.deviations)
    assert {"optimizer", "generator"} <= set(doc["training_state"])
    assert "training_state" not in read_checkpoint(tmp_path / "model.pt")
    assert json.loads((tmp_path / "log_summary.json").read_text())["best_val_step"] == 30


def test_resume_gives_bit_identical_weights(tmp_path, tiny_set, hands) -> None:
    whole = _trainer(tmp_path / "whole", tiny_set, hands, steps=7)
    whole.run()
    part = _trainer(tmp_path / "part", tiny_set, hands, steps=7)
    part.run(until=3)
    resumed = _trainer(tmp_path / "part", tiny_set, hands, steps=7)
    resumed.run(resume=True)
    assert resumed.step == 7
    a, b = whole.model.state_dict(), resumed.model.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(GGNError, match="seed=0"):
        _trainer(tmp_path / "part", tiny_set, hands, steps=7, seed=1).resume()


def test_pretraining_steps_then_stage_two(tmp_path, tiny_set, hands) -> None:
    tiny = dataclasses.replace(TINY, pretrain_batch_size=4)
    tr = DROTrainer(tiny_run_config(tmp_path, steps=2, pretrain_steps=2), tiny_set, hands, model_config=tiny)
    before = {k: v.clone() for k, v in tr.model.robot_encoder.state_dict().items()}
    tr.run()
    rows = read_log(tmp_path / "log.jsonl")
    assert rows[0]["stage"] == 1 and "pretrain_loss" in rows[0] and rows[-1]["stage"] == 2
    assert tr.mcfg.detach_robot_encoder and tr.step == 4
    assert any(not torch.equal(before[k], v) for k, v in tr.model.robot_encoder.state_dict().items())


def test_the_held_out_d_with_a_prior_latent_says_whether_the_latent_is_used(tmp_path, tiny_set, hands) -> None:
    """val_d_prior is D's held-out error with z from the prior: equal to val_d (z from the
    posterior) when D ignores z, above it when D leans on a z that the prior does not give."""
    tr = _trainer(tmp_path, tiny_set, hands)
    z_columns = slice(TINY.emb_dim, TINY.emb_dim + TINY.latent_dim)  # a_i = [feature | z]
    kernel = tr.model.kernel
    with torch.no_grad():
        for w in (kernel.first_weight_a, kernel.first_weight_b):
            w[:, z_columns] = 0.0
    blind = tr.validation_loss()
    assert blind["val_d_prior"] == pytest.approx(blind["val_d"], rel=1e-6)
    with torch.no_grad():
        for w in (kernel.first_weight_a, kernel.first_weight_b):
            w[:, z_columns] = 5.0 * torch.randn(w[:, z_columns].shape, generator=torch.Generator().manual_seed(0))
    leaning = tr.validation_loss()
    assert abs(leaning["val_d_prior"] - leaning["val_d"]) > 0.01 * leaning["val_d"]
    assert tr.validation_loss() == leaning  # the same draws every time


def test_a_warm_start_past_pretraining_begins_at_stage_two_with_free_bits(tmp_path, tiny_set, hands) -> None:
    """--init-from a run that did the same stage 1 skips it (the run begins at step pretrain_steps
    from the source's weights); --kl-free-bits is a stage-2 setting, recorded as a deviation."""
    tiny = dataclasses.replace(TINY, pretrain_batch_size=4)
    source = DROTrainer(tiny_run_config(tmp_path / "a", steps=2, pretrain_steps=2), tiny_set, hands, model_config=tiny)
    source.run()
    fork = DROTrainer(tiny_run_config(tmp_path / "b", steps=3, pretrain_steps=2, kl_free_bits=4.0,
                                      init_from=str(tmp_path / "a" / "last.pt")), tiny_set, hands, model_config=tiny)
    assert fork.step == 2
    a, b = source.model.state_dict(), fork.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    fork.run()
    rows = [r for r in read_log(tmp_path / "b" / "log.jsonl") if "stage" in r]
    assert fork.step == 5 and {r["stage"] for r in rows} == {2} and not any("pretrain_loss" in r for r in rows)
    devs = DROConfig.from_dict(read_checkpoint(tmp_path / "b" / "last.pt")["dro_config"]).deviations
    assert any(d.startswith("KL free bits: 4 nats per sample") for d in devs)
    fresh = DROTrainer(tiny_run_config(tmp_path / "c", steps=1, pretrain_steps=3,
                                       init_from=str(tmp_path / "a" / "last.pt")), tiny_set, hands, model_config=tiny)
    assert fresh.step == 0  # another stage 1: it is run


def test_free_bits_must_be_a_non_negative_number(tmp_path) -> None:
    for bad in (-1.0, float("nan")):
        with pytest.raises(GGNError, match="kl-free-bits"):
            tiny_run_config(tmp_path, kl_free_bits=bad)


def test_a_nan_gradient_is_dropped(tmp_path, tiny_set, hands) -> None:
    """Upstream drops a parameter's NaN gradient for the step (module.py:96-103); the others update."""
    tr = _trainer(tmp_path, tiny_set, hands)
    bad = tr.model.kernel.first_bias
    bad.register_hook(lambda g: g * float("nan"))
    params = {k: v.detach().clone() for k, v in tr.model.named_parameters()}
    rec = tr.train_step()
    assert rec["nan_dropped"] == 1 and np.isfinite(rec["total"])
    assert torch.equal(bad.detach(), params["kernel.first_bias"])
    assert not torch.equal(tr.model.kernel.layers[0].weight.detach(), params["kernel.layers.0.weight"])


def test_a_non_finite_batch_skips_the_step(tmp_path, tiny_set, hands, monkeypatch) -> None:
    """NaN points make the CPU SVD raise: the step is skipped (nothing learned), not a crash."""
    tr = _trainer(tmp_path, tiny_set, hands)
    sample = tr.sampler.sample

    def poisoned(batch, gen):
        b = sample(batch, gen)
        b.object_pc[0, 0, 0] = float("nan")
        return b

    monkeypatch.setattr(tr.sampler, "sample", poisoned)
    params = {k: v.detach().clone() for k, v in tr.model.named_parameters()}
    rec = tr.train_step()
    assert rec["nan_dropped"] >= 1 and np.isnan(rec["total"]) and tr.step == 1
    assert all(torch.equal(params[k], v) for k, v in tr.model.named_parameters())


# ---- command line ---------------------------------------------------------------------------------
def test_the_command_is_mounted_in_the_train_group() -> None:
    from ggn_bench.cli import build_app

    group = next(g for g in build_app("train").registered_groups if g.name == "train").typer_instance
    assert {"graspgraphnet", "dro_grasp"} <= {c.name for c in group.registered_commands}
    out = subprocess.run([sys.executable, "-m", "ggn_bench.cli", "train", "dro_grasp", "--help"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for option in ("--budget", "--resume", "--val-objects", "--max-minutes", "--pretrain-steps"):
        assert option in out.stdout


def test_cli_config_and_split_objects_moved() -> None:
    from ggn_bench.data import training_set
    from ggn_bench.graspgraphnet import train as ggn_train

    cfg = DROTrainConfig.from_cli(data=["a", "b"], hands="barrett, shadow", out=Path("x"), steps=5, budget="full",
                                  batch=None, max_minutes=None)
    assert cfg.hands == ("barrett", "shadow") and cfg.data == ("a", "b") and cfg.model_config().name == "full"
    with pytest.raises(GGNError, match="--budget"):
        DROTrainConfig(budget="gpu")
    assert ggn_train.split_objects is training_set.split_objects
