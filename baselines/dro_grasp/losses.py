"""DRO-Grasp training losses: stage 2 (KL, D, SE(3), depth) and stage-1 contrastive InfoNCE.

Written from docs/baselines.md sections 1.3-1.5 and the upstream code (zhenyuwei2003/DRO-Grasp:
``model/module.py:33-114`` for stage 2, ``:117-164`` and ``utils/pretrain_utils.py`` for stage 1,
``utils/func_utils.py:9-36`` for the depth term), not copied from it.  Multilateration and the
per-link Kabsch fits come from :mod:`baselines.common` (shared with TRO-Grasp).

Deviations from upstream:

* the rotation term uses a *safe* arccos: its value is arccos of the trace term clamped to
  [-1, 1] (as upstream, ``module.py:79-80``), but its gradient is that of arccos at the term
  clamped to [-1 + 1e-6, 1 - 1e-6], so a perfect link (trace 3) gives a zero, not an infinite or
  NaN, gradient;
* links with fewer than 3 points (``per_link_kabsch`` marks them invalid) are left out of the
  SE(3) mean, and their points keep their multilaterated positions in the depth term; upstream
  fits every link of ``links_pc``, however degenerate;
* per-sample links come as a label per point (``link_index`` (N,) or (B, N)) instead of a list
  of per-sample dicts (``se3_transform.py:68-95``); the loops over samples and links are batched;
* the depth term takes the object's surface points and normals as tensors (upstream loads the
  fixed 512-point test file by object name inside the loss, ``func_utils.py:17-24``), and its
  nearest-point search runs without autograd (the gradient through the chosen distance is the
  same as upstream's through ``cdist`` + ``min``);
* the InfoNCE weights use ``torch.cdist`` rather than the norm of the (B, N, N, 3) differences.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from baselines.common.kabsch import per_link_kabsch
from baselines.common.multilateration import multilaterate
from baselines.dro_grasp.config import DROConfig

ARCCOS_GRAD_EPS = 1e-6


# ----------------------------------------------------------------------------- stage 2 terms


def kl_loss(mu: Tensor, logvar: Tensor, free_bits: float = 0.0) -> Tensor:
    """KL(q || N(0, I)) summed over batch *and* latent dims, then pseudo-Huber sqrt(1 + x^2) - 1
    (``module.py:56-58``; the sum, not a mean, is upstream's and sets the 0.01 weight's scale).

    ``free_bits`` > 0 (not upstream; Kingma et al. 2016): nats per sample left uncharged, each
    latent dimension's batch-mean KL counted as at least ``free_bits / dims``, so a dimension that
    carries less than its share costs nothing and gets no pull towards the prior."""
    per_dim = -0.5 * (1 + logvar - mu.pow(2) - logvar.exp())  # (B, L)
    if free_bits > 0:
        kl = per_dim.shape[0] * per_dim.mean(dim=0).clamp(min=free_bits / per_dim.shape[1]).sum()
    else:
        kl = per_dim.sum()
    return torch.sqrt(1 + kl.pow(2)) - 1


def d_loss(D: Tensor, D_gt: Tensor) -> Tensor:
    """Mean absolute error over all (B, N, M) entries (``module.py:63-64``, ``nn.L1Loss()``)."""
    return F.l1_loss(D, D_gt)


def safe_arccos(x: Tensor, eps: float = ARCCOS_GRAD_EPS) -> Tensor:
    """arccos(clamp(x, -1, 1)) with the gradient of arccos(clamp(x, -1 + eps, 1 - eps)).

    Plain arccos has an infinite derivative at +-1, which a link fitted exactly (trace 3) hits;
    upstream's NaN-gradient guard (``module.py:96-103``) then drops the step.  Here the value is
    unchanged and the gradient stays finite (zero beyond the eps band).
    """
    exact = torch.acos(x.clamp(-1.0, 1.0))
    inner = torch.acos(x.clamp(-1.0 + eps, 1.0 - eps))
    return inner + (exact - inner).detach()


def rotation_angle(R_pred: Tensor, R_gt: Tensor) -> Tensor:
    """Geodesic angle (...) between rotations (..., 3, 3): arccos((tr(R_pred^T R_gt) - 1) / 2) with
    the trace clamped to [-1, 3] (``module.py:78-80``)."""
    trace = (R_pred.mT @ R_gt).diagonal(dim1=-2, dim2=-1).sum(-1).clamp(-1.0, 3.0)
    return safe_arccos((trace - 1) / 2)


def fit_link_poses(link_points: Tensor, world_points: Tensor, link_index: Tensor, n_links: int
                   ) -> tuple[Tensor, Tensor]:
    """Per-link Kabsch: T (B, L, 4, 4) link frame -> world and valid (B, L).

    ``link_points`` (N, 3) or (B, N, 3) are the points in their link frames, ``world_points``
    (B, N, 3) the same points in the world, ``link_index`` (N,) (one robot for the batch) or
    (B, N) (a robot per sample, as upstream's batches mix hands, ``CMapDataset.py:85-91``).
    Samples that share a labelling are fitted together by :func:`baselines.common.kabsch.
    per_link_kabsch` (``se3_transform.py:68-115``).
    """
    B, N, _ = world_points.shape
    link_points = link_points.to(world_points.dtype).expand(B, N, 3)
    if link_index.ndim == 1:
        poses = per_link_kabsch(link_points, world_points, link_index, n_links)
        return poses.transforms, poses.valid.unsqueeze(0).expand(B, -1)
    if link_index.shape != (B, N):
        raise ValueError(f"link_index must be (N,) or (B, N) = ({B}, {N}), got {tuple(link_index.shape)}")
    rows, inverse = torch.unique(link_index, dim=0, return_inverse=True)
    order, Ts, valids = [], [], []
    for g in range(rows.shape[0]):
        sel = (inverse == g).nonzero().squeeze(1)
        poses = per_link_kabsch(link_points[sel], world_points[sel], rows[g], n_links)
        order.append(sel)
        Ts.append(poses.transforms)
        valids.append(poses.valid.unsqueeze(0).expand(sel.numel(), -1))
    back = torch.argsort(torch.cat(order))
    return torch.cat(Ts)[back], torch.cat(valids)[back]


def rigidify(T: Tensor, link_points: Tensor, link_index: Tensor) -> Tensor:
    """Each point moved by its link's pose: T (B, L, 4, 4), link_points (N, 3) or (B, N, 3),
    link_index (N,) or (B, N) -> (B, N, 3) (``se3_transform.py:89-90``)."""
    B = T.shape[0]
    N = link_points.shape[-2]
    idx = link_index.to(T.device).long().expand(B, N)
    Tn = T[torch.arange(B, device=T.device).unsqueeze(1), idx]  # (B, N, 4, 4)
    p = link_points.to(T.dtype).expand(B, N, 3)
    return (Tn[..., :3, :3] @ p.unsqueeze(-1)).squeeze(-1) + Tn[..., :3, 3]


def se3_loss(T_pred: Tensor, T_gt: Tensor, valid: Tensor) -> Tensor:
    """Per link |t_pred - t_gt| + angle(R_pred, R_gt); mean over (valid) links, then over the
    batch (``module.py:69-85``)."""
    dt = (T_pred[..., :3, 3] - T_gt[..., :3, 3]).norm(dim=-1)
    per_link = dt + rotation_angle(T_pred[..., :3, :3], T_gt[..., :3, :3])  # (B, L)
    per_link = torch.where(valid, per_link, torch.zeros_like(per_link))
    per_sample = per_link.sum(-1) / valid.sum(-1).clamp_min(1).to(per_link.dtype)
    return per_sample.mean()


def depth_loss(points: Tensor, object_points: Tensor, object_normals: Tensor) -> Tensor:
    """Penetration depth: -mean(min(signed distance, 0)) over all B*N points (``func_utils.py:9-36``).

    The signed distance of p to its nearest object point o is |p - o|, negative when
    (p - o) . n_o < 0 (inside, by the outward normal there).
    """
    with torch.no_grad():
        nearest = torch.cdist(points, object_points.to(points.dtype)).argmin(dim=-1)  # (B, N)
    gather = nearest.unsqueeze(-1).expand(-1, -1, 3)
    o = torch.gather(object_points.to(points.dtype), 1, gather)
    n = torch.gather(object_normals.to(points.dtype), 1, gather)
    diff = points - o
    sign = torch.where((diff * n).sum(-1) >= 0, 1.0, -1.0).to(points.dtype)
    signed = diff.norm(dim=-1) * sign
    return (-signed).clamp(min=0).mean()  # -mean(min(sd, 0)), without a -0.0


def training_losses(out: dict[str, Tensor | None], *, D_gt: Tensor, object_pc: Tensor,
                    target_robot_pc: Tensor, link_points: Tensor, link_index: Tensor, n_links: int,
                    surface_points: Tensor, surface_normals: Tensor, cfg: DROConfig,
                    kl_free_bits: float = 0.0) -> dict[str, Tensor]:
    """The stage-2 loss of ``module.py:33-90``: weighted KL + D + SE(3) + depth, and their sum.

    ``out`` is :meth:`DROGraspNet.forward`'s dict; ``object_pc`` (B, M, 3) the network's object
    cloud (the multilateration anchors); ``target_robot_pc`` (B, N, 3) the grasp-pose robot cloud
    whose link fits are the SE(3) targets; ``link_points``/``link_index`` the robot points in
    their link frames and their links; ``surface_points``/``surface_normals`` (B, M', 3) the
    object's fixed points with outward normals for the depth term.  Returned terms are weighted
    (as upstream logs them); ``kl`` is 0 when ``out`` has no posterior; ``kl_free_bits``:
    :func:`kl_loss`.
    """
    D = out["D"]
    assert D is not None
    mlat = multilaterate(object_pc.to(D.dtype), D)  # (B, N, 3), multilateration.py:43-54
    T_pred, valid = fit_link_poses(link_points, mlat, link_index, n_links)
    T_gt, _ = fit_link_poses(link_points, target_robot_pc.to(D.dtype), link_index, n_links)
    rigid = rigidify(T_pred, link_points, link_index)
    idx = link_index.to(D.device).long().expand(D.shape[0], D.shape[1])
    point_valid = torch.gather(valid, 1, idx)  # (B, N)
    rigid = torch.where(point_valid.unsqueeze(-1), rigid, mlat)

    zero = D.new_zeros(())
    mu, logvar = out.get("mu"), out.get("logvar")
    terms = {
        "kl": cfg.loss_kl_weight * kl_loss(mu, logvar, kl_free_bits) if mu is not None and logvar is not None else zero,
        "d": cfg.loss_d_weight * d_loss(D, D_gt.to(D.dtype)),
        "se3": cfg.loss_se3_weight * se3_loss(T_pred, T_gt, valid),
        "depth": cfg.loss_depth_weight * depth_loss(rigid, surface_points, surface_normals),
    }
    terms["total"] = terms["kl"] + terms["d"] + terms["se3"] + terms["depth"]
    return terms


def drop_nan_gradients(module: nn.Module) -> int:
    """Set every NaN gradient to None, so the optimiser skips that parameter this step
    (``module.py:96-103``); returns how many were dropped.  Call between backward and step."""
    dropped = 0
    for p in module.parameters():
        if p.grad is not None and torch.isnan(p.grad).any():
            p.grad = None
            dropped += 1
    return dropped


# ----------------------------------------------------------------------------- stage 1


def contrastive_weights(xyz: Tensor) -> Tensor:
    """w_ij = tanh(10 d_ij) / max_j tanh(10 d_ij) + delta_ij from one view's points (B, N, 3)
    (``pretrain_utils.py:10-18`` with ``func = tanh(10 x)``, ``module.py:146``)."""
    d = torch.tanh(10 * torch.cdist(xyz, xyz))
    w = d / d.amax(dim=-1, keepdim=True)
    return w + torch.eye(xyz.shape[1], dtype=w.dtype, device=w.device)


def infonce_loss(phi_1: Tensor, phi_2: Tensor, weights: Tensor | None = None,
                 temperature: float = 0.1) -> tuple[Tensor, Tensor]:
    """Point-correspondence InfoNCE between two views' features (B, N, D) (``pretrain_utils.py:21-34``).

    logits_ij = log w_ij + cos(phi_1_i, phi_2_j) / T, and the target of point j is j.  Upstream
    quirk, reproduced: ``F.cross_entropy`` gets the (B, N, N) logits as-is, so its *class axis is
    dim 1*: each view-2 point j is softmaxed over the view-1 points i (a column softmax), while
    the weights were normalised along rows.  Returns (loss, cosine similarity (B, N, N)).
    """
    B, N, _ = phi_1.shape
    similarity = F.normalize(phi_1, dim=2) @ F.normalize(phi_2, dim=2).mT
    logits = similarity / temperature
    if weights is not None:
        logits = torch.log(weights) + logits
    target = torch.arange(N, device=similarity.device).expand(B, N)
    return F.cross_entropy(logits, target), similarity


def mean_order(similarity: Tensor) -> Tensor:
    """Logged pretraining metric: mean fraction of view-2 points more similar than the true match
    (``pretrain_utils.py:37-39``)."""
    order = (similarity > similarity.diagonal(dim1=-2, dim2=-1).unsqueeze(-1)).sum(-1)
    return order.float().mean() / similarity.shape[-1]


def pretrain_loss(encoder: nn.Module, robot_pc_1: Tensor, robot_pc_2: Tensor,
                  temperature: float = 0.1) -> tuple[Tensor, Tensor]:
    """Stage-1 step (``module.py:133-150``): centre both views (grasp q and initial q, same point
    indices), encode, weight by view-1 distances, InfoNCE.  Returns (loss, mean_order)."""
    pc_1 = robot_pc_1 - robot_pc_1.mean(dim=1, keepdim=True)
    pc_2 = robot_pc_2 - robot_pc_2.mean(dim=1, keepdim=True)
    phi_1, phi_2 = encoder(pc_1), encoder(pc_2)
    loss, similarity = infonce_loss(phi_1, phi_2, contrastive_weights(pc_1), temperature)
    return loss, mean_order(similarity)
