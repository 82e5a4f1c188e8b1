"""TRO-Grasp's object tokeniser: a PointNet++ encoder with a vector-quantised patch feature.

Upstream (``TRO:model/vqvae/vq_vae.py``, ``pn2.py:16-20,57-68``; ``pn2_utils.py`` and
``quantizer.py`` are described in the shared method notes 2.1): three set-abstraction levels
(FPS centres, ball query, shared MLP of 1x1 Conv2d + BN + ReLU on [grouped xyz - centre, grouped
features], max over the group), a Conv1d to the 64-d patch feature, each feature split into 4
tokens of 16 snapped to a 1024 x 16 codebook (straight-through), and a decoder of 40 offset
points per patch (fc 64 -> 256 -> 512 -> 120) trained with a bidirectional Chamfer distance.

Implementation notes (same maths, torch only):

* FPS starts at index 0 (torch_cluster ``random_start=False``, ``pn2_utils.py:134``) and keeps
  the lowest index on ties (:func:`baselines.common.pointcloud.fps`);
* ball query keeps the first ``nsample`` in-radius points in index order, padding with the
  first of them (``pn2_utils.py:92-112``); "in radius" is squared distance <= r^2;
* the quantiser is the VQ-VAE one with upstream's constructor ``(n_e, e_dim, beta)``: codebook
  init U(-1/n_e, 1/n_e), loss = mean((sg[z_q] - z)^2) + beta * mean((z_q - sg[z])^2),
  z_q = z + sg[z_q - z].  ``quantizer.py`` is published only as bytecode; this is the layout
  its constructor, init and beta imply (the shared notes cite ``quantizer.py:23,45-63``);
* the Chamfer distance is chamferdist's default reduction: squared nearest distances summed
  over points, both directions added, averaged over the batch.

Module and parameter names follow upstream (``pn2.sa1.mlp_convs.0``, ``vector_quantization.
embedding``, ...), so an upstream ``vqvae.*`` state dict maps one to one.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from baselines.common.pointcloud import fps
from baselines.tro_grasp.config import TROConfig


def ball_query(xyz: Tensor, centres: Tensor, radius: float, nsample: int) -> Tensor:
    """(B, S, nsample) indices into ``xyz`` (B, N, 3): the first in-radius points of each centre
    in index order, the rest padded with the first one (the centre itself is always in radius
    when it is a point of ``xyz``)."""
    B, N, _ = xyz.shape
    d2 = torch.cdist(centres, xyz).square()  # (B, S, N)
    idx = torch.arange(N, device=xyz.device).expand(B, centres.shape[1], N)
    idx = torch.where(d2 > radius * radius, N, idx)
    idx = idx.sort(dim=-1).values[..., :nsample]
    first = idx[..., :1].expand_as(idx)
    return torch.where(idx == N, first, idx)


def _gather(x: Tensor, idx: Tensor) -> Tensor:
    """x (B, N, C) gathered at idx (B, ...) -> (B, ..., C)."""
    B = x.shape[0]
    flat = idx.reshape(B, -1)
    out = torch.gather(x, 1, flat.unsqueeze(-1).expand(-1, -1, x.shape[-1]))
    return out.reshape(*idx.shape, x.shape[-1])


class SetAbstraction(nn.Module):
    """One PointNet++ level (``PointNetSetAbstraction``, group_all False)."""

    def __init__(self, npoint: int, radius: float, nsample: int, in_channel: int, mlp: tuple[int, ...]) -> None:
        super().__init__()
        self.npoint, self.radius, self.nsample = npoint, radius, nsample
        self.mlp_convs = nn.ModuleList()
        self.mlp_bns = nn.ModuleList()
        last = in_channel
        for out in mlp:
            self.mlp_convs.append(nn.Conv2d(last, out, 1))
            self.mlp_bns.append(nn.BatchNorm2d(out))
            last = out

    def forward(self, xyz: Tensor, feats: Tensor | None) -> tuple[Tensor, Tensor]:
        """xyz (B, N, 3), feats (B, N, C) or None -> centres (B, S, 3), features (B, S, C')."""
        centres = _gather(xyz, fps(xyz.detach(), self.npoint, start=0))
        group = ball_query(xyz.detach(), centres.detach(), self.radius, self.nsample)  # (B, S, K)
        x = _gather(xyz, group) - centres.unsqueeze(2)
        if feats is not None:
            x = torch.cat([x, _gather(feats, group)], -1)
        x = x.permute(0, 3, 2, 1)  # (B, C, K, S), upstream's layout
        for conv, bn in zip(self.mlp_convs, self.mlp_bns):
            x = F.relu(bn(conv(x)))
        return centres, x.amax(dim=2).permute(0, 2, 1)


class PN2(nn.Module):
    """The encoder (three set abstractions + conv6) and the patch decoder (fc1-fc3)."""

    def __init__(self, cfg: TROConfig) -> None:
        super().__init__()
        self.cfg = cfg
        dims = [0] + [m[-1] for m in cfg.sa_mlps]
        for i in range(len(cfg.sa_npoints)):
            setattr(self, f"sa{i + 1}", SetAbstraction(cfg.sa_npoints[i], cfg.sa_radii[i], cfg.sa_nsamples[i],
                                                        3 + dims[i], cfg.sa_mlps[i]))
        self.conv6 = nn.Conv1d(dims[-1], cfg.vq_dim, 1)
        h1, h2 = cfg.decoder_hidden
        self.fc1 = nn.Linear(cfg.vq_dim, h1)
        self.fc2 = nn.Linear(h1, h2)
        self.fc3 = nn.Linear(h2, cfg.decode_points * 3)

    def encode(self, xyz: Tensor) -> tuple[Tensor, Tensor]:
        """(B, N, 3) -> patch features (B, P, vq_dim) and patch centres (B, P, 3)."""
        feats = None
        for i in range(len(self.cfg.sa_npoints)):
            xyz, feats = getattr(self, f"sa{i + 1}")(xyz, feats)
        return self.conv6(feats.transpose(1, 2)).transpose(1, 2), xyz

    def decode(self, z: Tensor) -> Tensor:
        """(B, P, vq_dim) -> offsets (B, P, decode_points, 3)."""
        x = self.fc3(F.relu(self.fc2(F.relu(self.fc1(z)))))
        return x.reshape(*z.shape[:2], self.cfg.decode_points, 3)


class VectorQuantizer(nn.Module):
    """Nearest-codebook quantisation with the straight-through gradient."""

    def __init__(self, n_e: int, e_dim: int, beta: float) -> None:
        super().__init__()
        self.n_e, self.e_dim, self.beta = n_e, e_dim, beta
        self.embedding = nn.Embedding(n_e, e_dim)
        self.embedding.weight.data.uniform_(-1.0 / n_e, 1.0 / n_e)

    def forward(self, z: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """z (..., e_dim) -> (loss, z_q (straight-through), perplexity, codebook indices)."""
        flat = z.reshape(-1, self.e_dim)
        w = self.embedding.weight
        d = flat.square().sum(1, keepdim=True) + w.square().sum(1) - 2 * flat @ w.t()
        idx = d.argmin(dim=1)
        z_q = w[idx].reshape(z.shape)
        loss = torch.mean((z_q.detach() - z) ** 2) + self.beta * torch.mean((z_q - z.detach()) ** 2)
        z_st = z + (z_q - z).detach()
        counts = torch.bincount(idx, minlength=self.n_e).to(z.dtype) / max(len(idx), 1)
        perplexity = torch.exp(-(counts * torch.log(counts + 1e-10)).sum())
        return loss, z_st, perplexity, idx.reshape(z.shape[:-1])

    @torch.no_grad()
    def restart(self, codes: Tensor, z: Tensor, gen: torch.Generator) -> None:
        """Move ``codes`` onto encoder outputs drawn from ``z`` (n, e_dim): the random restart of
        unused codes (Dhariwal et al. 2020, Jukebox, section 2.4; not in upstream's quantiser), so a
        code the encoder never picks is moved to where the encoder's outputs are."""
        if len(codes) and len(z):
            pick = torch.randint(len(z), (len(codes),), generator=gen)
            self.embedding.weight[codes.to(self.embedding.weight.device)] = z[pick.to(z.device)].to(
                self.embedding.weight.dtype)


def chamfer(a: Tensor, b: Tensor) -> Tensor:
    """Bidirectional Chamfer (B, N, 3) vs (B, M, 3): sums of squared nearest distances, mean over B."""
    d = torch.cdist(a, b).square()
    return (d.amin(2).sum(1) + d.amin(1).sum(1)).mean()


class VQVAE(nn.Module):
    def __init__(self, cfg: TROConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.pn2 = PN2(cfg)
        self.vector_quantization = VectorQuantizer(cfg.vq_codebook, cfg.vq_embedding_dim, cfg.vq_beta)

    def encode(self, pcs: Tensor) -> dict[str, Tensor]:
        """Normalised clouds (B, N, 3) -> {"z_q": (B, P, vq_dim), "xyz": (B, P, 3), "loss", "perplexity",
        "indices" (the code of every token), "tokens" (the encoder's tokens, detached)}."""
        z_e, xyz = self.pn2.encode(pcs)
        B, P, _ = z_e.shape
        tokens = z_e.reshape(B, self.cfg.vq_tokens * P, -1)
        loss, z_q, perplexity, idx = self.vector_quantization(tokens)
        return {"z_q": z_q.reshape(B, P, -1), "xyz": xyz, "loss": loss, "perplexity": perplexity,
                "indices": idx.reshape(-1), "tokens": tokens.detach().reshape(-1, tokens.shape[-1])}

    def pretrain_loss(self, pcs: Tensor) -> dict[str, Tensor]:
        """The autoencoder objective: Chamfer(reconstruction, input) + the quantiser loss."""
        enc = self.encode(pcs)
        recon = (self.pn2.decode(enc["z_q"]) + enc["xyz"].unsqueeze(2)).reshape(pcs.shape[0], -1, 3)
        cd = chamfer(recon, pcs)
        return {"total": cd + enc["loss"], "chamfer": cd, "embedding": enc["loss"], "perplexity": enc["perplexity"],
                "indices": enc["indices"], "tokens": enc["tokens"]}
