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

from baselines.dro_grasp.config import DROConfig, full
from baselines.dro_grasp.data import CLOUD_SEED, POINTS_PER_LINK
from baselines.dro_grasp.network import DROGraspNet
from baselines.dro_grasp.upstream import load_upstream_state_dict
from ggn_bench.api import CheckpointFormat, CheckpointInfo, UpstreamFile, bare_state_dict

# the shipped checkpoint (CPU budget, trained on the project's data; docs/baselines.md says how)
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "dro_grasp_cpu.pt"
DEFAULT_CLOUD = {"seed": CLOUD_SEED, "points_per_link": POINTS_PER_LINK}
FORMAT = CheckpointFormat("DRO-Grasp", "dro-grasp-checkpoint", 1, "dro_config", fixed={"cloud": DEFAULT_CLOUD})
header, read_checkpoint, save_checkpoint, export_checkpoint = FORMAT.header, FORMAT.read, FORMAT.save, FORMAT.export


@dataclass(frozen=True)
class DROCheckpointInfo(CheckpointInfo):
    cloud: dict[str, int] = field(default_factory=lambda: dict(DEFAULT_CLOUD))
    train_config: dict[str, Any] = field(default_factory=dict)


def model_from_doc(doc: dict[str, Any], path: Path) -> DROGraspNet:
    """The network of a project checkpoint dict, with every config or weight mismatch named."""
    return FORMAT.model(doc, path, DROConfig, DROGraspNet)


def load_model(path: Path | str) -> tuple[DROGraspNet, DROCheckpointInfo]:
    """Network (eval mode, CPU) and provenance from a project checkpoint or an upstream
    ``network.state_dict()`` file (full-size config)."""
    return FORMAT.load(path, model_from_doc, DROCheckpointInfo, UPSTREAM)


UPSTREAM = UpstreamFile("an upstream network.state_dict()", "the upstream DRO-Grasp network (full size)",
                        bare_state_dict, lambda: DROGraspNet(full()), load_upstream_state_dict)
