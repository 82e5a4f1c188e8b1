"""GraspGraphNet: a flow-matching grasp generator whose robot side is the hand's kinematic graph.

One network serves every hand: the joint count J, the node set and the edges come from the
input hand's :class:`~ggn_bench.hands.model.KinematicGraph`, so finger-ablated hands run
without retraining. See ``docs/graspgraphnet.md``.

Imports are lazy so that ``ggn-bench`` (which mounts ``graspgraphnet.cli``) starts without torch.
"""

from __future__ import annotations

from typing import Any

__all__ = ["GraspGraphNet", "GraspGraphNetGenerator", "ModelConfig", "TrainConfig"]

_WHERE = {"GraspGraphNet": "model", "GraspGraphNetGenerator": "generator", "ModelConfig": "config",
          "TrainConfig": "config"}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(f"ggn_bench.graspgraphnet.{_WHERE[name]}"), name)
    raise AttributeError(name)
