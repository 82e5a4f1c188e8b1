"""The file side of the baselines' project checkpoints, shared by DRO-, TRO- and GenDexGrasp:
an atomic ``torch.save`` of a header-tagged dict, a load that names the file and the problem,
the format check, and the shipped copy without the optimiser state. What a checkpoint holds
(config, model, provenance) stays with each method."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch

from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write


def save_doc(path: Path, doc: dict[str, Any]) -> Path:
    """Write ``doc`` atomically (loadable with ``weights_only=True``)."""
    buf = io.BytesIO()
    torch.save(doc, buf)
    atomic_write(Path(path), buf.getvalue())
    return Path(path)


def torch_load(path: Path, method: str) -> Any:
    """``torch.load`` on the CPU, weights only; a missing or foreign file is a GGNError naming it."""
    path = Path(path)
    if not path.is_file():
        raise GGNError(f"{path}: {method} checkpoint not found")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises assorted types for foreign or damaged files
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise GGNError(f"{path}: not a readable {method} checkpoint ({type(exc).__name__}: {first})") from None


def read_project_doc(path: Path, method: str, fmt: str, version: int) -> dict[str, Any]:
    """The raw dict of a project checkpoint, its ``format`` header and version checked."""
    path = Path(path)
    doc = torch_load(path, method)
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise GGNError(f"{path}: not a {method} project checkpoint (no '{fmt}' header)")
    if doc.get("format_version") != version:
        raise GGNError(f"{path}: checkpoint format version {doc.get('format_version')}, this code reads {version}")
    return doc


def is_state_dict(doc: Any) -> bool:
    """A bare ``state_dict()`` (upstream's release format): string keys, tensor values."""
    return isinstance(doc, dict) and bool(doc) and all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in doc.items())


def export_without_training_state(doc: dict[str, Any], dst: Path) -> Path:
    """``doc`` (a read ``last.pt``) written to ``dst`` without its optimiser and RNG state: what
    ``model.pt``, ``best.pt`` and a shipped checkpoint hold."""
    doc = {k: v for k, v in doc.items() if k != "training_state"}
    return save_doc(dst, doc)


def checkpoint_or_shipped(checkpoint: str | Path | None, shipped: Path, missing_message: str) -> Path | str:
    """The checkpoint a generator was given, else the one shipped with the package; an empty
    option with the shipped file missing (an incomplete install) is ``missing_message``."""
    if checkpoint is not None and str(checkpoint).strip():
        return checkpoint
    if not shipped.is_file():
        raise GGNError(missing_message)
    return shipped
