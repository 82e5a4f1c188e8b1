"""The metrics package sits below the runner and the report: it imports neither, and the
modules the report reads import no torch or trimesh."""

from __future__ import annotations

import subprocess
import sys

from tests.test_architecture import PACKAGE, imports_of

UPSTREAM = ("bench", "report", "cli", "page", "render", "sim", "generators", "graspgraphnet", "data", "training")
READ_BY_THE_REPORT = ("columns", "roc", "spread")


def test_metrics_imports_nothing_upstream():
    bad = []
    for path in sorted((PACKAGE / "metrics").rglob("*.py")):
        for name in imports_of(path):
            inner = name.removeprefix("ggn_bench.") if name.startswith("ggn_bench.") else None
            if inner is not None and inner.split(".")[0] in UPSTREAM:
                bad.append(f"{path.name}: {name}")
    assert bad == []


def test_the_modules_the_report_reads_load_no_torch():
    code = ("import sys; " + "; ".join(f"import ggn_bench.metrics.{m}" for m in READ_BY_THE_REPORT)
            + "; print(sorted(m for m in ('torch', 'trimesh', 'sapien') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
