"""TRO-Grasp checkpoints: the project's own format, and upstream ``{"model_state": ...}`` files.

A project checkpoint is a ``torch.save`` dict (loadable with ``weights_only=True``) with a format
header, the :class:`TROConfig` it was trained with (its ``deviations`` included), the budget,
the training hands with their spec hashes, the data hash, the step, the robot-cloud settings
(so inference builds the link features training saw), the training settings and a log summary;
a training checkpoint (``last.pt``) adds the optimiser states and the data generator's state for
an exact resume.  An upstream checkpoint loads into the full-size config through
:func:`~baselines.tro_grasp.upstream.load_upstream_state_dict`.  Every problem is a
:class:`~ggn_bench.errors.GGNError` naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from baselines.common.checkpoint_io import (
    export_without_training_state,
    read_project_doc,
    save_doc,
    torch_load,
)
from baselines.tro_grasp.config import TROConfig, full
from baselines.tro_grasp.data import CLOUD_SEED, POINTS_PER_LINK
from baselines.tro_grasp.network import TROGraspNet
from baselines.tro_grasp.upstream import (
    load_upstream_state_dict,
    state_dict_problems,
    upstream_model_state,
)
from ggn_bench.errors import GGNError
from ggn_bench.fileio import file_sha256

# the shipped checkpoint (CPU budget, trained on the project's data; docs/baselines.md says how)
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "tro_grasp_cpu.pt"
CHECKPOINT_FORMAT = "tro-grasp-checkpoint"
FORMAT_VERSION = 1
DEFAULT_CLOUD = {"seed": CLOUD_SEED, "points_per_link": POINTS_PER_LINK}


@dataclass(frozen=True)
class TROCheckpointInfo:
    path: Path
    sha256: str
    kind: str  # "project" or "upstream"
    config: TROConfig
    budget: str
    hands: dict[str, str] = field(default_factory=dict)
    data_hash: str = ""
    step: int = 0
    cloud: dict[str, int] = field(default_factory=lambda: dict(DEFAULT_CLOUD))
    train_config: dict[str, Any] = field(default_factory=dict)

    @property
    def short_hash(self) -> str:
        return self.sha256[:12]


def save_checkpoint(path: Path, model: TROGraspNet, *, budget: str, hands: dict[str, str], data_hash: str,
                    step: int, train_config: dict[str, Any] | None = None, log_summary: dict[str, Any] | None = None,
                    training_state: dict[str, Any] | None = None) -> Path:
    """Write atomically; ``training_state`` makes it resumable."""
    doc = {
        "format": CHECKPOINT_FORMAT, "format_version": FORMAT_VERSION, "tro_config": model.cfg.to_dict(),
        "budget": budget, "hands": dict(hands), "data_hash": data_hash, "step": int(step), "cloud": dict(DEFAULT_CLOUD),
        "train_config": train_config or {}, "log_summary": log_summary or {},
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
    }
    if training_state is not None:
        doc["training_state"] = training_state
    return save_doc(path, doc)


def read_checkpoint(path: Path) -> dict[str, Any]:
    """The raw dict of a project checkpoint (format header checked)."""
    return read_project_doc(path, "TRO-Grasp", CHECKPOINT_FORMAT, FORMAT_VERSION)


def model_from_doc(doc: dict[str, Any], path: Path) -> TROGraspNet:
    """The network of a project checkpoint dict, every config or weight mismatch named."""
    try:
        cfg = TROConfig.from_dict(doc["tro_config"])
    except (ValueError, TypeError, KeyError) as exc:
        raise GGNError(f"{path}: incompatible TRO-Grasp config: {exc}") from None
    model = TROGraspNet(cfg)
    problems = state_dict_problems(model, doc["model"])
    if problems:
        raise GGNError(f"{path}: weights do not fit its TRO-Grasp config ({'; '.join(problems)})")
    model.load_state_dict(doc["model"])
    return model


def load_model(path: Path | str) -> tuple[TROGraspNet, TROCheckpointInfo]:
    """Network (eval mode, CPU) and provenance from a project checkpoint or an upstream
    ``{"model_state": ...}`` training checkpoint (full-size config, keys checked)."""
    path = Path(path).expanduser()
    doc = torch_load(path, "TRO-Grasp")
    sha = file_sha256(path)
    if isinstance(doc, dict) and doc.get("format") == CHECKPOINT_FORMAT:
        doc = read_checkpoint(path)
        model = model_from_doc(doc, path).eval()
        info = TROCheckpointInfo(path=path, sha256=sha, kind="project", config=model.cfg,
                                 budget=str(doc.get("budget", model.cfg.name)), hands=dict(doc.get("hands", {})),
                                 data_hash=str(doc.get("data_hash", "")), step=int(doc.get("step", 0)),
                                 cloud={k: int(v) for k, v in doc.get("cloud", {}).items()} or dict(DEFAULT_CLOUD),
                                 train_config=dict(doc.get("train_config", {})))
        return model, info
    state = upstream_model_state(doc)
    if state is None:
        what = type(doc).__name__ if not isinstance(doc, dict) else f"a dict with keys {sorted(map(str, doc))[:5]}"
        raise GGNError(f"{path}: neither a TRO-Grasp project checkpoint nor an upstream training checkpoint "
                       f"with 'model_state' (found {what})")
    model = TROGraspNet(full())
    try:
        load_upstream_state_dict(model, state)
    except ValueError as exc:
        raise GGNError(f"{path}: does not fit the upstream TRO-Grasp network (full size): {exc}") from None
    info = TROCheckpointInfo(path=path, sha256=sha, kind="upstream", config=model.cfg, budget="upstream")
    return model.eval(), info


def export_checkpoint(src: Path, dst: Path) -> Path:
    """A copy without the optimiser and RNG state (``model.pt``, ``best.pt``, the shipped file)."""
    return export_without_training_state(read_checkpoint(src), dst)
