"""DRO-Grasp re-implementation: network shapes and invariances, kernel split, losses, loader.

Tiny configs throughout (tens of points, widths of tens) so the file runs in seconds on 2 cores.
"""

from __future__ import annotations

import math

import pytest
import torch

from baselines.dro_grasp import losses
from baselines.dro_grasp.config import DROConfig, cpu_budget
from baselines.dro_grasp.network import DGCNNEncoder, DROGraspNet, SymmetricKernel, build_model
from baselines.dro_grasp.upstream import (
    load_upstream_encoder_state_dict,
    load_upstream_state_dict,
    upstream_key_map,
)

N_LINKS, PTS_PER_LINK, N_OBJ = 4, 8, 40
N_ROBOT = N_LINKS * PTS_PER_LINK
BN_KEYS = ("weight", "bias", "running_mean", "running_var", "num_batches_tracked")


def tiny(**kw) -> DROConfig:
    base = dict(name="tiny", emb_dim=32, latent_dim=8, n_robot_points=N_ROBOT,
                n_object_points=N_OBJ, k_encoder=8, encoder_conv_dims=(8, 8, 16, 16, 32),
                k_cvae=6, cvae_conv_dims=(8, 8, 16, 16), cvae_head_dims=(32, 16),
                transformer_heads=2, transformer_ff_dim=64, kernel_hidden=(24, 12), kernel_chunk=7)
    base.update(kw)
    return DROConfig(**base)


def random_rotations(n: int, gen: torch.Generator, dtype=torch.float64) -> torch.Tensor:
    q, r = torch.linalg.qr(torch.randn(n, 3, 3, generator=gen, dtype=dtype))
    q = q * torch.sign(torch.diagonal(r, dim1=-2, dim2=-1)).unsqueeze(-2)
    return q * torch.linalg.det(q)[:, None, None]  # proper rotations


def scene(B: int = 2, seed: int = 0, dtype=torch.float64) -> dict:
    """A synthetic 4-link 'hand' (points in link frames), its grasp pose and an object sphere."""
    g = torch.Generator().manual_seed(seed)
    link_index = torch.arange(N_LINKS).repeat_interleave(PTS_PER_LINK)
    link_points = (torch.rand(N_ROBOT, 3, generator=g, dtype=dtype) - 0.5) * 0.04
    T = torch.eye(4, dtype=dtype).repeat(B, N_LINKS, 1, 1)
    T[..., :3, :3] = random_rotations(B * N_LINKS, g, dtype).view(B, N_LINKS, 3, 3)
    T[..., :3, 3] = torch.randn(B, N_LINKS, 3, generator=g, dtype=dtype) * 0.03 + 0.08
    target = losses.rigidify(T, link_points, link_index)
    d = torch.randn(B, N_OBJ, 3, generator=g, dtype=dtype)
    normals = d / d.norm(dim=-1, keepdim=True)
    obj = 0.05 * normals
    R0 = random_rotations(B, g, dtype)
    initial = target @ R0.mT
    return dict(link_index=link_index, link_points=link_points, T_gt=T, target=target,
                object_pc=obj, normals=normals, initial=initial - initial.mean(1, keepdim=True),
                D_gt=torch.cdist(target, obj))


# ----------------------------------------------------------------------------- config


def test_config_defaults_roundtrip_and_flagged_budget() -> None:
    full = DROConfig()
    assert (full.emb_dim, full.latent_dim, full.k_encoder, full.k_cvae) == (512, 64, 32, 20)
    assert (full.transformer_blocks, full.transformer_heads, full.transformer_ff_dim) == (1, 4, 1024)
    assert 2 * full.kernel_in_dim == 1152 and full.kernel_hidden == (300, 100)
    assert (full.loss_kl_weight, full.loss_d_weight, full.loss_se3_weight, full.loss_depth_weight) == \
        (0.01, 1.0, 0.01, 1.0)
    assert (full.lr, full.grad_clip_norm, full.batch_size, full.n_robot_points) == (1e-4, 0.1, 8, 512)
    budget = cpu_budget()
    assert DROConfig.from_dict(budget.to_dict()) == budget
    changed = [f for f, v in budget.to_dict().items()
               if f not in ("name", "deviations") and v != full.to_dict()[f]]
    assert changed
    text = " ".join(budget.deviations)
    for f in changed:
        assert f in text, f"cpu_budget changes {f} without flagging it"
    with pytest.raises(ValueError, match="unknown"):
        DROConfig.from_dict({"emb": 3})


# ----------------------------------------------------------------------------- network


def test_forward_shapes_train_and_inference() -> None:
    cfg = tiny()
    model = build_model(cfg, seed=0)
    s = scene(B=2, dtype=torch.float32)
    model.train()
    out = model(s["initial"], s["object_pc"], s["target"], generator=torch.Generator().manual_seed(0))
    assert out["D"].shape == (2, N_ROBOT, N_OBJ)
    assert out["mu"].shape == out["logvar"].shape == out["z"].shape == (2, cfg.latent_dim)
    model.eval()
    with torch.no_grad():
        out = model(s["initial"], s["object_pc"], generator=torch.Generator().manual_seed(0))
    assert out["D"].shape == (2, N_ROBOT, N_OBJ) and out["mu"] is None and out["logvar"] is None
    assert bool((out["D"] >= 0).all())
    with pytest.raises(ValueError, match="z must be"):
        model(s["initial"], s["object_pc"], z=torch.zeros(2, 3))


@pytest.mark.parametrize("dtype,tol", [(torch.float64, 1e-12), (torch.float32, 1e-6)])
def test_split_kernel_is_symmetric_and_equals_naive(dtype, tol) -> None:
    torch.manual_seed(0)
    kernel = SymmetricKernel(in_dim=20, hidden=(24, 12), chunk=5).to(dtype)
    a = torch.randn(2, 13, 20, dtype=dtype)
    b = torch.randn(2, 9, 20, dtype=dtype)
    with torch.no_grad():
        D = kernel(a, b)
        assert D.shape == (2, 13, 9) and bool((D >= 0).all())
        # f[a, b] + f[b, a] is symmetric: the roles of a and b swap into the transpose
        torch.testing.assert_close(kernel(b, a), D.transpose(1, 2), atol=tol, rtol=0)
        torch.testing.assert_close(D, kernel.naive(a, b), atol=tol, rtol=0)


def test_encoder_is_permutation_equivariant() -> None:
    torch.manual_seed(0)
    enc = DGCNNEncoder(emb_dim=16, k=6, conv_dims=(8, 8, 16, 16, 16))
    x = torch.randn(2, 30, 3)
    perm = torch.randperm(30)
    for mode in (True, False):
        enc.train(mode)
        with torch.no_grad():
            y, y_perm = enc(x), enc(x[:, perm])
        torch.testing.assert_close(y_perm, y[:, perm], atol=1e-5, rtol=1e-5)


def test_same_seed_gives_bit_identical_D() -> None:
    cfg = tiny()
    s = scene(B=2, dtype=torch.float32)
    outs = []
    for seed in (7, 7, 8):
        model = build_model(cfg, seed=seed).eval()
        with torch.no_grad():
            outs.append(model(s["initial"], s["object_pc"],
                              generator=torch.Generator().manual_seed(3))["D"])
    assert torch.equal(outs[0], outs[1])
    assert not torch.equal(outs[0], outs[2])


# ----------------------------------------------------------------------------- losses


def test_se3_loss_vanishes_at_the_true_distances() -> None:
    s = scene(B=3)
    cfg = tiny()
    common = dict(object_pc=s["object_pc"], target_robot_pc=s["target"], link_points=s["link_points"],
                  link_index=s["link_index"], n_links=N_LINKS, surface_points=s["object_pc"],
                  surface_normals=s["normals"], cfg=cfg)
    exact = losses.training_losses({"D": s["D_gt"]}, D_gt=s["D_gt"], **common)
    assert exact["se3"].item() < 1e-6 and exact["d"].item() == 0 and exact["kl"].item() == 0
    noisy = s["D_gt"] + 0.005 * torch.randn(s["D_gt"].shape, generator=torch.Generator().manual_seed(1),
                                            dtype=torch.float64)
    assert losses.training_losses({"D": noisy}, D_gt=s["D_gt"], **common)["se3"].item() > 1e-4
    # the multilaterated, re-fitted link poses are the ground truth ones
    mlat = losses.multilaterate(s["object_pc"], s["D_gt"])
    T, valid = losses.fit_link_poses(s["link_points"], mlat, s["link_index"], N_LINKS)
    assert bool(valid.all())
    torch.testing.assert_close(T, s["T_gt"], atol=1e-8, rtol=0)


def test_per_sample_link_labels_match_one_robot_fits() -> None:
    s = scene(B=3)
    labels = torch.stack([s["link_index"], s["link_index"].flip(0), s["link_index"]])
    T_rows, valid = losses.fit_link_poses(s["link_points"], s["target"], labels, N_LINKS)
    for b in range(3):
        T_b, _ = losses.fit_link_poses(s["link_points"], s["target"][b:b + 1], labels[b], N_LINKS)
        torch.testing.assert_close(T_rows[b], T_b[0])
    assert valid.shape == (3, N_LINKS)


def test_depth_loss_counts_only_penetration() -> None:
    s = scene(B=1)
    outside = s["object_pc"] * 1.5
    inside = s["object_pc"] * 0.5
    assert losses.depth_loss(outside, s["object_pc"], s["normals"]).item() == 0.0
    depth = losses.depth_loss(inside, s["object_pc"], s["normals"]).item()
    assert depth == pytest.approx(0.025, rel=1e-6)  # every point 2.5 cm inside its own anchor


def test_kl_and_safe_arccos() -> None:
    mu, logvar = torch.zeros(2, 4), torch.zeros(2, 4)
    assert losses.kl_loss(mu, logvar).item() == 0.0
    mu = torch.ones(2, 4)  # KL = 0.5 * 8 = 4 -> sqrt(17) - 1
    assert losses.kl_loss(mu, logvar).item() == pytest.approx(math.sqrt(17) - 1, rel=1e-6)
    x = torch.tensor([1.0, 0.5, -1.0], requires_grad=True)
    y = losses.safe_arccos(x)
    y.sum().backward()
    torch.testing.assert_close(y.detach(), torch.acos(x.detach()))
    assert bool(torch.isfinite(x.grad).all())


def test_free_bits_leave_a_dimension_below_its_share_uncharged() -> None:
    """Each dimension's batch-mean KL counts as at least free_bits / dims: below that a dimension
    is neither charged nor pulled to the prior; above it for every dimension, the loss is upstream's."""
    g = torch.Generator().manual_seed(0)
    small = (0.05 * torch.randn(6, 4, generator=g)).requires_grad_(True)  # KL about 1e-3 a dimension
    losses.kl_loss(small, torch.zeros(6, 4), free_bits=1.0).backward()
    assert small.grad.abs().max() == 0.0
    assert losses.kl_loss(small, torch.zeros(6, 4), free_bits=1.0).item() == pytest.approx(math.sqrt(1 + 36) - 1)
    big, logvar = 3.0 + torch.randn(6, 4, generator=g), 0.1 * torch.randn(6, 4, generator=g)  # KL >= 2 a dimension
    assert losses.kl_loss(big, logvar, free_bits=1.0).item() == pytest.approx(losses.kl_loss(big, logvar).item())
    mixed = torch.cat([small.detach(), big], dim=1).requires_grad_(True)
    losses.kl_loss(mixed, torch.zeros(6, 8), free_bits=2.0).backward()  # a share of 0.25 nats
    assert mixed.grad[:, :4].abs().max() == 0.0 and mixed.grad[:, 4:].abs().min() > 0


def test_infonce_reproduces_the_class_axis_dim_1_quirk() -> None:
    torch.manual_seed(0)
    B, N = 2, 12
    xyz = torch.randn(B, N, 3)
    phi_1, phi_2 = torch.randn(B, N, 5), torch.randn(B, N, 5)
    w = losses.contrastive_weights(xyz)
    torch.testing.assert_close(w.diagonal(dim1=1, dim2=2), torch.ones(B, N))
    off = w - torch.eye(N)
    torch.testing.assert_close(off.amax(-1), torch.ones(B, N))  # rows normalised by their max
    loss, sim = losses.infonce_loss(phi_1, phi_2, w, temperature=0.1)
    logits = torch.log(w) + sim / 0.1
    column = -torch.log_softmax(logits, dim=1).diagonal(dim1=1, dim2=2).mean()  # over view-1 points
    row = -torch.log_softmax(logits, dim=2).diagonal(dim1=1, dim2=2).mean()
    torch.testing.assert_close(loss, column)
    assert not torch.allclose(loss, row)
    enc = DGCNNEncoder(emb_dim=8, k=4, conv_dims=(8, 8, 8, 8, 8))
    pre, order = losses.pretrain_loss(enc, xyz, xyz + 0.01)
    assert torch.isfinite(pre) and 0 <= order.item() <= 1


def test_a_short_training_run_lowers_the_loss() -> None:
    torch.manual_seed(0)
    cfg = tiny(detach_robot_encoder=False)
    model = build_model(cfg, seed=0)
    s = scene(B=2, dtype=torch.float32)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    batch = dict(D_gt=s["D_gt"], object_pc=s["object_pc"], target_robot_pc=s["target"],
                 link_points=s["link_points"], link_index=s["link_index"], n_links=N_LINKS,
                 surface_points=s["object_pc"], surface_normals=s["normals"], cfg=cfg)

    def step() -> float:
        out = model(s["initial"], s["object_pc"], s["target"],
                    generator=torch.Generator().manual_seed(0))
        loss = losses.training_losses(out, **batch)["total"]
        opt.zero_grad()
        loss.backward()
        losses.drop_nan_gradients(model)
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip_norm)
        opt.step()
        return loss.item()

    history = [step() for _ in range(40)]
    assert all(math.isfinite(v) for v in history)
    assert sum(history[-5:]) / 5 < 0.7 * history[0], history


# ----------------------------------------------------------------------------- upstream weights


def _as_upstream(model: DROGraspNet) -> dict[str, torch.Tensor]:
    """The model's weights renamed to the upstream Network.state_dict() layout, written out from
    upstream's module attributes (docs/baselines.md 1.6) independently of the loader's tables."""
    sd = {k: v.clone() for k, v in model.state_dict().items()}
    up: dict[str, torch.Tensor] = {}

    def bn(dst: str, src: str) -> None:
        for s in BN_KEYS:
            up[f"{dst}.{s}"] = sd[f"{src}.{s}"]

    for mine, theirs in (("robot_encoder", "encoder_robot"), ("object_encoder", "encoder_object")):
        for i in range(5):
            up[f"{theirs}.conv{i + 1}.0.weight"] = sd[f"{mine}.edge_convs.{i}.weight"]
            bn(f"{theirs}.conv{i + 1}.1", f"{mine}.edge_convs.{i}.bn")
        up[f"{theirs}.conv6.0.weight"] = sd[f"{mine}.fuse.weight"]
        bn(f"{theirs}.conv6.1", f"{mine}.fuse.bn")

    def attn(dst: str, src: str) -> None:
        for n, name in enumerate(("q", "k", "v", "out")):
            for p in ("weight", "bias"):
                up[f"{dst}.linears.{n}.{p}"] = sd[f"{src}.{name}.{p}"]

    def norm(dst: str, src: str) -> None:
        up[f"{dst}.a_2"], up[f"{dst}.b_2"] = sd[f"{src}.gain"], sd[f"{src}.bias"]

    def ff(dst: str, src: str) -> None:
        for n in (1, 2):
            for p in ("weight", "bias"):
                up[f"{dst}.w_{n}.{p}"] = sd[f"{src}.fc{n}.{p}"]

    for mine, theirs in (("robot_transformer", "transformer_robot"), ("object_transformer", "transformer_object")):
        e, d = f"{theirs}.model.encoder", f"{theirs}.model.decoder"
        attn(f"{e}.layers.0.self_attn", f"{mine}.context_layers.0.attn")
        ff(f"{e}.layers.0.feed_forward", f"{mine}.context_layers.0.ff")
        norm(f"{e}.layers.0.sublayer.0.norm", f"{mine}.context_layers.0.norm_attn")
        norm(f"{e}.layers.0.sublayer.1.norm", f"{mine}.context_layers.0.norm_ff")
        norm(f"{e}.norm", f"{mine}.context_norm")
        attn(f"{d}.layers.0.self_attn", f"{mine}.query_layers.0.self_attn")
        attn(f"{d}.layers.0.src_attn", f"{mine}.query_layers.0.cross_attn")
        ff(f"{d}.layers.0.feed_forward", f"{mine}.query_layers.0.ff")
        for n, name in enumerate(("norm_self", "norm_cross", "norm_ff")):
            norm(f"{d}.layers.0.sublayer.{n}.norm", f"{mine}.query_layers.0.{name}")
        norm(f"{d}.norm", f"{mine}.query_norm")

    pe = "point_encoder"
    for i in range(4):
        up[f"{pe}.conv{i + 1}.0.weight"] = sd[f"{pe}.edge_convs.{i}.weight"]
        bn(f"{pe}.bn{i + 1}", f"{pe}.edge_convs.{i}.bn")
        bn(f"{pe}.conv{i + 1}.1", f"{pe}.edge_convs.{i}.bn")  # the same BN, stored twice upstream
    up[f"{pe}.conv5.0.weight"] = sd[f"{pe}.fuse.weight"]
    bn(f"{pe}.bn5", f"{pe}.fuse.bn")
    bn(f"{pe}.conv5.1", f"{pe}.fuse.bn")
    up[f"{pe}.linear1.weight"] = sd[f"{pe}.head_fc1.weight"]
    bn(f"{pe}.bn6", f"{pe}.head_bn1")
    up[f"{pe}.linear2.weight"], up[f"{pe}.linear2.bias"] = sd[f"{pe}.head_fc2.weight"], sd[f"{pe}.head_fc2.bias"]
    bn(f"{pe}.bn7", f"{pe}.head_bn2")
    up[f"{pe}.linear3.weight"], up[f"{pe}.linear3.bias"] = sd[f"{pe}.head_out.weight"], sd[f"{pe}.head_out.bias"]

    for mine, theirs in (("block.fc_in", "block.fc_0"), ("block.fc_out", "block.fc_1"),
                         ("mu_head", "fc_mu"), ("logvar_head", "fc_logvar")):
        for p in ("weight", "bias"):
            up[f"latent_encoder.{theirs}.{p}"] = sd[f"latent_encoder.{mine}.{p}"]
    up["latent_encoder.block.shortcut.weight"] = sd["latent_encoder.block.shortcut.weight"]

    up["kernel.mlp.0.weight"] = torch.cat([sd["kernel.first_weight_a"], sd["kernel.first_weight_b"]], 1)
    up["kernel.mlp.0.bias"] = sd["kernel.first_bias"]
    for i, n in enumerate((3, 6)):
        for p in ("weight", "bias"):
            up[f"kernel.mlp.{n}.{p}"] = sd[f"kernel.layers.{i}.{p}"]
    return up


def _trained_stats_model(seed: int) -> DROGraspNet:
    model = build_model(tiny(), seed=seed)
    s = scene(B=2, dtype=torch.float32, seed=seed)
    with torch.no_grad():  # move the BN running statistics off their defaults
        model.train()(s["initial"], s["object_pc"], s["target"])
    return model.eval()


def test_upstream_loader_reproduces_outputs() -> None:
    src, dst = _trained_stats_model(1), _trained_stats_model(2)
    up = _as_upstream(src)
    assert set(up) == set(upstream_key_map(src))
    load_upstream_state_dict(dst, up)
    s = scene(B=2, dtype=torch.float32)
    with torch.no_grad():
        for target in (None, s["target"]):
            a = src(s["initial"], s["object_pc"], target, generator=torch.Generator().manual_seed(5))
            b = dst(s["initial"], s["object_pc"], target, generator=torch.Generator().manual_seed(5))
            assert torch.equal(a["D"], b["D"])
    # the bare stage-1 encoder checkpoint
    enc_up = {k.removeprefix("encoder_robot."): v for k, v in up.items() if k.startswith("encoder_robot.")}
    enc = DGCNNEncoder(32, 8, (8, 8, 16, 16, 32)).eval()
    load_upstream_encoder_state_dict(enc, enc_up)
    x = scene(B=1, dtype=torch.float32)["initial"]
    with torch.no_grad():
        assert torch.equal(enc(x), src.robot_encoder(x))


def test_full_size_upstream_layout() -> None:
    model = DROGraspNet(DROConfig())
    keys = upstream_key_map(model)
    assert len(keys) == 249  # 2x36 encoder + 2x46 transformer + 70 CVAE + 9 latent + 6 kernel
    assert "transformer_object.model.decoder.layers.0.src_attn.linears.3.bias" in keys
    assert "point_encoder.conv3.1.running_var" in keys and "point_encoder.bn7.weight" in keys
    assert model.kernel.first_weight_a.shape == model.kernel.first_weight_b.shape == (300, 576)


def test_upstream_loader_names_the_bad_key() -> None:
    src, dst = _trained_stats_model(1), build_model(tiny(), seed=2)
    good = _as_upstream(src)
    before = {k: v.clone() for k, v in dst.state_dict().items()}
    missing = dict(good)
    del missing["transformer_robot.model.decoder.layers.0.src_attn.linears.2.weight"]
    with pytest.raises(ValueError, match=r"missing key "
                       r"'transformer_robot\.model\.decoder\.layers\.0\.src_attn\.linears\.2\.weight'"):
        load_upstream_state_dict(dst, missing)
    for key, shape in (("encoder_object.conv4.0.weight", (16, 16, 1, 2)), ("kernel.mlp.0.weight", (24, 40))):
        bad = dict(good)
        bad[key] = torch.zeros(shape)
        with pytest.raises(ValueError, match=rf"key '{key}' has shape"):
            load_upstream_state_dict(dst, bad)
    extra = dict(good, **{"network.kernel.mlp.0.bias": torch.zeros(24)})
    with pytest.raises(ValueError, match="unexpected key 'network.kernel.mlp.0.bias'"):
        load_upstream_state_dict(dst, extra)
    alias = dict(good)
    alias["point_encoder.conv2.1.weight"] = alias["point_encoder.conv2.1.weight"] + 1
    with pytest.raises(ValueError, match="point_encoder.conv2.1.weight"):
        load_upstream_state_dict(dst, alias)
    assert all(torch.equal(before[k], v) for k, v in dst.state_dict().items())  # nothing half-loaded
