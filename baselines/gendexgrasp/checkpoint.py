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

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines.gendexgrasp.config import GenDexConfig, upstream
from baselines.gendexgrasp.network import PointNetCVAE
from baselines.gendexgrasp.upstream import load_upstream_state_dict
from ggn_bench.api import CheckpointFormat, CheckpointInfo, GGNError, UpstreamFile, bare_state_dict, config_from_doc

FORMAT = CheckpointFormat("GenDexGrasp", "gendexgrasp-checkpoint", 1, "gendex_config")
header, read_checkpoint, export_checkpoint = FORMAT.header, FORMAT.read, FORMAT.export


@dataclass(frozen=True)
class GenDexCheckpointInfo(CheckpointInfo):
    epoch: int = 0


def _model_from_doc(doc: dict[str, Any], path: Path) -> PointNetCVAE:
    cfg = config_from_doc(doc["gendex_config"], path, "gendex_config", "GenDexGrasp", GenDexConfig)
    model = PointNetCVAE(cfg)
    try:
        load_upstream_state_dict(model, doc["model"])
    except (ValueError, KeyError) as exc:
        raise GGNError(f"{path}: weights do not fit its GenDexGrasp config ({exc})") from None
    return model


def load_model(path: Path | str) -> tuple[PointNetCVAE, GenDexCheckpointInfo]:
    """The CVAE (eval mode, CPU) and its provenance, from a project checkpoint or an upstream
    ``pointnet_cvae_model.pth`` state dict (upstream sizes)."""
    return FORMAT.load(path, _model_from_doc, GenDexCheckpointInfo, UPSTREAM)


UPSTREAM = UpstreamFile("an upstream PointNetCVAE state_dict", "the upstream GenDexGrasp PointNetCVAE",
                        bare_state_dict, lambda: PointNetCVAE(upstream()), load_upstream_state_dict)
