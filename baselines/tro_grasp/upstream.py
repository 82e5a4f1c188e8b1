"""Loading an upstream TRO-Grasp checkpoint (``TRO:train.py:101-106``): a ``torch.save`` dict
{epoch, model_state, optimizer_state, scheduler_state} whose ``model_state`` is the RobotGraph
state dict (``vqvae.*``, ``link_token_encoder.*``, ``denoiser.*``, the ``betas`` / ``alphas`` /
``alpha_bars`` buffers).

Upstream's ``test.py:35-36`` loads it with ``strict=False``, which would silently leave any
mismatching tensor at its random initial value.  Here every key is checked: a missing,
unexpected or misshapen tensor is an error that names it.  The module layout of
:class:`~baselines.tro_grasp.network.TROGraspNet` mirrors upstream's, so the keys map one to one
at the full size.  Upstream weights are valid only with upstream's robot point clouds (its BPS
features are recomputed from the hand, here from the project's hand models).
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from baselines.tro_grasp.network import TROGraspNet
from ggn_bench.api import weight_problems


def load_upstream_state_dict(model: TROGraspNet, state: Mapping[str, torch.Tensor]) -> None:
    """Load an upstream ``model_state`` into ``model`` strictly; ValueError names every mismatch."""
    bad = [k for k, v in state.items() if not isinstance(v, torch.Tensor)]
    if bad:
        raise ValueError(f"model_state entries that are not tensors: {', '.join(map(str, bad[:6]))}")
    problems = weight_problems(model.state_dict(), state)
    if problems:
        raise ValueError("; ".join(problems))
    model.load_state_dict(dict(state), strict=True)


def upstream_model_state(doc: object) -> Mapping[str, torch.Tensor] | None:
    """The ``model_state`` of an upstream training checkpoint dict, or None if ``doc`` is not one."""
    if isinstance(doc, dict) and isinstance(doc.get("model_state"), dict):
        return doc["model_state"]
    return None
