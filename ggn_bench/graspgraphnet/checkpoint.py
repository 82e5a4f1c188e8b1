"""Checkpoints: save, resume, export for shipping, and load with clear errors.

A checkpoint is a ``torch.save`` dict (loadable with ``weights_only=True``) holding the model
weights, the :class:`ModelConfig`, the hands it was trained on (with their spec hashes), the
training-data hash and a summary of the training log; training checkpoints add the optimiser,
scheduler, step and RNG states. Every mismatch with the running code or the requested hand is
a :class:`~ggn_bench.errors.GGNError` that names the file and what differs.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write, file_sha256
from ggn_bench.graspgraphnet.config import ModelConfig
from ggn_bench.graspgraphnet.model import GraspGraphNet

CHECKPOINT_FORMAT = "graspgraphnet-checkpoint"
FORMAT_VERSION = 1
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "graspgraphnet.pt"


@dataclass(frozen=True)
class CheckpointInfo:
    path: Path
    sha256: str
    model_config: ModelConfig
    hands: dict[str, str]  # trained hand -> spec hash
    data_hash: str
    step: int
    train_config: dict[str, Any] = field(default_factory=dict)
    log_summary: dict[str, Any] = field(default_factory=dict)

    @property
    def short_hash(self) -> str:
        return self.sha256[:12]


def save_checkpoint(path: Path, model: GraspGraphNet, *, hands: dict[str, str], data_hash: str, step: int,
                    train_config: dict[str, Any] | None = None, log_summary: dict[str, Any] | None = None,
                    training_state: dict[str, Any] | None = None) -> Path:
    """Write atomically; ``training_state`` (optimizer, scheduler, rng) makes it resumable."""
    doc = {
        "format": CHECKPOINT_FORMAT, "format_version": FORMAT_VERSION,
        "model_config": model.cfg.to_dict(), "hands": dict(hands), "data_hash": data_hash, "step": int(step),
        "train_config": train_config or {}, "log_summary": log_summary or {},
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
    }
    if training_state is not None:
        doc["training_state"] = training_state
    buf = io.BytesIO()
    torch.save(doc, buf)
    atomic_write(Path(path), buf.getvalue())
    return Path(path)


def read_checkpoint(path: Path) -> dict[str, Any]:
    """The raw dict, after checking that the file is a GraspGraphNet checkpoint of this format."""
    path = Path(path)
    if not path.is_file():
        raise GGNError(f"{path}: GraspGraphNet checkpoint not found")
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises assorted types for foreign or damaged files
        raise GGNError(f"{path}: not a readable GraspGraphNet checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != CHECKPOINT_FORMAT:
        raise GGNError(f"{path}: not a GraspGraphNet checkpoint (no '{CHECKPOINT_FORMAT}' header)")
    if doc.get("format_version") != FORMAT_VERSION:
        raise GGNError(f"{path}: checkpoint format version {doc.get('format_version')}, this code reads {FORMAT_VERSION}")
    return doc


def build_model(doc: dict[str, Any], path: Path) -> GraspGraphNet:
    """The model of a checkpoint dict, with every config or weight mismatch named."""
    try:
        cfg = ModelConfig.from_dict(doc["model_config"])
    except (ValueError, TypeError) as exc:
        raise GGNError(f"{path}: incompatible model config: {exc}") from None
    model = GraspGraphNet(cfg)
    own, theirs = model.state_dict(), doc["model"]
    missing = sorted(set(own) - set(theirs))
    unexpected = sorted(set(theirs) - set(own))
    shapes = [f"{k} {tuple(theirs[k].shape)} vs {tuple(own[k].shape)}" for k in own if k in theirs and own[k].shape != theirs[k].shape]
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f"missing tensors: {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}")
        if unexpected:
            parts.append(f"unexpected tensors: {', '.join(unexpected[:5])}{' ...' if len(unexpected) > 5 else ''}")
        if shapes:
            parts.append(f"shape mismatches (checkpoint vs code): {'; '.join(shapes[:5])}")
        raise GGNError(f"{path}: weights do not fit this GraspGraphNet ({'; '.join(parts)})")
    model.load_state_dict(theirs)
    return model


def load_checkpoint(path: Path | str | None = None) -> tuple[GraspGraphNet, CheckpointInfo]:
    """Model (eval mode, CPU) and its provenance; ``None`` loads the shipped checkpoint."""
    if path is None:
        path = DEFAULT_CHECKPOINT
        if not path.is_file():
            raise GGNError(
                f"{path}: no shipped GraspGraphNet checkpoint; train one with `ggn-bench train graspgraphnet` "
                f"and pass it with --opt checkpoint=PATH")
    path = Path(path).expanduser()
    doc = read_checkpoint(path)
    model = build_model(doc, path).eval()
    info = CheckpointInfo(path=path, sha256=file_sha256(path), model_config=model.cfg, hands=dict(doc["hands"]),
                          data_hash=str(doc["data_hash"]), step=int(doc["step"]),
                          train_config=dict(doc.get("train_config", {})), log_summary=dict(doc.get("log_summary", {})))
    return model, info


def check_hand(info: CheckpointInfo, hand, allow_unseen: bool = False) -> None:
    """A hand may use a checkpoint if it was trained on it or is a finger ablation of one."""
    base = getattr(hand.spec, "base_hand", None)
    if hand.name in info.hands or (base is not None and base in info.hands) or allow_unseen:
        return
    raise GGNError(
        f"{info.path}: checkpoint was trained for hands {', '.join(sorted(info.hands))}; '{hand.name}' is neither one "
        f"of them nor a finger ablation of one (pass --opt allow_unseen_hands=true to run it anyway)")


def export_checkpoint(src: Path, dst: Path) -> Path:
    """A shippable copy without the optimiser and RNG state (about a third of the size)."""
    doc = read_checkpoint(src)
    doc.pop("training_state", None)
    buf = io.BytesIO()
    torch.save(doc, buf)
    atomic_write(Path(dst), buf.getvalue())
    return Path(dst)
