"""``ggn-bench metrics``: add the grasp-quality metrics to runs made before they were stored.

Registered in ``ggn_bench/cli.py`` (``COMMANDS``); the work is :mod:`ggn_bench.metrics.backfill`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ggn_bench.errors import GGNError


def metrics_command(
    runs: Annotated[list[Path], typer.Argument(help="Run folders, or folders holding runs at any depth.",
                                               show_default=False)],
    hand_source: Annotated[Path | None, typer.Option("--hand-source", help="Where the run's --hand-source hands "
                                                     "are here (default: the path the run recorded).")] = None,
) -> None:
    """Compute the grasp metrics (Q1, DFC, QP residual, contacts, self-penetration) of stored trials.

    Nothing is re-simulated: each chunk without metrics gets a sidecar beside it, written
    atomically; rerun to resume after an interruption (docs/metrics.md)."""
    from ggn_bench.metrics.backfill import backfill_run
    from ggn_bench.store import find_runs

    found = find_runs(runs)
    if not found:
        raise GGNError(f"{', '.join(map(str, runs))}: no results runs found (a run is a folder with a meta.json)")
    for run_dir in found:
        summary = backfill_run(run_dir, hand_source=hand_source)
        for path in summary.redone:
            typer.echo(f"warning: {path}: damaged metrics sidecar, computed again", err=True)
        typer.echo(summary.line(), err=True)
