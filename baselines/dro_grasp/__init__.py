"""DRO-Grasp (D(R,O) Grasp, arXiv 2410.01702): network and training losses, re-implemented.

``DROGraspNet`` predicts the robot-object distance matrix D(R, O) from a robot cloud in a random
initial pose, the object cloud and a CVAE latent; ``losses`` holds the stage-2 objective
(KL + L1 on D + per-link SE(3) + penetration depth) and the stage-1 contrastive pretraining;
``data`` / ``train`` / ``checkpoint`` train it (``ggn-bench train dro_grasp``, from ``cli``) and
``generator`` is the ``dro_grasp`` method (D -> multilateration -> per-link Kabsch -> IK).
Sizes live in ``DROConfig`` (upstream) and ``cpu_budget()`` (reduced, deviations flagged).
See docs/baselines.md section 1 for the method and the upstream sources cited throughout.

The names below load on first use, so that importing ``baselines.dro_grasp.cli`` (mounted in
the ``ggn-bench train`` group) does not import torch.
"""

from __future__ import annotations

from ggn_bench.api import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "DROConfig": ".config", "cpu_budget": ".config", "full": ".config",
    "infonce_loss": ".losses", "pretrain_loss": ".losses", "training_losses": ".losses",
    "DROGraspNet": ".network", "build_model": ".network", "count_parameters": ".network",
    "load_upstream_encoder_state_dict": ".upstream", "load_upstream_state_dict": ".upstream",
    "DROGraspGenerator": ".generator", "DROTrainer": ".train", "DROTrainConfig": ".config",
})
