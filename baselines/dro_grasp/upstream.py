"""Loading upstream DRO-Grasp weights (``network.state_dict()`` of ``model/network.py``, baselines.md 1.6)
into :class:`~baselines.dro_grasp.network.DROGraspNet`: every key and shape checked, none ignored."""

from __future__ import annotations

import re

import torch
from torch import Tensor

from baselines.dro_grasp.network import DGCNNEncoder, DROGraspNet

# ----------------------------------------------------------------------------- upstream weights
# Upstream key layout (docs/baselines.md 1.6; module attributes of model/network.py:31-44):
# encoder_{robot,object}.conv{1..6}.{0 conv,1 BN}; transformer_{robot,object}.model.{encoder,
# decoder}.layers.n.{self_attn,src_attn}.linears.{0 q,1 k,2 v,3 out}, .feed_forward.w_{1,2},
# .sublayer.i.norm.{a_2,b_2}, {encoder,decoder}.norm; point_encoder.{conv1..5.0, bn1..5 (also
# stored again as conv1..5.1: the same BN module sits in two places), linear1..3, bn6, bn7};
# latent_encoder.{block.fc_0, block.fc_1, block.shortcut, fc_mu, fc_logvar}; kernel.mlp.{0,3,6}.

_KERNEL_W1 = "kernel.mlp.0.weight"
_BN = r"(weight|bias|running_mean|running_var|num_batches_tracked)"


def _encoder_rules(n_edge: int) -> list[tuple[str, list[str]]]:
    return [(r"edge_convs\.(\d+)\.weight", ["conv{i1}.0.weight"]),
            (rf"edge_convs\.(\d+)\.bn\.{_BN}", ["conv{i1}.1.{g2}"]),
            (r"fuse\.weight", [f"conv{n_edge + 1}.0.weight"]),
            (rf"fuse\.bn\.{_BN}", [f"conv{n_edge + 1}.1.{{g1}}"])]


_ATTN = {"q": "0", "k": "1", "v": "2", "out": "3"}
_TRANSFORMER_RULES: list[tuple[str, list[str]]] = [
    (r"context_layers\.(\d+)\.attn\.(q|k|v|out)\.(weight|bias)",
     ["encoder.layers.{g1}.self_attn.linears.{attn2}.{g3}"]),
    (r"context_layers\.(\d+)\.ff\.fc(1|2)\.(weight|bias)", ["encoder.layers.{g1}.feed_forward.w_{g2}.{g3}"]),
    (r"context_layers\.(\d+)\.norm_attn\.(gain|bias)", ["encoder.layers.{g1}.sublayer.0.norm.{ln2}"]),
    (r"context_layers\.(\d+)\.norm_ff\.(gain|bias)", ["encoder.layers.{g1}.sublayer.1.norm.{ln2}"]),
    (r"context_norm\.(gain|bias)", ["encoder.norm.{ln1}"]),
    (r"query_layers\.(\d+)\.self_attn\.(q|k|v|out)\.(weight|bias)",
     ["decoder.layers.{g1}.self_attn.linears.{attn2}.{g3}"]),
    (r"query_layers\.(\d+)\.cross_attn\.(q|k|v|out)\.(weight|bias)",
     ["decoder.layers.{g1}.src_attn.linears.{attn2}.{g3}"]),
    (r"query_layers\.(\d+)\.ff\.fc(1|2)\.(weight|bias)", ["decoder.layers.{g1}.feed_forward.w_{g2}.{g3}"]),
    (r"query_layers\.(\d+)\.norm_self\.(gain|bias)", ["decoder.layers.{g1}.sublayer.0.norm.{ln2}"]),
    (r"query_layers\.(\d+)\.norm_cross\.(gain|bias)", ["decoder.layers.{g1}.sublayer.1.norm.{ln2}"]),
    (r"query_layers\.(\d+)\.norm_ff\.(gain|bias)", ["decoder.layers.{g1}.sublayer.2.norm.{ln2}"]),
    (r"query_norm\.(gain|bias)", ["decoder.norm.{ln1}"]),
]


def _point_encoder_rules(n_edge: int) -> list[tuple[str, list[str]]]:
    f = n_edge + 1
    return [(r"edge_convs\.(\d+)\.weight", ["conv{i1}.0.weight"]),
            (rf"edge_convs\.(\d+)\.bn\.{_BN}", ["bn{i1}.{g2}", "conv{i1}.1.{g2}"]),
            (r"fuse\.weight", [f"conv{f}.0.weight"]),
            (rf"fuse\.bn\.{_BN}", [f"bn{f}.{{g1}}", f"conv{f}.1.{{g1}}"]),
            (r"head_fc1\.weight", ["linear1.weight"]),
            (rf"head_bn1\.{_BN}", [f"bn{f + 1}.{{g1}}"]),
            (r"head_fc2\.(weight|bias)", ["linear2.{g1}"]),
            (rf"head_bn2\.{_BN}", [f"bn{f + 2}.{{g1}}"]),
            (r"head_out\.(weight|bias)", ["linear3.{g1}"])]


_LATENT_RULES: list[tuple[str, list[str]]] = [
    (r"block\.fc_in\.(weight|bias)", ["block.fc_0.{g1}"]),
    (r"block\.fc_out\.(weight|bias)", ["block.fc_1.{g1}"]),
    (r"block\.shortcut\.weight", ["block.shortcut.weight"]),
    (r"mu_head\.(weight|bias)", ["fc_mu.{g1}"]),
    (r"logvar_head\.(weight|bias)", ["fc_logvar.{g1}"]),
]
_KERNEL_RULES: list[tuple[str, list[str]]] = [
    (r"first_bias", ["mlp.0.bias"]),
    (r"layers\.(\d+)\.(weight|bias)", ["mlp.{k1}.{g2}"]),  # Linear, ReLU, Dropout triples
]


def _apply_rules(rel: str, rules: list[tuple[str, list[str]]]) -> list[str] | None:
    for pattern, templates in rules:
        m = re.fullmatch(pattern, rel)
        if m is None:
            continue
        fields: dict[str, str] = {}
        for n, g in enumerate(m.groups(), start=1):
            fields[f"g{n}"] = g
            if g.isdigit():
                fields[f"i{n}"] = str(int(g) + 1)
                fields[f"k{n}"] = str(3 * (int(g) + 1))
            fields[f"attn{n}"] = _ATTN.get(g, "")
            fields[f"ln{n}"] = {"gain": "a_2", "bias": "b_2"}.get(g, "")
        return [t.format(**fields) for t in templates]
    return None


def _submodule_rules(model: DROGraspNet) -> dict[str, tuple[str, list[tuple[str, list[str]]]]]:
    """my submodule name -> (upstream prefix, rules for keys relative to it)."""
    n_enc = len(model.robot_encoder.edge_convs)
    n_cvae = len(model.point_encoder.edge_convs)
    return {
        "robot_encoder": ("encoder_robot.", _encoder_rules(n_enc)),
        "object_encoder": ("encoder_object.", _encoder_rules(n_enc)),
        "robot_transformer": ("transformer_robot.model.", _TRANSFORMER_RULES),
        "object_transformer": ("transformer_object.model.", _TRANSFORMER_RULES),
        "point_encoder": ("point_encoder.", _point_encoder_rules(n_cvae)),
        "latent_encoder": ("latent_encoder.", _LATENT_RULES),
        "kernel": ("kernel.", _KERNEL_RULES),
    }


def upstream_key_map(model: DROGraspNet) -> dict[str, str]:
    """Every upstream checkpoint key -> the key of ``model.state_dict()`` it fills.

    ``kernel.mlp.0.weight`` maps to the marker ``"kernel.first_weight_a|kernel.first_weight_b"``
    (its two column halves).  Two upstream keys may fill the same key (the CVAE BN aliases).
    """
    rules = _submodule_rules(model)
    out: dict[str, str] = {}
    for key in model.state_dict():
        if key in ("kernel.first_weight_a", "kernel.first_weight_b"):
            out[_KERNEL_W1] = "kernel.first_weight_a|kernel.first_weight_b"
            continue
        sub, _, rel = key.partition(".")
        prefix, sub_rules = rules[sub]
        ups = _apply_rules(rel, sub_rules)
        if ups is None:
            raise RuntimeError(f"no upstream name for parameter {key!r} (mapping out of date)")
        for up in ups:
            out[prefix + up] = key
    return out


def _convert(expected: dict[str, str], mine: dict[str, Tensor], state_dict: dict[str, Tensor],
             what: str) -> dict[str, Tensor]:
    """Check ``state_dict`` against the expected upstream keys and build a state dict of ours."""
    for key in expected:
        if key not in state_dict:
            raise ValueError(f"{what}: missing key {key!r}")
    for key in state_dict:
        if key not in expected:
            raise ValueError(f"{what}: unexpected key {key!r}")
    new: dict[str, Tensor] = {}
    for up, my in expected.items():
        value = state_dict[up]
        if not isinstance(value, Tensor):
            raise ValueError(f"{what}: key {up!r} holds {type(value).__name__}, not a tensor")
        if up == _KERNEL_W1:
            wa, wb = mine["kernel.first_weight_a"], mine["kernel.first_weight_b"]
            want = (wa.shape[0], wa.shape[1] + wb.shape[1])
            if tuple(value.shape) != want:
                raise ValueError(f"{what}: key {up!r} has shape {tuple(value.shape)}, expected {want}")
            new["kernel.first_weight_a"] = value[:, :wa.shape[1]]
            new["kernel.first_weight_b"] = value[:, wa.shape[1]:]
            continue
        if value.shape != mine[my].shape:
            raise ValueError(f"{what}: key {up!r} has shape {tuple(value.shape)}, "
                             f"expected {tuple(mine[my].shape)}")
        if my in new and not torch.equal(new[my], value):
            raise ValueError(f"{what}: key {up!r} differs from its alias (same upstream BN module)")
        new[my] = value
    return new


def load_upstream_state_dict(model: DROGraspNet, state_dict: dict[str, Tensor]) -> None:
    """Load an upstream ``Network.state_dict()`` (``epoch_k.pth``, ``module.py:110``) into ``model``.

    Every key is checked: a missing, unexpected or wrongly shaped key raises ValueError naming
    it (missing keys are reported first, then unexpected ones, then shapes).  The kernel's single
    first Linear (h1, 2d) is sliced into its a- and b-halves.  The model's config must match the
    checkpoint's sizes (upstream: ``DROConfig()``).
    """
    mine = model.state_dict()
    new = _convert(upstream_key_map(model), mine, state_dict, "upstream DRO-Grasp state dict")
    model.load_state_dict(new, strict=True)


def load_upstream_encoder_state_dict(encoder: DGCNNEncoder, state_dict: dict[str, Tensor]) -> None:
    """Load the stage-1 checkpoint (a bare upstream ``Encoder.state_dict()``, ``network.py:15-25``,
    e.g. ``pretrain_3robots.pth``) into one :class:`DGCNNEncoder`, with the same checks."""
    rules = _encoder_rules(len(encoder.edge_convs))
    expected: dict[str, str] = {}
    for key in encoder.state_dict():
        ups = _apply_rules(key, rules)
        if ups is None:
            raise RuntimeError(f"no upstream name for parameter {key!r}")
        expected.update(dict.fromkeys(ups, key))
    new = _convert(expected, encoder.state_dict(), state_dict, "upstream DRO-Grasp encoder state dict")
    encoder.load_state_dict(new, strict=True)
