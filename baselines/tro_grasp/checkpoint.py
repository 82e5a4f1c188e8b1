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

from baselines.tro_grasp.config import TROConfig, full
from baselines.tro_grasp.data import CLOUD_SEED, POINTS_PER_LINK
from baselines.tro_grasp.network import TROGraspNet
from baselines.tro_grasp.upstream import load_upstream_state_dict, upstream_model_state
from ggn_bench.api import CheckpointFormat, CheckpointInfo, UpstreamFile

# the shipped checkpoint (CPU budget, trained on the project's data; docs/baselines.md says how)
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "tro_grasp_cpu.pt"
DEFAULT_CLOUD = {"seed": CLOUD_SEED, "points_per_link": POINTS_PER_LINK}
FORMAT = CheckpointFormat("TRO-Grasp", "tro-grasp-checkpoint", 1, "tro_config", fixed={"cloud": DEFAULT_CLOUD})
header, read_checkpoint, save_checkpoint, export_checkpoint = FORMAT.header, FORMAT.read, FORMAT.save, FORMAT.export


@dataclass(frozen=True)
class TROCheckpointInfo(CheckpointInfo):
    cloud: dict[str, int] = field(default_factory=lambda: dict(DEFAULT_CLOUD))
    train_config: dict[str, Any] = field(default_factory=dict)


def model_from_doc(doc: dict[str, Any], path: Path) -> TROGraspNet:
    """The network of a project checkpoint dict, every config or weight mismatch named."""
    return FORMAT.model(doc, path, TROConfig, TROGraspNet)


def load_model(path: Path | str) -> tuple[TROGraspNet, TROCheckpointInfo]:
    """Network (eval mode, CPU) and provenance from a project checkpoint or an upstream
    ``{"model_state": ...}`` training checkpoint (full-size config, keys checked)."""
    return FORMAT.load(path, model_from_doc, TROCheckpointInfo, UPSTREAM)


UPSTREAM = UpstreamFile("an upstream training checkpoint with 'model_state'",
                        "the upstream TRO-Grasp network (full size)", upstream_model_state,
                        lambda: TROGraspNet(full()), load_upstream_state_dict)
