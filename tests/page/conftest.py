"""One small page for the page tests: the committed reference runs, cut to proc40 objects and
stripped of grasp metrics.

The proc40 objects need no shared data and build in about a second each (the mug, which
takes seven, is left out); two hands and three objects give 12 drill-downs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest

from ggn_bench.metrics.columns import missing_metrics
from ggn_bench.report.cli import PageRequest
from ggn_bench.store import RunMeta, find_runs, load_results

REFERENCE = Path(__file__).resolve().parents[2] / "results" / "reference"
HANDS = ["allegro", "barrett"]
OBJECTS = ["proc40/cube_medium", "proc40/cylinder_medium", "proc40/sphere_medium"]


@dataclass(frozen=True)
class BuiltPage:
    path: Path
    text: str
    summary: object  # page.build.PageSummary
    df: pd.DataFrame
    metas: dict[str, RunMeta]
    request: PageRequest


@pytest.fixture(scope="session")
def reference_subset() -> tuple[pd.DataFrame, dict[str, RunMeta], list[Path]]:
    runs = find_runs([REFERENCE])
    df, metas = load_results(runs)
    df = df[df["hand"].isin(HANDS) & df["object"].isin(OBJECTS)].reset_index(drop=True)
    # without grasp metrics (runs made before them have none; the metrics test adds its own),
    # so that what the page shows does not depend on which reference run was made when
    for column, missing in missing_metrics().items():
        df[column] = missing
    return df, metas, runs


@pytest.fixture(scope="session")
def built_page(reference_subset, tmp_path_factory: pytest.TempPathFactory) -> BuiltPage:
    from ggn_bench.page.build import build_page

    df, metas, runs = reference_subset
    out = tmp_path_factory.mktemp("page") / "report.html"
    request = PageRequest(runs, out, max_3d=2, renders=2, max_rendered=3)
    text, summary = build_page(df, metas, request)
    out.write_text(text)
    return BuiltPage(out, text, summary, df, metas, request)
