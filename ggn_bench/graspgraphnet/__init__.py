"""GraspGraphNet: a flow-matching grasp generator whose robot side is the hand's kinematic graph.

One network serves every hand: the joint count J, the node set and the edges come from the
input hand's :class:`~ggn_bench.hands.model.KinematicGraph`, so finger-ablated hands run
without retraining. See ``docs/graspgraphnet.md``.

Imports are lazy so that ``ggn-bench`` (which mounts ``graspgraphnet.cli``) starts without torch.
"""

from __future__ import annotations

from ggn_bench.api import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "GraspGraphNet": ".model", "GraspGraphNetGenerator": ".generator", "ModelConfig": ".config",
    "TrainConfig": ".config",
})
