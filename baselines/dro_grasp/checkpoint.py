"""DRO-Grasp checkpoints: the project's own format, and upstream ``network.state_dict()`` files.

A project checkpoint is a ``torch.save`` dict (loadable with ``weights_only=True``) with a format
header, the :class:`DROConfig` it was trained with, the budget name (``cpu`` or ``full``), the
training hands (with their spec hashes), the data hash, the step, the robot-cloud settings (so
inference builds the clouds training saw), the training settings and a log summary; a training
checkpoint (``last.pt``) adds the optimiser(s) and the data generator's state for an exact resume.

An upstream checkpoint (``epoch_k.pth`` / ``model_3robots.pth``, docs/baselines.md 1.6) is a bare
state dict; it loads into the full-size config through
:func:`~baselines.dro_grasp.upstream.load_upstream_state_dict`, which names any missing,
unexpected or misshapen key.  Every problem is a :class:`~ggn_bench.errors.GGNError` that names
the file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from baselines.common.checkpoint_io import (
    export_without_training_state,
    is_state_dict,
    read_project_doc,
    save_doc,
    torch_load,
)
from baselines.dro_grasp.config import DROConfig, full
from baselines.dro_grasp.data import CLOUD_SEED, POINTS_PER_LINK
from baselines.dro_grasp.network import DROGraspNet
from baselines.dro_grasp.upstream import load_upstream_state_dict
from ggn_bench.errors import GGNError
from ggn_bench.fileio import file_sha256

# the shipped checkpoint (CPU budget, trained on the project's data; docs/baselines.md says how)
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "dro_grasp_cpu.pt"
CHECKPOINT_FORMAT = "dro-grasp-checkpoint"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class DROCheckpointInfo:
    path: Path
    sha256: str
    kind: str  # "project" or "upstream"
    config: DROConfig
    budget: str
    hands: dict[str, str] = field(default_factory=dict)
    data_hash: str = ""
    step: int = 0
    cloud: dict[str, int] = field(default_factory=lambda: {"seed": CLOUD_SEED, "points_per_link": POINTS_PER_LINK})
    train_config: dict[str, Any] = field(default_factory=dict)

    @property
    def short_hash(self) -> str:
        return self.sha256[:12]


def save_checkpoint(path: Path, model: DROGraspNet, *, budget: str, hands: dict[str, str], data_hash: str,
                    step: int, train_config: dict[str, Any] | None = None,
                    log_summary: dict[str, Any] | None = None,
                    training_state: dict[str, Any] | None = None) -> Path:
    """Write atomically; ``training_state`` makes it resumable."""
    doc = {
        "format": CHECKPOINT_FORMAT, "format_version": FORMAT_VERSION,
        "dro_config": model.cfg.to_dict(), "budget": budget, "hands": dict(hands), "data_hash": data_hash,
        "step": int(step), "cloud": {"seed": CLOUD_SEED, "points_per_link": POINTS_PER_LINK},
        "train_config": train_config or {}, "log_summary": log_summary or {},
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
    }
    if training_state is not None:
        doc["training_state"] = training_state
    return save_doc(path, doc)


def read_checkpoint(path: Path) -> dict[str, Any]:
    """The raw dict of a project checkpoint (format header checked)."""
    return read_project_doc(path, "DRO-Grasp", CHECKPOINT_FORMAT, FORMAT_VERSION)


def model_from_doc(doc: dict[str, Any], path: Path) -> DROGraspNet:
    """The network of a project checkpoint dict, with every config or weight mismatch named."""
    try:
        cfg = DROConfig.from_dict(doc["dro_config"])
    except (ValueError, TypeError, KeyError) as exc:
        raise GGNError(f"{path}: incompatible DRO-Grasp config: {exc}") from None
    model = DROGraspNet(cfg)
    own, theirs = model.state_dict(), doc["model"]
    missing = sorted(set(own) - set(theirs))
    unexpected = sorted(set(theirs) - set(own))
    shapes = [f"{k} {tuple(theirs[k].shape)} vs {tuple(own[k].shape)}" for k in own
              if k in theirs and own[k].shape != theirs[k].shape]
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f"missing tensors: {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}")
        if unexpected:
            parts.append(f"unexpected tensors: {', '.join(unexpected[:5])}{' ...' if len(unexpected) > 5 else ''}")
        if shapes:
            parts.append(f"shape mismatches (checkpoint vs config): {'; '.join(shapes[:5])}")
        raise GGNError(f"{path}: weights do not fit its DRO-Grasp config ({'; '.join(parts)})")
    model.load_state_dict(theirs)
    return model


def load_model(path: Path | str) -> tuple[DROGraspNet, DROCheckpointInfo]:
    """Network (eval mode, CPU) and provenance from a project checkpoint or an upstream
    ``network.state_dict()`` file (full-size config)."""
    path = Path(path).expanduser()
    doc = torch_load(path, "DRO-Grasp")
    sha = file_sha256(path)
    if isinstance(doc, dict) and doc.get("format") == CHECKPOINT_FORMAT:
        doc = read_checkpoint(path)
        model = model_from_doc(doc, path).eval()
        info = DROCheckpointInfo(path=path, sha256=sha, kind="project", config=model.cfg,
                                 budget=str(doc.get("budget", model.cfg.name)), hands=dict(doc.get("hands", {})),
                                 data_hash=str(doc.get("data_hash", "")), step=int(doc.get("step", 0)),
                                 cloud={k: int(v) for k, v in doc.get("cloud", {}).items()} or
                                 {"seed": CLOUD_SEED, "points_per_link": POINTS_PER_LINK},
                                 train_config=dict(doc.get("train_config", {})))
        return model, info
    if not is_state_dict(doc):
        what = type(doc).__name__ if not isinstance(doc, dict) else f"a dict with keys {sorted(map(str, doc))[:5]}"
        raise GGNError(f"{path}: neither a DRO-Grasp project checkpoint nor an upstream network.state_dict() "
                       f"(found {what})")
    model = DROGraspNet(full())
    try:
        load_upstream_state_dict(model, doc)
    except ValueError as exc:
        raise GGNError(f"{path}: does not fit the upstream DRO-Grasp network (full size): {exc}") from None
    info = DROCheckpointInfo(path=path, sha256=sha, kind="upstream", config=model.cfg, budget="upstream")
    return model.eval(), info


def export_checkpoint(src: Path, dst: Path) -> Path:
    """A copy without the optimiser and RNG state (``model.pt``, ``best.pt``, the shipped file)."""
    return export_without_training_state(read_checkpoint(src), dst)
