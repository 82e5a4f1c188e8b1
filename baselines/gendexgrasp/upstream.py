"""Loading upstream's released CMap-CVAE weights (``ckpts/<Name>/weights/pointnet_cvae_model.pth``, a
bare ``PointNetCVAE.state_dict()``; docs/baselines.md 3.4).

:class:`~baselines.gendexgrasp.network.PointNetCVAE` keeps upstream's module names
(``encoder.{conv,bn}_layers.i``, ``decoder.{pointwise,global,decoder}_{conv,bn}_layers.i``,
``encoder_z_{means,logvars}``), so the keys map one to one; every key and shape is checked and
none is ignored, so a file of another network is refused with the keys that do not fit.
"""

from __future__ import annotations

import torch
from torch import Tensor

from baselines.gendexgrasp.network import PointNetCVAE
from ggn_bench.api import weight_problems


def upstream_keys(model: PointNetCVAE) -> list[str]:
    """The keys an upstream state dict of this model's sizes has (the same as ours)."""
    return list(model.state_dict())


def load_upstream_state_dict(model: PointNetCVAE, state: dict[str, Tensor]) -> PointNetCVAE:
    """Copy an upstream state dict into ``model``; ValueError naming every mismatch."""
    own = model.state_dict()
    problems = weight_problems(own, state, noun="keys")
    if problems:
        raise ValueError("; ".join(problems))
    with torch.no_grad():
        model.load_state_dict({k: v.to(own[k].dtype) if v.is_floating_point() else v for k, v in state.items()})
    return model
