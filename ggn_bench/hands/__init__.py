"""Robot hands: specs, kinematic graphs with batched FK, generated variants and the registry.

Names load on first use, so that ``ggn_bench.hands.names`` (the paper's hand order and the
variant names, which the report needs) imports no torch or trimesh.
"""

from __future__ import annotations

from ggn_bench.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "HandModel": ".model", "KinematicGraph": ".model",
    "get_spec": ".registry", "hand_names": ".registry", "load_hand": ".registry", "registered_hands": ".registry",
    "FingerSpec": ".spec", "HandSpec": ".spec", "load_spec": ".spec",
})
