"""The per-grasp metrics as trial-row columns: their record, names, units and directions.

Imports neither torch nor trimesh, so the runner's rows and the report read it freely. The
column names are ``store.METRIC_COLUMNS`` (a test keeps the two equal).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

# Bump when a definition or constant changes: rows keep the version they were computed with.
METRICS_VERSION = 1


@dataclass(frozen=True)
class GraspMetrics:
    """One grasp's metrics (docs/metrics.md); the field names are the trial-row columns."""

    q1: float  # Ferrari-Canny epsilon, dimensionless (0: not force-closure)
    dfc: float  # DFC energy, dimensionless (NaN: no contact)
    qp_residual: float  # least net wrench per unit normal force (NaN: no contact)
    contact_count: int  # links within 2 mm of the object's surface
    contact_distance_mm: float  # mean over fingers of the closest distance, clipped to [0, 10] mm
    self_penetration_mm: float  # deepest sample of one link inside another
    metrics_version: int = METRICS_VERSION


def missing_metrics() -> dict[str, float | None]:
    """The columns of a trial without metrics (a grasp not posed, metrics off, or an error)."""
    return {f.name: (None if f.type in ("int", int) else float("nan")) for f in dataclasses.fields(GraspMetrics)}


@dataclass(frozen=True)
class MetricInfo:
    """How the report shows a metric and which way it predicts success."""

    column: str
    label: str
    unit: str  # "" for dimensionless
    higher_is_better: bool


# the metrics the report summarises and tests against success, in this order; hand-object
# penetration is the simulator's column of every row (penetration_mm), measured at the same grasp
REPORTED: tuple[MetricInfo, ...] = (
    MetricInfo("q1", "Q1", "", True),
    MetricInfo("dfc", "DFC", "", False),
    MetricInfo("qp_residual", "QP residual", "", False),
    MetricInfo("contact_count", "Contacts", "", True),
    MetricInfo("contact_distance_mm", "Contact distance", "mm", False),
    MetricInfo("penetration_mm", "Penetration", "mm", False),
    MetricInfo("self_penetration_mm", "Self-penetration", "mm", False),
)
