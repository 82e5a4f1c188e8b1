"""Robot hands: specs, kinematic graphs with batched FK, generated variants and the registry.

Names load on first use, so that ``ggn_bench.hands.names`` (the paper's hand order and the
variant names, which the report needs) imports no torch or trimesh.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "HandModel": "ggn_bench.hands.model",
    "KinematicGraph": "ggn_bench.hands.model",
    "get_spec": "ggn_bench.hands.registry",
    "hand_names": "ggn_bench.hands.registry",
    "load_hand": "ggn_bench.hands.registry",
    "registered_hands": "ggn_bench.hands.registry",
    "FingerSpec": "ggn_bench.hands.spec",
    "HandSpec": "ggn_bench.hands.spec",
    "load_spec": "ggn_bench.hands.spec",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
