"""The CMap-CVAE of GenDexGrasp (``utils_model/PointNetCVAE.py``, docs/baselines.md 3.2).

A PointNet CVAE over an object's contact map: the encoder reads (B, N, 4) = xyz + contact value
and gives the posterior's mean and log-variance (latent 128); the decoder reads the xyz alone and
a latent code and predicts a contact value in (0, 1) per point.  Every layer is a 1x1 Conv1d with
Xavier-normal weights (``:19-21``, ``:56-69``) and PyTorch's default bias; the last layer of every
stack is Conv + BN without ReLU, and the decoder's last layer is Conv + BatchNorm1d(1) + sigmoid
(``:110-113``).  The module and attribute names are upstream's, so upstream's released
``pointnet_cvae_model.pth`` state dict has the same keys (checked in :mod:`.upstream`).

The reparameterisation draws its eps from a ``torch.Generator`` when one is given (upstream:
``torch.randn_like``), so training and validation are deterministic for a seed.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from baselines.gendexgrasp.config import GenDexConfig
from ggn_bench.api import count_parameters  # noqa: F401  (re-exported)


def _stack(dims: tuple[int, ...]) -> tuple[nn.ModuleList, nn.ModuleList]:
    """1x1 convs with Xavier-normal weights and a BN after each (``PointNetCVAE.py:18-21``)."""
    convs, bns = nn.ModuleList(), nn.ModuleList()
    for a, b in zip(dims[:-1], dims[1:]):
        conv = nn.Conv1d(a, b, 1)
        nn.init.xavier_normal_(conv.weight)
        convs.append(conv)
        bns.append(nn.BatchNorm1d(b))
    return convs, bns


def _run(x: Tensor, convs: nn.ModuleList, bns: nn.ModuleList) -> Tensor:
    """Conv-BN-ReLU on every layer but the last, which is Conv-BN (``:26-30``, ``:87-91``)."""
    for i, (conv, bn) in enumerate(zip(convs, bns)):
        x = bn(conv(x))
        if i < len(convs) - 1:
            x = torch.relu(x)
    return x


class PointNetEncoder(nn.Module):
    """(B, N, 4) -> (B, 512): per-point MLP, max-pool (``PointNetCVAE.py:9-34``)."""

    def __init__(self, dims: tuple[int, ...]) -> None:
        super().__init__()
        self.out_dim = dims[-1]
        self.conv_layers, self.bn_layers = _stack(dims)

    def forward(self, x: Tensor) -> Tensor:
        return _run(x.transpose(1, 2), self.conv_layers, self.bn_layers).amax(dim=2)


class PointNetDecoder(nn.Module):
    """(B, N, 3) xyz and (B, latent) z -> (B, N) contact values (``PointNetCVAE.py:37-114``)."""

    def __init__(self, cfg: GenDexConfig) -> None:
        super().__init__()
        self.pointwise_conv_layers, self.pointwise_bn_layers = _stack(cfg.pointwise_dims)
        self.global_conv_layers, self.global_bn_layers = _stack(cfg.global_dims)
        self.decoder_conv_layers, self.decoder_bn_layers = _stack(cfg.decoder_dims)

    def forward(self, xyz: Tensor, z: Tensor) -> Tensor:
        B, N = xyz.shape[:2]
        f = _run(xyz.transpose(1, 2), self.pointwise_conv_layers, self.pointwise_bn_layers)
        g = _run(f, self.global_conv_layers, self.global_bn_layers).amax(dim=2)
        gz = torch.cat([g, z], dim=1).unsqueeze(2).expand(-1, -1, N)
        out = _run(torch.cat([f, gz], dim=1), self.decoder_conv_layers, self.decoder_bn_layers)
        return torch.sigmoid(out).view(B, N)


class PointNetCVAE(nn.Module):
    """The CMap-CVAE: ``forward`` for training (posterior), ``inference`` for sampling."""

    def __init__(self, cfg: GenDexConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.latent_size = cfg.latent_dim
        self.encoder = PointNetEncoder(cfg.encoder_dims)
        self.decoder = PointNetDecoder(cfg)
        self.encoder_z_means = nn.Linear(cfg.encoder_dims[-1], cfg.latent_dim)
        self.encoder_z_logvars = nn.Linear(cfg.encoder_dims[-1], cfg.latent_dim)

    def encode(self, cmap: Tensor) -> tuple[Tensor, Tensor]:
        feat = self.encoder(cmap)
        return self.encoder_z_means(feat), self.encoder_z_logvars(feat)

    def forward(self, cmap: Tensor, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """(B, N, 4) -> (predicted values (B, N), means, logvars, z) (``PointNetCVAE.py:138-148``)."""
        means, logvars = self.encode(cmap)
        std = torch.exp(0.5 * logvars)
        eps = torch.randn(std.shape, generator=generator, dtype=std.dtype, device=std.device)
        z = means + eps * std
        return self.decoder(cmap[:, :, :3], z), means, logvars, z

    def inference(self, xyz: Tensor, z: Tensor) -> Tensor:
        """Contact values (B, N) of object points (B, N, 3) for latent codes z (B, latent)."""
        return self.decoder(xyz, z)


def build_model(cfg: GenDexConfig, seed: int = 0) -> PointNetCVAE:
    """The CVAE with weights initialised from ``seed`` (the caller's global RNG is untouched)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        return PointNetCVAE(cfg)

