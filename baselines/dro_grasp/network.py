"""The DRO-Grasp network: robot cloud + object cloud + latent z -> D(R, O), re-implemented.

Written from docs/baselines.md section 1.2 and the upstream code (zhenyuwei2003/DRO-Grasp; line
numbers as cited there, ``model/network.py:28-115`` for the assembly), not copied from it.
Data flow (``DROGraspNet.forward``):

1. two static-graph DGCNN encoders (separate weights) embed the centred initial-pose robot cloud
   and the object cloud per point (:class:`DGCNNEncoder`);
2. two cross transformers refine each embedding with the other cloud, added residually
   (:class:`CrossTransformer`, ``network.py:58-61``);
3. training: a CVAE posterior reads the grasp-pose robot cloud and the object cloud with their
   refined features and gives mu, logvar (:class:`CVAEPointEncoder`, :class:`LatentEncoder`);
   inference: z ~ N(0, I);
4. a symmetric MLP kernel scores every (robot point, object point) pair into a distance
   (:class:`SymmetricKernel`).

Deviations from upstream (all numerically equivalent unless marked):

* the kernel's first Linear is split into its a- and b-halves and applied per point before the
  pairwise broadcast (exact up to float rounding; about 10x fewer MACs), and chunked over robot
  points instead of 4x4 blocks (``network.py:77-95``);
* the CVAE encoder's first conv is applied to its xyz channels per edge and to the repeated
  centre feature once per point (exact up to rounding; ``encoder.py:167-169`` repeats the 512-d
  feature k times first);
* the 1x1 convolutions run channels-last as Linear maps over (B, N, k, C) with BatchNorm1d on the
  flattened rows (same parameters, statistics and result as Conv2d + BatchNorm2d over
  (B, C, N, k); the conv weights keep their (out, in, 1, 1) shape);
* attention uses ``F.scaled_dot_product_attention`` (same softmax(QK^T/sqrt(d_k))V);
* kNN from :func:`baselines.common.pointcloud.knn` always lists the point itself first;
  upstream's ``-|x|^2 + 2x.y - |y|^2`` top-k includes it only up to rounding (``encoder.py:6-12``);
* the posterior path runs whenever ``target_robot_pc`` is given (upstream: ``mode == 'train'``),
  and the prior z comes from an optional ``torch.Generator`` (upstream: the global RNG);
* z is tiled to the robot and the object point counts separately, so N != M works (upstream
  tiles it to N for both, ``network.py:74-77``, and its block computation assumes N == M);
* dropout with p = 0 in the kernel MLP and the transformer (``mlp.py:63-67``,
  ``transformer.py:20``) is omitted; the transformer's unused ``src_attn`` map is not stored.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.utils.checkpoint import checkpoint

from baselines.common.pointcloud import knn
from baselines.dro_grasp.config import DROConfig
from ggn_bench.api import count_parameters  # noqa: F401  (re-exported)

LRELU_SLOPE = 0.2  # every DGCNN/CVAE activation (encoder.py:45-72, 183-185)


# ----------------------------------------------------------------------------- graph features


def edge_features(xyz: Tensor, k: int) -> Tensor:
    """(B, N, 3) -> (B, N, k, 6): [neighbour xyz, centre xyz] per kNN edge (``encoder.py:15-31``).

    The neighbour's absolute coordinates, not the difference: upstream DGCNN variant
    (``get_graph_feature`` concatenates ``feature`` and ``x``).  The graph is built once from xyz
    and reused by every layer (static graph, unlike the original DGCNN).  Channels last; upstream
    permutes to (B, 6, N, k) for Conv2d.
    """
    B, N, _ = xyz.shape
    idx = knn(xyz, k, include_self=True)  # (B, N, k)
    flat = (idx + torch.arange(B, device=xyz.device).view(B, 1, 1) * N).reshape(-1)
    nbr = xyz.reshape(B * N, 3)[flat].view(B, N, k, 3)
    return torch.cat([nbr, xyz.unsqueeze(2).expand(B, N, k, 3)], dim=-1)


class PointwiseConvBN(nn.Module):
    """1x1 conv (no bias) -> BatchNorm -> LeakyReLU(0.2): one upstream ``nn.Sequential`` conv
    block (``encoder.py:43-72``), applied channels-last.

    A 1x1 Conv2d over (B, C, N, k) is a Linear over the last axis of (B, N, k, C), and BatchNorm2d
    over it normalises each channel over B*N*k, which is BatchNorm1d over the (B*N*k, C) rows (same
    parameters, buffers and running-statistics update).  Channels-last runs as one GEMM and was
    about 1.5x faster on this CPU.  ``weight`` keeps the conv's shape (out, in, 1[, 1]) and init so
    upstream weights load unchanged; ``spatial`` is 2 for Conv2d blocks, 1 for Conv1d ones.
    """

    def __init__(self, c_in: int, c_out: int, spatial: int = 2) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(c_out, c_in, *([1] * spatial)))
        nn.init.kaiming_uniform_(self.weight, a=math.sqrt(5))  # nn.Conv*d's default
        self.bn = nn.BatchNorm1d(c_out)

    def pre_bn(self, x: Tensor) -> Tensor:
        return F.linear(x, self.weight.flatten(1))

    def finish(self, y: Tensor) -> Tensor:
        """BN + LReLU of pre-activations (..., C_out)."""
        shape = y.shape
        y = self.bn(y.reshape(-1, shape[-1])).view(shape)
        return F.leaky_relu(y, LRELU_SLOPE, inplace=True)

    def forward(self, x: Tensor) -> Tensor:
        return self.finish(self.pre_bn(x))


class DGCNNEncoder(nn.Module):
    """Static-graph DGCNN: per-point embeddings (B, N, emb) of a cloud (B, N, 3).

    ``encoder.py:34-103``: one kNN graph (k = 32, self included) on xyz; the five edge convs are
    applied in sequence to the same edge tensor, and after each one its max over the k neighbours
    is kept; the mean over points of the last one is tiled as a global feature; all six are
    concatenated (1536 channels at full size) and fused by a 1x1 Conv1d + BN + LReLU.
    Per-point outputs are permutation-equivariant: the graph, the BN statistics and the global
    mean do not depend on point order.
    """

    def __init__(self, emb_dim: int = 512, k: int = 32,
                 conv_dims: tuple[int, ...] = (64, 64, 128, 256, 512)) -> None:
        super().__init__()
        self.k = k
        ins = (6, *conv_dims[:-1])
        self.edge_convs = nn.ModuleList(PointwiseConvBN(a, b) for a, b in zip(ins, conv_dims))
        self.fuse = PointwiseConvBN(sum(conv_dims) + conv_dims[-1], emb_dim, spatial=1)

    def forward(self, xyz: Tensor) -> Tensor:
        x = edge_features(xyz, self.k)  # (B, N, k, 6)
        pooled = []
        for conv in self.edge_convs:
            x = conv(x)
            pooled.append(x.amax(dim=2))  # (B, N, C)
        global_feat = pooled[-1].mean(dim=1, keepdim=True).expand_as(pooled[-1])
        return self.fuse(torch.cat([*pooled, global_feat], dim=-1))


# ----------------------------------------------------------------------------- cross transformer


class DCPLayerNorm(nn.Module):
    """gain * (x - mean) / (std + eps) + bias with the *unbiased* std and eps outside the root
    (``transformer.py:82-92``, the DCP/annotated-transformer LayerNorm; not ``nn.LayerNorm``)."""

    def __init__(self, dim: int, eps: float = 1e-6) -> None:
        super().__init__()
        self.gain = nn.Parameter(torch.ones(dim))
        self.bias = nn.Parameter(torch.zeros(dim))
        self.eps = eps

    def forward(self, x: Tensor) -> Tensor:
        mean = x.mean(-1, keepdim=True)
        std = x.std(-1, keepdim=True)
        return self.gain * (x - mean) / (std + self.eps) + self.bias


class MultiHeadAttention(nn.Module):
    """Multi-head attention with four biased Linear maps q, k, v, out (``transformer.py:170-200``),
    no mask, no dropout."""

    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.q, self.k, self.v, self.out = (nn.Linear(dim, dim) for _ in range(4))

    def forward(self, query: Tensor, context: Tensor) -> Tensor:
        B, Nq, D = query.shape
        h = self.heads

        def split(x: Tensor) -> Tensor:
            return x.view(B, -1, h, D // h).transpose(1, 2)

        y = F.scaled_dot_product_attention(split(self.q(query)), split(self.k(context)),
                                           split(self.v(context)))
        return self.out(y.transpose(1, 2).reshape(B, Nq, D))


class FeedForward(nn.Module):
    """fc2(relu(fc1(x))) (``transformer.py:203-214``; its identity ``norm`` is dropped)."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: Tensor) -> Tensor:
        return self.fc2(F.relu(self.fc1(x)))


class ContextBlock(nn.Module):
    """Encoder layer on the *other* cloud: pre-norm self-attention and FFN, each residual
    (``transformer.py:150-167``: ``x + sublayer(norm(x))``)."""

    def __init__(self, dim: int, heads: int, ff_dim: int) -> None:
        super().__init__()
        self.norm_attn = DCPLayerNorm(dim)
        self.attn = MultiHeadAttention(dim, heads)
        self.norm_ff = DCPLayerNorm(dim)
        self.ff = FeedForward(dim, ff_dim)

    def forward(self, x: Tensor) -> Tensor:
        h = self.norm_attn(x)
        x = x + self.attn(h, h)
        return x + self.ff(self.norm_ff(x))


class QueryBlock(nn.Module):
    """Decoder layer on the cloud being refined: pre-norm self-attention, cross-attention to the
    encoded other cloud (the memory, not re-normalised), FFN (``transformer.py:124-141``)."""

    def __init__(self, dim: int, heads: int, ff_dim: int) -> None:
        super().__init__()
        self.norm_self = DCPLayerNorm(dim)
        self.self_attn = MultiHeadAttention(dim, heads)
        self.norm_cross = DCPLayerNorm(dim)
        self.cross_attn = MultiHeadAttention(dim, heads)
        self.norm_ff = DCPLayerNorm(dim)
        self.ff = FeedForward(dim, ff_dim)

    def forward(self, x: Tensor, memory: Tensor) -> Tensor:
        h = self.norm_self(x)
        x = x + self.self_attn(h, h)
        x = x + self.cross_attn(self.norm_cross(x), memory)
        return x + self.ff(self.norm_ff(x))


class CrossTransformer(nn.Module):
    """DCP/TAX-Pose encoder-decoder: encode ``context`` (the other cloud), decode ``query``.

    ``transformer.py:15-55``: the robot transformer is called as (robot, object) and runs
    ``model(tgt=object, src=robot)``, i.e. the *object* embedding is encoded with self-attention
    and the *robot* embedding is decoded against it; the object transformer swaps the roles.
    Each stack ends with its own LayerNorm (``:108-117, 150-156``).  The caller adds the output
    to the query embedding (``network.py:58-61``).
    """

    def __init__(self, dim: int, heads: int = 4, ff_dim: int = 1024, blocks: int = 1) -> None:
        super().__init__()
        self.context_layers = nn.ModuleList(ContextBlock(dim, heads, ff_dim) for _ in range(blocks))
        self.context_norm = DCPLayerNorm(dim)
        self.query_layers = nn.ModuleList(QueryBlock(dim, heads, ff_dim) for _ in range(blocks))
        self.query_norm = DCPLayerNorm(dim)

    def forward(self, query: Tensor, context: Tensor) -> Tensor:
        memory = context
        for layer in self.context_layers:
            memory = layer(memory)
        memory = self.context_norm(memory)
        x = query
        for layer in self.query_layers:
            x = layer(x, memory)
        return self.query_norm(x)


# ----------------------------------------------------------------------------- CVAE posterior


class CVAEPointEncoder(nn.Module):
    """DGCNN over the grasp scene (robot at the grasp pose + object) -> a (B, out_dim) code.

    ``encoder.py:106-189``: kNN (k = 20) on xyz; edge feature = [neighbour xyz, centre xyz,
    centre feature repeated over k] (6 + 512 = 518 channels); edge convs 64, 64, 128, 256 with a
    max over k after each; Conv1d 512 -> emb; [max-pool | avg-pool] over points; then
    Linear(no bias) 512 -> BN -> LReLU -> Dropout(0.5) -> Linear 256 -> BN -> LReLU ->
    Dropout(0.5) -> Linear out_dim.  The first conv is split (xyz part per edge, feature part
    per point) because the feature is constant over a point's k edges: same result, about 1/k
    of the MACs and no (B, 518, N, k) tensor.
    """

    def __init__(self, feat_dim: int, emb_dim: int, out_dim: int, k: int = 20,
                 conv_dims: tuple[int, ...] = (64, 64, 128, 256),
                 head_dims: tuple[int, int] = (512, 256), dropout: float = 0.5) -> None:
        super().__init__()
        self.k = k
        ins = (6 + feat_dim, *conv_dims[:-1])
        self.edge_convs = nn.ModuleList(PointwiseConvBN(a, b) for a, b in zip(ins, conv_dims))
        self.fuse = PointwiseConvBN(sum(conv_dims), emb_dim, spatial=1)
        self.head_fc1 = nn.Linear(2 * emb_dim, head_dims[0], bias=False)
        self.head_bn1 = nn.BatchNorm1d(head_dims[0])
        self.head_fc2 = nn.Linear(head_dims[0], head_dims[1])
        self.head_bn2 = nn.BatchNorm1d(head_dims[1])
        self.head_out = nn.Linear(head_dims[1], out_dim)
        self.dropout = nn.Dropout(dropout)

    def _first_conv(self, xyz: Tensor, feat: Tensor) -> Tensor:
        """conv1 of cat([edge xyz (6), feat repeated over k]) without materialising the repeat."""
        block = self.edge_convs[0]
        w = block.weight.flatten(1)  # (64, 6 + F)
        per_edge = F.linear(edge_features(xyz, self.k), w[:, :6])  # (B, P, k, 64)
        per_point = F.linear(feat, w[:, 6:])  # (B, P, 64)
        return block.finish(per_edge + per_point.unsqueeze(2))

    def forward(self, xyz: Tensor, feat: Tensor) -> Tensor:
        x = self._first_conv(xyz, feat)
        pooled = [x.amax(dim=2)]
        for conv in self.edge_convs[1:]:
            x = conv(x)
            pooled.append(x.amax(dim=2))
        h = self.fuse(torch.cat(pooled, dim=-1))  # (B, P, emb)
        g = torch.cat([h.amax(dim=1), h.mean(dim=1)], dim=1)
        g = self.dropout(F.leaky_relu(self.head_bn1(self.head_fc1(g)), LRELU_SLOPE))
        g = self.dropout(F.leaky_relu(self.head_bn2(self.head_fc2(g)), LRELU_SLOPE))
        return self.head_out(g)


class ResidualFC(nn.Module):
    """Pre-activation ResNet FC block (Occupancy-Networks style, ``latent_encoder.py:6-43``):
    shortcut(x) + fc_out(relu(fc_in(relu(x)))), fc_out zero-initialised so the block starts as
    its (linear, bias-free) shortcut."""

    def __init__(self, size_in: int, size_out: int, size_h: int) -> None:
        super().__init__()
        self.fc_in = nn.Linear(size_in, size_h)
        self.fc_out = nn.Linear(size_h, size_out)
        nn.init.zeros_(self.fc_out.weight)
        self.shortcut = nn.Linear(size_in, size_out, bias=False) if size_in != size_out else None

    def forward(self, x: Tensor) -> Tensor:
        dx = self.fc_out(F.relu(self.fc_in(F.relu(x))))
        return (x if self.shortcut is None else self.shortcut(x)) + dx


class LatentEncoder(nn.Module):
    """CVAE code (B, 2*latent) -> mu, logvar (B, latent): ResidualFC 128 -> 256, LReLU(0.2), two
    linear heads (``latent_encoder.py:46-55``; built with dim = 4*latent at ``network.py:42``)."""

    def __init__(self, in_dim: int, dim: int, out_dim: int) -> None:
        super().__init__()
        self.block = ResidualFC(in_dim, dim, dim)
        self.mu_head = nn.Linear(dim, out_dim)
        self.logvar_head = nn.Linear(dim, out_dim)

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        h = F.leaky_relu(self.block(x), LRELU_SLOPE)
        return self.mu_head(h), self.logvar_head(h)


# ----------------------------------------------------------------------------- kernel


class SymmetricKernel(nn.Module):
    """D_ij = softplus((f[a_i, b_j] + f[b_j, a_i]) / 2), f = MLP 2d -> 300 -> 100 -> 1 with ReLU.

    Upstream (``mlp.py:14-23``, ``network.py:76-108``) concatenates every pair and runs f on
    (B*N*M, 2d) rows.  f's first layer is linear, so W1 [a; b] = W1a a + W1b b: the four per-point
    products a W1a^T, a W1b^T, b W1a^T, b W1b^T are computed once (O((N+M) d h)) and broadcast-added
    over pairs; only the later layers run per pair.  The parameters are the two halves of the
    upstream (h1, 2d) weight (``load_upstream_state_dict`` slices it), initialised as that single
    Linear would be (fan-in 2d).  Pairs are evaluated ``chunk`` robot points at a time, so the
    per-pair tensors stay (B, chunk, M, h1); with ``use_checkpoint`` each chunk is recomputed in
    backward, which bounds training memory as well.
    """

    def __init__(self, in_dim: int, hidden: tuple[int, ...] = (300, 100), chunk: int = 128,
                 use_checkpoint: bool = False) -> None:
        super().__init__()
        self.in_dim = in_dim
        self.chunk = chunk
        self.use_checkpoint = use_checkpoint
        h1 = hidden[0]
        full = torch.empty(h1, 2 * in_dim)
        nn.init.kaiming_uniform_(full, a=math.sqrt(5))  # nn.Linear's default, fan_in = 2d
        bound = 1.0 / math.sqrt(2 * in_dim)
        self.first_weight_a = nn.Parameter(full[:, :in_dim].clone())
        self.first_weight_b = nn.Parameter(full[:, in_dim:].clone())
        self.first_bias = nn.Parameter(torch.empty(h1).uniform_(-bound, bound))
        dims = (*hidden, 1)
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))

    def pair_mlp(self, h: Tensor) -> Tensor:
        """f after its first Linear: (..., h1) pre-activations -> (...) scores."""
        h = h.relu_()
        for i, layer in enumerate(self.layers):
            h = layer(h)
            if i < len(self.layers) - 1:
                h = h.relu_()
        return h.squeeze(-1)

    def _chunk(self, a_first: Tensor, a_second: Tensor, b_first: Tensor, b_second: Tensor) -> Tensor:
        v_ab = self.pair_mlp(a_first.unsqueeze(2) + b_second.unsqueeze(1))  # f[a_i, b_j]
        v_ba = self.pair_mlp(b_first.unsqueeze(1) + a_second.unsqueeze(2))  # f[b_j, a_i]
        return F.softplus((v_ab + v_ba) / 2)

    def forward(self, a: Tensor, b: Tensor) -> Tensor:
        """a (B, N, d), b (B, M, d) -> D (B, N, M) >= 0."""
        wa, wb, bias = self.first_weight_a, self.first_weight_b, self.first_bias
        a_first, a_second = a @ wa.T, a @ wb.T  # a as f's first / second argument
        b_first, b_second = b @ wa.T + bias, b @ wb.T + bias  # the bias is added once per pair
        out = []
        for i in range(0, a.shape[1], self.chunk):
            args = (a_first[:, i:i + self.chunk], a_second[:, i:i + self.chunk], b_first, b_second)
            if self.use_checkpoint and torch.is_grad_enabled():
                out.append(checkpoint(self._chunk, *args, use_reentrant=False))
            else:
                out.append(self._chunk(*args))
        return torch.cat(out, dim=1)

    def naive(self, a: Tensor, b: Tensor) -> Tensor:
        """The upstream formulation (concatenate each pair, full first Linear); for tests only."""
        N, M = a.shape[1], b.shape[1]
        a_r = a.unsqueeze(2).expand(-1, -1, M, -1)
        b_r = b.unsqueeze(1).expand(-1, N, -1, -1)
        w = torch.cat([self.first_weight_a, self.first_weight_b], dim=1)
        v1 = self.pair_mlp(F.linear(torch.cat([a_r, b_r], -1), w, self.first_bias))
        v2 = self.pair_mlp(F.linear(torch.cat([b_r, a_r], -1), w, self.first_bias))
        return F.softplus((v1 + v2) / 2)


# ----------------------------------------------------------------------------- the network


class DROGraspNet(nn.Module):
    """D(R, O) predictor (``network.py:28-115``).  Module names are this package's; see
    :func:`load_upstream_state_dict` for the upstream key layout."""

    def __init__(self, cfg: DROConfig | None = None) -> None:
        super().__init__()
        cfg = cfg or DROConfig()
        self.cfg = cfg
        e = cfg.emb_dim
        self.robot_encoder = DGCNNEncoder(e, cfg.k_encoder, cfg.encoder_conv_dims)
        self.object_encoder = DGCNNEncoder(e, cfg.k_encoder, cfg.encoder_conv_dims)
        tf = dict(heads=cfg.transformer_heads, ff_dim=cfg.transformer_ff_dim,
                  blocks=cfg.transformer_blocks)
        self.robot_transformer = CrossTransformer(e, **tf)
        self.object_transformer = CrossTransformer(e, **tf)
        self.point_encoder = CVAEPointEncoder(
            feat_dim=e, emb_dim=e, out_dim=2 * cfg.latent_dim, k=cfg.k_cvae,
            conv_dims=cfg.cvae_conv_dims, head_dims=cfg.cvae_head_dims, dropout=cfg.cvae_dropout)
        self.latent_encoder = LatentEncoder(2 * cfg.latent_dim, 4 * cfg.latent_dim, cfg.latent_dim)
        self.kernel = SymmetricKernel(cfg.kernel_in_dim, cfg.kernel_hidden, cfg.kernel_chunk,
                                      cfg.kernel_checkpoint)

    def embed(self, robot_pc: Tensor, object_pc: Tensor) -> tuple[Tensor, Tensor]:
        """Per-point features after the encoders and the residual cross transformers."""
        robot = self.robot_encoder(robot_pc)
        obj = self.object_encoder(object_pc)
        if self.cfg.detach_robot_encoder:  # pretrained robot encoder (network.py:54-55)
            robot = robot.detach()
        robot_tf = robot + self.robot_transformer(robot, obj)
        object_tf = obj + self.object_transformer(obj, robot)
        return robot_tf, object_tf

    def posterior(self, target_robot_pc: Tensor, object_pc: Tensor, robot_tf: Tensor,
                  object_tf: Tensor) -> tuple[Tensor, Tensor]:
        """mu, logvar from the grasp scene: the target (uncentred) robot cloud followed by the
        object cloud, each point with its refined feature (``network.py:64-68``)."""
        xyz = torch.cat([target_robot_pc, object_pc], dim=1)
        feat = torch.cat([robot_tf, object_tf], dim=1)
        return self.latent_encoder(self.point_encoder(xyz, feat))

    def forward(self, robot_pc: Tensor, object_pc: Tensor, target_robot_pc: Tensor | None = None,
                *, z: Tensor | None = None, generator: torch.Generator | None = None
                ) -> dict[str, Tensor | None]:
        """robot_pc (B, N, 3) initial-pose cloud (centred here if ``cfg.center_robot_pc``),
        object_pc (B, M, 3) object frame, target_robot_pc (B, N, 3) grasp-pose cloud or None.

        With a target: z = mu + exp(logvar / 2) * eps (reparameterised, ``network.py:67-69``).
        Without: z is the given ``z`` (B, latent) or N(0, I) drawn from ``generator``
        (``network.py:72-73``).  Returns {"D": (B, N, M), "mu", "logvar" (None without target),
        "z": (B, latent)}.
        """
        _check_cloud("robot_pc", robot_pc)
        _check_cloud("object_pc", object_pc, batch=robot_pc.shape[0])
        B, dtype, dev = robot_pc.shape[0], robot_pc.dtype, robot_pc.device
        if self.cfg.center_robot_pc:
            robot_pc = robot_pc - robot_pc.mean(dim=1, keepdim=True)
        robot_tf, object_tf = self.embed(robot_pc, object_pc)
        mu = logvar = None
        if target_robot_pc is not None:
            if target_robot_pc.shape != robot_pc.shape:
                raise ValueError(f"target_robot_pc {tuple(target_robot_pc.shape)} must match "
                                 f"robot_pc {tuple(robot_pc.shape)}")
            mu, logvar = self.posterior(target_robot_pc, object_pc, robot_tf, object_tf)
            eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)
            z = mu + torch.exp(0.5 * logvar) * eps
        elif z is None:
            z = torch.randn((B, self.cfg.latent_dim), generator=generator, dtype=dtype, device=dev)
        elif z.shape != (B, self.cfg.latent_dim):
            raise ValueError(f"z must be ({B}, {self.cfg.latent_dim}), got {tuple(z.shape)}")
        a = torch.cat([robot_tf, z.unsqueeze(1).expand(-1, robot_tf.shape[1], -1)], dim=-1)
        b = torch.cat([object_tf, z.unsqueeze(1).expand(-1, object_tf.shape[1], -1)], dim=-1)
        return {"D": self.kernel(a, b), "mu": mu, "logvar": logvar, "z": z}


def _check_cloud(name: str, x: Tensor, batch: int | None = None) -> None:
    if x.ndim != 3 or x.shape[-1] != 3:
        raise ValueError(f"{name} must be (B, N, 3), got {tuple(x.shape)}")
    if batch is not None and x.shape[0] != batch:
        raise ValueError(f"{name} has batch {x.shape[0]}, expected {batch}")


def build_model(cfg: DROConfig | None = None, seed: int | None = None) -> DROGraspNet:
    """A fresh network; with ``seed`` its initial weights depend on the seed only (the global RNG
    is forked, so callers' random streams are untouched)."""
    if seed is None:
        return DROGraspNet(cfg)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return DROGraspNet(cfg)

