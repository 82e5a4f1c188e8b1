"""GenDexGrasp's CMap-CVAE: shapes and upstream's layer layout, the loss against a hand computation,
the KL schedule, training maps (cache), a tiny run that learns, exact resume, best-epoch
selection, the upstream state-dict loader, and the ``ggn-bench train gendexgrasp`` command.

Synthetic data: mesh spheres and boxes, palms facing them, random in-limit joints; a small network
and 128 object points, so the file runs in seconds on one thread."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from baselines.gendexgrasp.checkpoint import load_model, read_checkpoint
from baselines.gendexgrasp.cli import GenDexTrainConfig
from baselines.gendexgrasp.config import GenDexConfig, upstream
from baselines.gendexgrasp.data import build_maps
from baselines.gendexgrasp.losses import attention_recon, cvae_loss, kld_weight
from baselines.gendexgrasp.network import PointNetCVAE, build_model, count_parameters
from baselines.gendexgrasp.train import GenDexTrainer, read_log
from ggn_bench.data.training_set import TrainingSet
from ggn_bench.errors import GGNError
from ggn_bench.hands import load_hand
from tests.synthetic import facing_set, mesh_object

TINY = GenDexConfig(name="tiny", latent_dim=8, encoder_dims=(4, 16, 32), pointwise_dims=(3, 16, 16),
                    global_dims=(16, 32), decoder_dims=(16 + 32 + 8, 32, 16, 1), n_object_points=128,
                    train_points=128, batch_size=4, epochs=2, lr=1e-3, points_per_link=16,
                    points_per_link_shadow=8, barrett_palm_volume_samples=64, particles=4, iterations=3)
HANDS = ("barrett", "allegro")


def run_config(out: Path, **kw) -> GenDexTrainConfig:
    base = dict(data=(), hands=HANDS, out=str(out), val_objects=1, log_every=2, checkpoint_every=3)
    base.update(kw)
    return GenDexTrainConfig(**base)


@pytest.fixture(scope="module")
def objects() -> dict:
    objs = [mesh_object("sphere", "sphere"), mesh_object("box", "box", 0.03), mesh_object("ball", "sphere", 0.05)]
    return {o.name: o for o in objs}


@pytest.fixture(scope="module")
def hands() -> dict:
    return {h: load_hand(h) for h in HANDS}


@pytest.fixture(scope="module")
def tiny_set(hands, objects) -> TrainingSet:
    return facing_set(hands, objects, 6)


# ---- network and loss --------------------------------------------------------------------------------
def test_upstream_cvae_shapes_parameters_and_layout() -> None:
    model = build_model(upstream(), seed=0)
    assert 0.6e6 < count_parameters(model) < 0.8e6  # ~0.7 M (docs 3.2; upstream file 2.79 MB)
    sd = model.state_dict()
    assert sd["encoder.conv_layers.0.weight"].shape == (64, 4, 1)
    assert sd["decoder.decoder_conv_layers.0.weight"].shape == (512, 704, 1)
    assert sd["decoder.decoder_bn_layers.3.weight"].shape == (1,)  # the BatchNorm1d(1) before the sigmoid
    assert sd["encoder_z_means.weight"].shape == (128, 512)
    model.train()
    cmap = torch.rand(2, 300, 4)
    pred, mu, logvar, z = model(cmap, generator=torch.Generator().manual_seed(0))
    assert pred.shape == (2, 300) and mu.shape == logvar.shape == z.shape == (2, 128)
    assert ((pred > 0) & (pred < 1)).all()
    model.eval()
    assert model.inference(cmap[:, :, :3], z).shape == (2, 300)


def test_loss_matches_a_hand_computation_and_the_kl_schedule() -> None:
    gt = torch.tensor([[1.0, 0.0]])
    pred = torch.tensor([[0.5, 0.5]])
    # w = (e^3, 1): recon = sqrt((e^3 * 0.25 + 0.25) / (e^3 + 1)) = 0.5
    assert float(attention_recon(gt, pred, 3.0)) == pytest.approx(0.5)
    gt2, pred2 = torch.tensor([[1.0, 0.0]]), torch.tensor([[1.0, 0.3]])
    assert float(attention_recon(gt2, pred2, 3.0)) == pytest.approx(math.sqrt(0.09 / (math.e ** 3 + 1)))
    mu, logvar = torch.tensor([[1.0, 0.0]]), torch.tensor([[0.0, math.log(2.0)]])
    cfg = upstream()
    terms = cvae_loss(mu, logvar, gt, pred, cfg, epoch=0)
    kl = -0.5 * ((1 + 0 - 1 - 1) + (1 + math.log(2.0) - 0 - 2))
    assert float(terms["kld"]) == pytest.approx(kl)
    assert float(terms["total"]) == pytest.approx(0.05 * kl + 1000 * 0.5)
    assert [kld_weight(cfg, e) for e in (0, 1, 2, 3, 4)] == pytest.approx([0.05, 0.05, 0.075, 0.075, 0.1125])
    assert float(cvae_loss(mu, logvar, gt, pred, cfg, epoch=35)["total"]) == pytest.approx(
        0.05 * 1.5 ** 17 * kl + 500)


# ---- training maps --------------------------------------------------------------------------------------
def test_training_maps_are_cached_and_in_range(tmp_path, tiny_set, hands) -> None:
    first = build_maps(tiny_set.pairs, tiny_set.objects, hands, TINY, tmp_path)
    assert first.num_grasps == tiny_set.num_grasps and first.computed == tiny_set.num_grasps
    m = first.maps[("allegro", "sphere")]
    assert m.shape == (6, 128) and (m > 0).all() and (m <= 1).all()
    assert float(m.max()) > 0.3  # the palm sits 1 cm off the surface: some points are in contact
    again = build_maps(tiny_set.pairs, tiny_set.objects, hands, TINY, tmp_path)
    assert again.computed == 0 and torch.equal(again.maps[("allegro", "sphere")], m)
    other = build_maps(tiny_set.pairs, tiny_set.objects, hands, TINY.replace(cmap_gamma=1.0), tmp_path)
    assert other.computed == tiny_set.num_grasps  # a setting change recomputes


# ---- the run ------------------------------------------------------------------------------------------
def test_tiny_run_learns_keeps_the_best_epoch_and_resumes_exactly(tmp_path, tiny_set, hands) -> None:
    cfg_kw = dict(epochs=3)
    full = GenDexTrainer(run_config(tmp_path / "full", **cfg_kw), tiny_set, hands, model_config=TINY)
    res = full.run()
    assert not res.stopped_early and res.epoch == 3
    log = read_log(tmp_path / "full" / "log.jsonl", merge_steps=False)
    val = [r for r in log if "val_recon" in r]
    assert len(val) == 3
    best = read_checkpoint(tmp_path / "full" / "best.pt")
    assert best["epoch"] - 1 == min(val, key=lambda r: r["val_recon"])["epoch"]
    assert "training_state" not in best and "training_state" in read_checkpoint(tmp_path / "full" / "last.pt")
    train = [r for r in log if "recon" in r]
    assert train[-1]["recon"] < train[0]["recon"]
    # interrupted after 4 steps (mid-epoch), then resumed: the same weights, bit for bit
    part = GenDexTrainer(run_config(tmp_path / "part", **cfg_kw), tiny_set, hands, model_config=TINY)
    assert part.run(until=4).stopped_early
    rest = GenDexTrainer(run_config(tmp_path / "part", **cfg_kw), tiny_set, hands, model_config=TINY)
    rest.run(resume=True)
    a, b = read_checkpoint(tmp_path / "full" / "last.pt"), read_checkpoint(tmp_path / "part" / "last.pt")
    assert a["step"] == b["step"]
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    # resuming with other settings is refused
    with pytest.raises(GGNError, match="other settings"):
        GenDexTrainer(run_config(tmp_path / "part", epochs=3, val_objects=0), tiny_set, hands,
                      model_config=TINY).run(resume=True)
    model, info = load_model(tmp_path / "full" / "best.pt")
    assert info.kind == "project" and info.budget == "tiny" and not model.training
    assert any("gamma 2" in d for d in info.config.deviations)


# ---- upstream weights ------------------------------------------------------------------------------------
def upstream_layout_state_dict(seed: int = 0) -> dict[str, torch.Tensor]:
    """A state dict in upstream's PointNetCVAE layout, written out layer by layer (docs 3.4)."""
    g = torch.Generator().manual_seed(seed)
    sd: dict[str, torch.Tensor] = {}

    def stack(prefix: str, dims: list[int]) -> None:
        for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
            sd[f"{prefix}_conv_layers.{i}.weight"] = torch.randn(b, a, 1, generator=g)
            sd[f"{prefix}_conv_layers.{i}.bias"] = torch.randn(b, generator=g)
            for k in ("weight", "bias", "running_mean"):
                sd[f"{prefix}_bn_layers.{i}.{k}"] = torch.randn(b, generator=g)
            sd[f"{prefix}_bn_layers.{i}.running_var"] = torch.rand(b, generator=g) + 0.5
            sd[f"{prefix}_bn_layers.{i}.num_batches_tracked"] = torch.tensor(1000)

    stack("encoder.", [4, 64, 128, 512])
    sd = {k.replace("encoder._", "encoder."): v for k, v in sd.items()}
    stack("decoder.pointwise", [3, 64, 64])
    stack("decoder.global", [64, 128, 512])
    stack("decoder.decoder", [704, 512, 64, 64, 1])
    for head in ("encoder_z_means", "encoder_z_logvars"):
        sd[f"{head}.weight"] = torch.randn(128, 512, generator=g)
        sd[f"{head}.bias"] = torch.randn(128, generator=g)
    return sd


def test_upstream_state_dict_loads_and_a_wrong_one_is_named(tmp_path) -> None:
    sd = upstream_layout_state_dict()
    path = tmp_path / "pointnet_cvae_model.pth"
    torch.save(sd, path)
    model, info = load_model(path)
    assert info.kind == "upstream" and isinstance(model, PointNetCVAE) and not model.training
    own = model.state_dict()
    assert set(own) == set(sd)
    for k, v in sd.items():
        assert torch.equal(own[k], v), k
    bad = dict(sd)
    bad.pop("encoder_z_means.bias")
    bad["decoder.decoder_conv_layers.0.weight"] = torch.zeros(512, 700, 1)
    torch.save(bad, tmp_path / "bad.pth")
    with pytest.raises(GGNError, match=r"bad.pth.*missing keys: encoder_z_means.bias.*shape mismatches"):
        load_model(tmp_path / "bad.pth")
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(GGNError, match="junk.pth"):
        load_model(tmp_path / "junk.pth")


# ---- the command ------------------------------------------------------------------------------------------
def test_cli_is_torch_free_and_listed() -> None:
    code = ("import sys, baselines.gendexgrasp.cli as c; "
            "assert 'torch' not in sys.modules, 'torch imported'; print(c.GenDexTrainConfig().budget)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "cpu"
    res = subprocess.run([sys.executable, "-m", "ggn_bench.cli", "train", "gendexgrasp", "--help"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "--max-minutes" in res.stdout and "--resume" in res.stdout
    with pytest.raises(GGNError, match="--budget"):
        GenDexTrainConfig(budget="huge")
    cfg = GenDexTrainConfig(epochs=2, seed=1).model_config()
    assert cfg.epochs == 2 and any("epochs 36 -> 2" in d for d in cfg.deviations)
    assert json.loads(json.dumps(cfg.to_dict()))["latent_dim"] == 128
