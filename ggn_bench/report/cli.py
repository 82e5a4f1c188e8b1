"""``ggn-bench report`` and ``check``: plain functions the CLI registers as commands.

Registered in ``ggn_bench/cli.py`` (``COMMANDS``). They parse, call :mod:`ggn_bench.report.tables`,
:mod:`ggn_bench.report.plots` and :mod:`ggn_bench.report.check`, and print; user
errors are ``GGNError`` (exit 2), a failed check or verification is ``typer.Exit(1)``.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write
from ggn_bench.report.check import check_against_reference
from ggn_bench.report.formats import FORMATS, format_tables
from ggn_bench.report.tables import build_tables
from ggn_bench.store import load_results

DEFAULT_RESULTS = Path("results")

ReportFormat = Enum("ReportFormat", {name: name for name in FORMATS}, type=str)
ReportFormat.__doc__ = "Output formats of ``report``: one per registered renderer."
DEFAULT_FORMAT = ReportFormat("md")


def report_command(
    runs: Annotated[
        list[Path] | None,
        typer.Argument(help="Run folders, or folders of runs (default: results).", show_default=False),
    ] = None,
    format: Annotated[ReportFormat, typer.Option("--format", "-f", help="Output format.")] = DEFAULT_FORMAT,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the report here instead of printing it.")
    ] = None,
    plots: Annotated[
        Path | None, typer.Option("--plots", help="Also write success.png and per_object.png into this folder.")
    ] = None,
) -> None:
    """Print the paper's tables (success per hand, finger removal, per object, penetration, diversity)."""
    df, metas = load_results(list(runs) if runs else [DEFAULT_RESULTS])
    if not metas:
        raise GGNError(f"{', '.join(str(r) for r in runs or [DEFAULT_RESULTS])}: no results runs found")
    text = format_tables(build_tables(df, metas), format.value)
    if out is None:
        typer.echo(text, nl=False)
    else:
        atomic_write(out, text.encode())
        typer.echo(f"wrote {out}", err=True)
    if plots is not None:
        from ggn_bench.report.plots import write_plots  # matplotlib only when asked for

        for path in write_plots(df, metas, plots):
            typer.echo(f"wrote {path}", err=True)


def check_command(
    run: Annotated[list[Path], typer.Argument(help="Current run folders, or folders of runs.")],
    against: Annotated[Path, typer.Option("--against", help="Reference run folder, or folder of runs, to compare with.")],
    alpha: Annotated[
        float, typer.Option("--alpha", help="Significance level of the one-sided drop test.",
                     min=0.0, max=1.0)
    ] = 0.01,
) -> None:
    """Fail (exit 1) when a success rate dropped significantly against the reference run."""
    result = check_against_reference(run, [against], alpha=alpha)
    typer.echo(result.summary(), nl=False)
    if not result.passed:
        raise typer.Exit(1)
