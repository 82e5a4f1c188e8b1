"""GenDexGrasp CMap-CVAE checkpoints: the project's format, and upstream's bare state dicts.

A project checkpoint is a ``torch.save`` dict (loadable with ``weights_only=True``): a format
header, the :class:`GenDexConfig` it was trained with (with its ``deviations``), the budget, the
training hands with their spec hashes, the data hash, the epoch (epochs completed) and step, the best held-out
recon and its (0-based) epoch, the run settings and a log summary; ``last.pt`` adds the optimiser state and
the position in the epoch for an exact resume.  An upstream ``pointnet_cvae_model.pth`` is a bare
state dict, loaded into the upstream-size network (:mod:`.upstream`).  Every problem is a
:class:`~ggn_bench.errors.GGNError` that names the file.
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
from baselines.gendexgrasp.config import GenDexConfig, upstream
from baselines.gendexgrasp.network import PointNetCVAE
from baselines.gendexgrasp.upstream import load_upstream_state_dict
from ggn_bench.errors import GGNError
from ggn_bench.fileio import file_sha256

CHECKPOINT_FORMAT = "gendexgrasp-checkpoint"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class GenDexCheckpointInfo:
    path: Path
    sha256: str
    kind: str  # "project" or "upstream"
    config: GenDexConfig
    budget: str
    hands: dict[str, str] = field(default_factory=dict)
    data_hash: str = ""
    epoch: int = 0
    step: int = 0

    @property
    def short_hash(self) -> str:
        return self.sha256[:12]


def save_checkpoint(path: Path, model: PointNetCVAE, **meta: Any) -> Path:
    """Write atomically; ``meta`` holds budget, hands, data_hash, epoch, step, ... (and
    ``training_state`` for a resumable ``last.pt``)."""
    doc = {"format": CHECKPOINT_FORMAT, "format_version": FORMAT_VERSION, "gendex_config": model.cfg.to_dict(),
           **meta, "model": {k: v.detach().cpu() for k, v in model.state_dict().items()}}
    return save_doc(path, doc)


def read_checkpoint(path: Path) -> dict[str, Any]:
    """The raw dict of a project checkpoint (format header checked)."""
    return read_project_doc(path, "GenDexGrasp", CHECKPOINT_FORMAT, FORMAT_VERSION)


def _model_from_doc(doc: dict[str, Any], path: Path) -> PointNetCVAE:
    try:
        cfg = GenDexConfig.from_dict(doc["gendex_config"])
    except (ValueError, TypeError, KeyError) as exc:
        raise GGNError(f"{path}: incompatible GenDexGrasp config: {exc}") from None
    model = PointNetCVAE(cfg)
    try:
        load_upstream_state_dict(model, doc["model"])
    except (ValueError, KeyError) as exc:
        raise GGNError(f"{path}: weights do not fit its GenDexGrasp config ({exc})") from None
    return model


def load_model(path: Path | str) -> tuple[PointNetCVAE, GenDexCheckpointInfo]:
    """The CVAE (eval mode, CPU) and its provenance, from a project checkpoint or an upstream
    ``pointnet_cvae_model.pth`` state dict (upstream sizes)."""
    path = Path(path).expanduser()
    doc = torch_load(path, "GenDexGrasp")
    sha = file_sha256(path)
    if isinstance(doc, dict) and doc.get("format") == CHECKPOINT_FORMAT:
        doc = read_checkpoint(path)
        model = _model_from_doc(doc, path).eval()
        info = GenDexCheckpointInfo(path=path, sha256=sha, kind="project", config=model.cfg,
                                    budget=str(doc.get("budget", model.cfg.name)), hands=dict(doc.get("hands", {})),
                                    data_hash=str(doc.get("data_hash", "")), epoch=int(doc.get("epoch", 0)),
                                    step=int(doc.get("step", 0)))
        return model, info
    if not is_state_dict(doc):
        what = type(doc).__name__ if not isinstance(doc, dict) else f"a dict with keys {sorted(map(str, doc))[:5]}"
        raise GGNError(f"{path}: neither a GenDexGrasp project checkpoint nor an upstream PointNetCVAE "
                       f"state_dict (found {what})")
    model = PointNetCVAE(upstream())
    try:
        load_upstream_state_dict(model, doc)
    except ValueError as exc:
        raise GGNError(f"{path}: does not fit the upstream GenDexGrasp PointNetCVAE: {exc}") from None
    info = GenDexCheckpointInfo(path=path, sha256=sha, kind="upstream", config=model.cfg, budget="upstream")
    return model.eval(), info


def export_checkpoint(src: Path, dst: Path) -> Path:
    """A copy without the optimiser and RNG state (``model.pt``, ``best.pt``, the shipped file)."""
    return export_without_training_state(read_checkpoint(src), dst)
