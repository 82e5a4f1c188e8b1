"""A report table as plain strings, and the cell formats every table shares."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pandas as pd

MISSING = "-"


@dataclass(frozen=True)
class Table:
    """One table, already formatted: every renderer prints these strings as they are."""

    title: str
    columns: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)
    key_columns: int = 1  # leading columns that name the row (left-aligned)

    def as_dict(self) -> dict[str, object]:
        return {"title": self.title, "columns": self.columns, "rows": self.rows, "notes": self.notes}


def format_rate(k: int, n: int) -> str:
    """The paper's cell: ``86.05 (3442/4000)``."""
    return f"{100.0 * k / n:.2f} ({k}/{n})" if n else MISSING


def pct(x: float, digits: int = 1) -> str:
    return f"{100.0 * x:.{digits}f}"


def num(x: float, digits: int = 2) -> str:
    return MISSING if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def ms_per_grasp(tr: pd.DataFrame) -> float:
    per_chunk = tr.groupby(["hand", "object"])["seconds_per_grasp"].mean().dropna()
    return float(per_chunk.mean() * 1000.0) if len(per_chunk) else math.nan
