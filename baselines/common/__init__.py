"""What the baselines share (docs/baselines.md section 4): the link-attached robot point cloud,
FPS and kNN, closed-form multilateration, (per-link) Kabsch, a batched position IK with a free
root, basis point sets (``bps``) and a Levenberg-Marquardt position IK (``lm_ik``) for TRO-Grasp.
Torch, batched, deterministic; each module cites the upstream code it follows. What their trainers
share (the loop, checkpoint files, the log) is the training kit of every learned method,
:mod:`ggn_bench.training`."""

from baselines.common.bps import bps_basis, bps_dists
from baselines.common.ik import IKConfig, IKResult, PositionIK, solve_ik
from baselines.common.kabsch import LinkPoses, kabsch, per_link_kabsch
from baselines.common.lm_ik import LMConfig, LMPositionIK
from baselines.common.multilateration import multilaterate
from baselines.common.pointcloud import fps, knn
from baselines.common.robot_cloud import RobotCloud

__all__ = [
    "IKConfig", "IKResult", "LMConfig", "LMPositionIK", "LinkPoses", "PositionIK", "RobotCloud", "bps_basis",
    "bps_dists", "fps", "kabsch", "knn", "multilaterate", "per_link_kabsch", "solve_ik",
]
