"""DRO-Grasp (D(R,O) Grasp, arXiv 2410.01702): network and training losses, re-implemented.

``DROGraspNet`` predicts the robot-object distance matrix D(R, O) from a robot cloud in a random
initial pose, the object cloud and a CVAE latent; ``losses`` holds the stage-2 objective
(KL + L1 on D + per-link SE(3) + penetration depth) and the stage-1 contrastive pretraining.
Sizes live in ``DROConfig`` (upstream) and ``cpu_budget()`` (reduced, deviations flagged).
See docs/baselines.md section 1 for the method and the upstream sources cited throughout.
"""

from baselines.dro_grasp.config import DROConfig, cpu_budget, full
from baselines.dro_grasp.losses import infonce_loss, pretrain_loss, training_losses
from baselines.dro_grasp.network import DROGraspNet, build_model, count_parameters
from baselines.dro_grasp.upstream import load_upstream_encoder_state_dict, load_upstream_state_dict

__all__ = [
    "DROConfig", "DROGraspNet", "build_model", "count_parameters", "cpu_budget", "full",
    "infonce_loss", "load_upstream_encoder_state_dict", "load_upstream_state_dict",
    "pretrain_loss", "training_losses",
]
