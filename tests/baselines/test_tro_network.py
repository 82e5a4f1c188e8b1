"""TRO-Grasp's pieces against hand-computed values: the VQ quantiser (codebook lookup,
straight-through gradient, loss), PointNet++ ball query, SO(3) maps and the edges built from
link poses, one DDIM step, upstream's time-embedding and reused-edge-MLP quirks, and the
upstream key layout of the full-size network."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from baselines.tro_grasp.config import TROConfig, cpu_budget, full
from baselines.tro_grasp.diffusion import (
    GraphBatch,
    ddim_step,
    ddim_timesteps,
    palm_start_index,
    training_loss,
)
from baselines.tro_grasp.network import TROGraspNet, build_model, sinusoidal_embedding
from baselines.tro_grasp.se3 import graph_edges, matrix_to_vec, so3_exp, so3_log, vec_to_matrix
from baselines.tro_grasp.vqvae import VectorQuantizer, ball_query

TINY = TROConfig(name="tiny", n_object_points=64, sa_npoints=(32, 16, 8), sa_radii=(0.4, 0.8, 1.6),
                 sa_nsamples=(8, 8, 8), sa_mlps=((8, 8, 16), (16, 16, 32), (32, 32, 32)), vq_dim=16,
                 vq_embedding_dim=4, vq_codebook=32, decode_points=8, decoder_hidden=(16, 16),
                 vqvae_target_points=64, vqvae_batch_size=4, n_bps_points=12, link_cloud_points=128,
                 width=32, num_layers=2, c_atten_head=16, out_hidden=(16, 8), robot_embed_in=8,
                 n_t_training=2, batch_size=4, lr=1e-3)


def test_quantiser_snaps_to_the_nearest_code_with_a_straight_through_gradient():
    vq = VectorQuantizer(n_e=3, e_dim=2, beta=0.25)
    with torch.no_grad():
        vq.embedding.weight.copy_(torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]]))
    z = torch.tensor([[[0.9, 0.1], [0.1, 1.6], [-0.2, 0.1]]], requires_grad=True)
    loss, z_q, _, idx = vq(z)
    assert idx.tolist() == [[1, 2, 0]]
    assert torch.allclose(z_q.detach(), torch.tensor([[[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]]]))
    # loss = mean((sg[z_q] - z)^2) + beta mean((z_q - sg[z])^2) = 1.25 x the mean squared gap
    gap = (0.01 + 0.01 + 0.01 + 0.16 + 0.04 + 0.01) / 6
    assert loss.item() == pytest.approx(1.25 * gap, rel=1e-5)
    z_q.sum().backward()
    assert torch.allclose(z.grad, torch.ones_like(z))  # straight through: d z_q / d z = I


def test_restart_moves_only_the_named_codes_onto_encoder_tokens():
    vq = VectorQuantizer(n_e=4, e_dim=2, beta=0.25)
    before = vq.embedding.weight.detach().clone()
    tokens = torch.tensor([[3.0, 4.0], [5.0, 6.0], [7.0, 8.0]])
    vq.restart(torch.tensor([1, 3]), tokens, torch.Generator().manual_seed(0))
    w = vq.embedding.weight.detach()
    assert torch.equal(w[[0, 2]], before[[0, 2]])
    for code in (1, 3):
        assert any(torch.equal(w[code], t) for t in tokens)
    _, _, _, idx = vq(tokens[None])
    assert set(idx.flatten().tolist()) <= {1, 3}  # the tokens now pick the restarted codes


def test_quantiser_initialises_the_codebook_uniformly_in_one_over_n():
    vq = VectorQuantizer(n_e=1024, e_dim=16, beta=0.25)
    w = vq.embedding.weight
    assert w.abs().max() <= 1 / 1024 and w.std() > 0.4 / 1024


def test_ball_query_keeps_the_first_points_in_radius_and_pads_with_the_first():
    xyz = torch.tensor([[[0.0, 0, 0], [5.0, 0, 0], [0.1, 0, 0], [0.0, 0.2, 0], [0.05, 0, 0]]])
    idx = ball_query(xyz, xyz[:, :2], radius=0.15, nsample=4)
    assert idx[0, 0].tolist() == [0, 2, 4, 0]  # 3 is at 0.2 > 0.15; padded with the first (0)
    assert idx[0, 1].tolist() == [1, 1, 1, 1]


def test_so3_maps_match_scipy_rotation_vectors():
    r = torch.as_tensor(Rotation.random(200, random_state=3).as_rotvec())
    R = so3_exp(r)
    assert torch.allclose(R, torch.as_tensor(Rotation.from_rotvec(r.numpy()).as_matrix()), atol=1e-12)
    assert torch.allclose(so3_log(R), r, atol=1e-9)
    big = torch.tensor([[0.0, 0.0, 4.0]], dtype=torch.float64)  # wraps to angle 2 pi - 4 about -z
    assert torch.allclose(so3_log(so3_exp(big)), torch.tensor([[0.0, 0.0, 4.0 - 2 * math.pi]], dtype=torch.float64))


def test_edges_are_relative_poses_of_the_given_link_poses():
    gen = torch.Generator().manual_seed(0)
    pose = torch.randn(2, 4, 6, generator=gen, dtype=torch.float64)
    patches = torch.randn(2, 3, 3, generator=gen, dtype=torch.float64)
    e_or, e_rr = graph_edges(pose, patches)
    T = vec_to_matrix(pose)
    for b in range(2):
        for lk in range(4):
            inv = torch.linalg.inv(T[b, lk])
            for m in range(4):
                assert torch.allclose(e_rr[b, lk, m], matrix_to_vec(inv @ T[b, m]), atol=1e-9)
            for p in range(3):
                Tp = torch.eye(4, dtype=torch.float64)
                Tp[:3, 3] = patches[b, p]
                assert torch.allclose(e_or[b, lk, p], matrix_to_vec(inv @ Tp), atol=1e-9)
    assert torch.allclose(e_rr.diagonal(dim1=1, dim2=2), torch.zeros(2, 6, 4, dtype=torch.float64), atol=1e-12)


def test_one_ddim_step_matches_the_hand_computed_value():
    # x_t = 1, eps = 0.5, a_t = 0.5, a_prev = 0.8, eta 1, lambda 0.2, z = 1:
    # x0 = (1 - sqrt(.5) * .5) / sqrt(.5) = 0.914214; sigma = sqrt(.2/.5 * (1 - .5/.8)) = sqrt(.15)
    # x_prev = sqrt(.8) x0 + sqrt(1 - .8 - .15) * .5 + .2 * sqrt(.15) * 1 = 0.817697 + 0.111803 + 0.077460 = 1.006960
    one = torch.tensor([1.0], dtype=torch.float64)
    x_prev, x0 = ddim_step(one, 0.5 * one, torch.tensor(0.5, dtype=torch.float64),
                           torch.tensor(0.8, dtype=torch.float64), 1.0, 0.2, one)
    assert x0.item() == pytest.approx(0.9142136, abs=1e-6)
    assert x_prev.item() == pytest.approx(1.0069604, abs=1e-6)
    # the last step (a_prev = 1) has no noise: x_prev = x0 whatever z is
    last, x0 = ddim_step(one, 0.5 * one, torch.tensor(0.5, dtype=torch.float64), torch.tensor(1.0, dtype=torch.float64),
                         1.0, 0.2, 100 * one)
    assert last.item() == pytest.approx(x0.item(), abs=1e-12)


def test_schedule_ddim_times_and_palm_start_are_upstreams():
    steps = ddim_timesteps(1000, 20)
    assert steps.tolist() == list(range(999, -1, -50))
    model = TROGraspNet(TINY)
    assert model.betas[0].item() == pytest.approx(1e-4) and model.betas[-1].item() == pytest.approx(0.02)
    assert torch.allclose(model.alpha_bars, torch.cumprod(1 - model.betas, 0), rtol=1e-4)
    i = palm_start_index(model, steps)
    assert (i, int(steps[i])) == (8, 599)  # t* = 583 -> start at 599, the last 12 steps


def test_time_embedding_uses_the_even_frequencies_for_sin_and_cos():
    emb = sinusoidal_embedding(1000, 200)
    t = 7.0
    for i in (0, 3, 10):
        f = 10000 ** (-2 * (2 * i) / 200)
        assert emb[7, 2 * i].item() == pytest.approx(math.sin(t * f), abs=1e-6)
        assert emb[7, 2 * i + 1].item() == pytest.approx(math.cos(t * f), abs=1e-6)


def tiny_batch(cfg: TROConfig, B: int = 2, gen: torch.Generator | None = None) -> GraphBatch:
    gen = gen or torch.Generator().manual_seed(1)
    L = cfg.max_link_node
    mask = torch.zeros(B, L, dtype=torch.bool)
    mask[:, :7] = True
    return GraphBatch(object_pc=torch.randn(B, cfg.n_object_points, 3, generator=gen) * 0.05,
                      link_feats=torch.rand(B, L, cfg.link_embed_dim, generator=gen) * mask[..., None],
                      mask=mask, target=torch.randn(B, L, 6, generator=gen) * 0.05 * mask[..., None])


def test_rr_edge_update_reuses_the_or_edge_mlp_as_upstream():
    model = build_model(TINY, seed=0)
    model.train()
    model.vqvae.eval()
    training_loss(model, tiny_batch(TINY), torch.Generator().manual_seed(0))["total"].backward()
    layer = model.denoiser.graph_layers[0]
    assert all(p.grad is None for p in layer.rr_edge_out.parameters())  # exists, never used
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in layer.or_edge_out.parameters())
    assert all(p.grad is None for p in model.vqvae.parameters())  # frozen


def test_denoiser_reads_only_the_first_robot_embed_in_channels_of_the_link_embedding():
    model = build_model(TINY, seed=0).eval()
    b = tiny_batch(TINY)
    nodes, _, _ = model.object_nodes(b.object_pc)
    L = TINY.max_link_node
    vr = torch.randn(2, L, 6 + TINY.link_embed_dim)
    e_or, e_rr = graph_edges(vr[..., :6], nodes[..., :3])
    t = torch.tensor([10, 500])
    out = model.denoiser(nodes, vr, e_or, e_rr, t)
    vr2 = vr.clone()
    vr2[..., 6 + TINY.robot_embed_in:] = 7.0
    assert torch.equal(out, model.denoiser(nodes, vr2, e_or, e_rr, t))
    vr2[..., 6] += 1.0
    assert not torch.allclose(out, model.denoiser(nodes, vr2, e_or, e_rr, t))


def test_full_size_parameters_follow_upstreams_key_layout():
    state = TROGraspNet(full()).state_dict()
    expected = {  # names and shapes read off upstream's modules (model/denoiser.py, vqvae/pn2.py, tro_graph.py)
        "vqvae.pn2.sa1.mlp_convs.0.weight": (64, 3, 1, 1), "vqvae.pn2.sa2.mlp_convs.0.weight": (128, 131, 1, 1),
        "vqvae.pn2.sa3.mlp_bns.2.running_var": (512,), "vqvae.pn2.conv6.weight": (64, 512, 1),
        "vqvae.pn2.fc3.weight": (120, 512), "vqvae.vector_quantization.embedding.weight": (1024, 16),
        "link_token_encoder.0.weight": (128, 128), "link_token_encoder.2.bias": (128,),
        "denoiser.t_embed": (1000, 200), "denoiser.V_object_in_layers.2.weight": (384, 64),
        "denoiser.V_robot_in_layers.2.weight": (384, 64), "denoiser.E_rr_in_layers.1.weight": (384, 3),
        "denoiser.graph_layers.5.e_or_binding_fc.0.weight": (384, 584),
        "denoiser.graph_layers.0.or_value_fc.0.weight": (384, 1152),
        "denoiser.graph_layers.3.rr_edge_out.2.weight": (384, 384),
        "denoiser.graph_layers.2.or_out.0.weight": (384, 768),
        "denoiser.v_robot_wide_fc.weight": (384, 2688),
        "denoiser.v_robot_output_module.1.layers.1.1.weight": (128,),
        "denoiser.v_robot_output_module.0.out_fc0.weight": (3, 771),
        "betas": (1000,), "alphas": (1000,), "alpha_bars": (1000,),
    }
    for k, shape in expected.items():
        assert tuple(state[k].shape) == shape, k
    assert not any(k.startswith("denoiser.graph_layers.6.") for k in state)


def test_cpu_budget_lists_every_change_it_makes():
    base, cpu = full().to_dict(), cpu_budget().to_dict()
    changed = sorted(k for k in base if k not in ("name", "deviations") and base[k] != cpu[k])
    text = " ".join(cpu["deviations"])
    for k in changed:
        assert k.split("_")[0] in text or k in text, k
    assert np.isfinite(cpu_budget().link_embed_dim)
