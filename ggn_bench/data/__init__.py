"""Grasp datasets: the on-disk format, synthesis for any hand, and importers."""

from ggn_bench.data.format import GRASP_SCHEMA, GraspDataset

__all__ = ["GRASP_SCHEMA", "GraspDataset"]
