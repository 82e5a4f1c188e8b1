"""Re-implemented baselines (DRO-Grasp, TRO-Grasp, GenDexGrasp) for the benchmark.

Each method lives in its own subpackage; :mod:`baselines.common` holds what DRO-Grasp and
TRO-Grasp share (robot point cloud, FPS/kNN, multilateration, Kabsch, position IK), written
from the papers and upstream code (cited per function), not copied from it.
"""
