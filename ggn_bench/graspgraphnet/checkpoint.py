"""Checkpoints: save, resume, export for shipping, and load with clear errors.

A checkpoint is a ``torch.save`` dict (loadable with ``weights_only=True``) holding the model
weights, the :class:`ModelConfig`, the hands it was trained on (with their spec hashes), the
training-data hash and a summary of the training log; training checkpoints add the optimiser,
scheduler, step and RNG states. Every mismatch with the running code or the requested hand is
a :class:`~ggn_bench.errors.GGNError` that names the file and what differs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ggn_bench.api import CheckpointFormat, GGNError, file_sha256
from ggn_bench.graspgraphnet.config import ModelConfig
from ggn_bench.graspgraphnet.model import GraspGraphNet

# loading reads the hands (check_hand), the data hash and the step of every checkpoint
FORMAT = CheckpointFormat("GraspGraphNet", "graspgraphnet-checkpoint", 1, "model_config", what="checkpoint",
                          required=("hands", "data_hash", "step"))
header, read_checkpoint, save_checkpoint, export_checkpoint = FORMAT.header, FORMAT.read, FORMAT.save, FORMAT.export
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


def build_model(doc: dict[str, Any], path: Path) -> GraspGraphNet:
    """The model of a checkpoint dict, with every config or weight mismatch named."""
    return FORMAT.model(doc, path, ModelConfig, GraspGraphNet, method="model")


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
