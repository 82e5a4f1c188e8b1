"""``ggn-bench report``, ``check`` and ``verify``: plain functions the CLI registers as commands.

Registered in ``ggn_bench/cli.py`` (``COMMANDS``). They parse, call :mod:`ggn_bench.report`,
:mod:`ggn_bench.plots`, :mod:`ggn_bench.check` and :mod:`ggn_bench.verify`, and print; user
errors are ``GGNError`` (exit 2), a failed check or verification is ``typer.Exit(1)``.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from ggn_bench.check import check_against_reference
from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write
from ggn_bench.report import RENDERERS, build_tables, render
from ggn_bench.store import load_results

DEFAULT_RESULTS = Path("results")

ReportFormat = Enum("ReportFormat", {name: name for name in RENDERERS}, type=str)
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
    text = render(build_tables(df, metas), format.value)
    if out is None:
        typer.echo(text, nl=False)
    else:
        atomic_write(out, text.encode())
        typer.echo(f"wrote {out}", err=True)
    if plots is not None:
        from ggn_bench.plots import write_plots  # matplotlib only when asked for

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


def verify_command(
    run: Annotated[Path, typer.Argument(help="A results run folder (results/<run_id>).", show_default=False)],
    pairs: Annotated[int, typer.Option("--pairs", min=1, help="How many (hand, object) pairs to sample.")] = 5,
    per_pair: Annotated[int, typer.Option("--per-pair", min=1, help="Trials to re-simulate per pair.")] = 4,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the sample.")] = 0,
    hand_source: Annotated[Path | None, typer.Option("--hand-source", help="As for `run` (default: the run's own).")] = None,
    preset: Annotated[str | None, typer.Option("--preset", help="Object processing preset (default: the run's own).")] = None,
    mode: Annotated[str, typer.Option("--mode", help="auto (bitwise on the machine that made the run, else statistical), bitwise or statistical.")] = "auto",
    margin_mm: Annotated[float, typer.Option("--margin-mm", min=0.0, help="Statistical check: displacements this close to the threshold are borderline.")] = 5.0,
    jitter: Annotated[int, typer.Option("--jitter", min=1, help="Statistical check: jittered copies per trial (palm moved 1 um) that decide borderline.")] = 4,
    alpha: Annotated[float, typer.Option("--alpha", min=0.0, max=1.0, help="Statistical check: significance of a real disagreement.")] = 0.01,
) -> None:
    """Re-simulate a sample of a run's trials; fail (exit 1) on a real disagreement with the stored ones.

    On the machine that made the run every trial must come back bit-identical; elsewhere outcomes
    may differ only for borderline trials, and the success rate must agree (docs/reproducibility.md)."""
    from ggn_bench.store import find_run
    from ggn_bench.verify import verify_run

    result = verify_run(find_run(run), pairs=pairs, per_pair=per_pair, seed=seed, hand_source=hand_source,
                        preset=preset, mode=mode, margin_m=margin_mm / 1000.0, jitter=jitter, alpha=alpha)
    typer.echo(result.summary(), nl=False)
    if not result.passed:
        raise typer.Exit(1)
