"""The CMap-CVAE objective (``train_cvae_criterion.py:46-93``, ``VAEAttnCriterion``; docs 3.2).

* KL(q(z|x) || N(0, I)) summed over the latent, averaged over the batch;
* recon per sample = sqrt(sum_i w_i (c_hat_i - c_i)^2 / sum_i w_i) with w_i = exp(alpha c_i),
  averaged over the batch (points in contact weigh more);
* loss = lw_kld(epoch) * KL + lw_recon * recon, where lw_kld is multiplied by ``ann_temp`` at the
  end of every ``ann_per_epochs``-th epoch (``apply_iter``, called after each training epoch).
"""

from __future__ import annotations

import torch
from torch import Tensor

from baselines.gendexgrasp.config import GenDexConfig


def kld_weight(cfg: GenDexConfig, epoch: int) -> float:
    """The KL weight during 0-based ``epoch``: ``apply_iter`` ran after epochs 1, 3, 5, ..."""
    return float(cfg.lw_kld * cfg.ann_temp ** (int(epoch) // cfg.ann_per_epochs))


def kl_divergence(means: Tensor, logvars: Tensor) -> Tensor:
    return (-0.5 * (1 + logvars - means.pow(2) - logvars.exp()).sum(dim=-1)).mean()


def attention_recon(gt: Tensor, pred: Tensor, alpha: float) -> Tensor:
    """Mean over the batch of the exp(alpha c)-weighted RMS error of each sample."""
    w = torch.exp(gt * alpha)
    return torch.sqrt((w * (gt - pred).square()).sum(dim=1) / w.sum(dim=1)).mean()


def cvae_loss(means: Tensor, logvars: Tensor, gt: Tensor, pred: Tensor, cfg: GenDexConfig,
              epoch: int) -> dict[str, Tensor]:
    """``total``, ``recon`` and ``kld`` of one batch (``gt``, ``pred``: (B, N))."""
    kld = kl_divergence(means, logvars)
    recon = attention_recon(gt, pred, cfg.attn_alpha)
    return {"total": kld_weight(cfg, epoch) * kld + cfg.lw_recon * recon, "recon": recon, "kld": kld}
