"""Robot hands: specs, kinematic graphs with batched FK, finger ablation and the registry."""

from ggn_bench.hands.model import HandModel, KinematicGraph
from ggn_bench.hands.registry import get_spec, hand_names, load_hand, registered_hands
from ggn_bench.hands.spec import FingerSpec, HandSpec, load_spec

__all__ = [
    "FingerSpec",
    "HandModel",
    "HandSpec",
    "KinematicGraph",
    "get_spec",
    "hand_names",
    "load_hand",
    "load_spec",
    "registered_hands",
]
