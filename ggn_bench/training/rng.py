"""The global random state (torch, numpy, Python) as a checkpoint stores it, and back: a resumed
run draws what the uninterrupted one would have, whatever a method's code reaches for."""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import torch


def capture_rng() -> dict[str, Any]:
    """Every global generator's state, in types ``torch.load(weights_only=True)`` accepts."""
    name, keys, pos, has_gauss, cached = np.random.get_state()
    version, state, gauss = random.getstate()
    return {"torch": torch.get_rng_state(),
            "numpy": [name, torch.as_tensor(keys.astype(np.int64)), int(pos), int(has_gauss), float(cached)],
            "python": [int(version), list(state), gauss]}


def restore_rng(saved: dict[str, Any]) -> None:
    """Undo :func:`capture_rng` (a part a checkpoint lacks is left as it is)."""
    if "torch" in saved:
        torch.set_rng_state(saved["torch"])
    if "numpy" in saved:
        name, keys, pos, has_gauss, cached = saved["numpy"]
        np.random.set_state((name, np.asarray(keys, dtype=np.int64).astype(np.uint32), int(pos), int(has_gauss),
                             float(cached)))
    python = saved.get("python")
    if isinstance(python, list) and len(python) == 3 and isinstance(python[1], list):
        random.setstate((int(python[0]), tuple(int(v) for v in python[1]), python[2]))
