"""``ggn-bench report`` and ``check``: plain functions the CLI registers as commands.

Registered in ``ggn_bench/cli.py`` (``COMMANDS``). They parse, call :mod:`ggn_bench.report.tables`,
:mod:`ggn_bench.report.plots` and :mod:`ggn_bench.report.check`, and print; user
errors are ``GGNError`` (exit 2), a failed check or verification is ``typer.Exit(1)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Annotated

import pandas as pd
import typer

from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write
from ggn_bench.report.check import check_against_reference
from ggn_bench.report.formats import FORMATS, format_tables
from ggn_bench.report.frame import refuse_mixed_backends
from ggn_bench.report.labels import describe_runs
from ggn_bench.report.tables import build_tables
from ggn_bench.store import RunMeta, find_runs, load_results

DEFAULT_RESULTS = Path("results")
REFERENCE_RUNS = DEFAULT_RESULTS / "reference"

ReportFormat = Enum("ReportFormat", {name: name for name in FORMATS}, type=str)
ReportFormat.__doc__ = "Output formats of ``report``: one per registered renderer."
DEFAULT_FORMAT = ReportFormat("md")
MAX_3D_GRASPS = 16  # browsers keep about 16 WebGL contexts per page; each 3-D viewer is one


@dataclass(frozen=True)
class PageRequest:
    """What ``report --format html`` asks of a page writer (see :data:`PAGE_WRITERS`)."""

    runs: list[Path]  # the run folders taken
    out: Path
    max_3d: int  # 3-D grasp viewers embedded at most
    renders: int  # grasps drawn per drill-down
    max_rendered: int  # drill-downs that get drawings at most
    # mesh files the user named (--mesh): the only file paths among the rows' object names that the
    # page may load; a results folder from elsewhere must not make it read files on this machine
    mesh_files: tuple[Path, ...] = ()


# format -> writer of a whole page from the trials, returning the line to print. Empty here: the
# report stays free of hands, objects and render; ``ggn_bench.cli`` (the composition root)
# registers ``ggn_bench.page`` for "html", imported only when a page is asked for. Without it
# "html" is the tables-only page of ``formats.to_html``.
PageWriter = Callable[[pd.DataFrame, dict[str, RunMeta], PageRequest], str]
PAGE_WRITERS: dict[str, PageWriter] = {}


def report_command(
    runs: Annotated[
        list[Path] | None,
        typer.Argument(help="Run folders, or folders holding runs at any depth (default: results).",
                      show_default=False),
    ] = None,
    format: Annotated[ReportFormat, typer.Option("--format", "-f", help=(
        "Output format (html: one self-contained page, written to --out, default report.html)."))] = DEFAULT_FORMAT,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the report here instead of printing it.")
    ] = None,
    plots: Annotated[
        Path | None, typer.Option("--plots", help="Also write success.png, per_object.png (and roc.png, ablations.png, "
                                                 "sweep_*.png where the runs have them) into this folder.")
    ] = None,
    max_3d: Annotated[int, typer.Option("--max-3d", min=0, max=MAX_3D_GRASPS,
                                        help="html: 3-D grasp viewers to embed at most.")] = 8,
    renders: Annotated[int, typer.Option("--renders", min=0, max=20,
                                         help="html: grasps drawn per (method, hand, object) drill-down.")] = 2,
    max_rendered: Annotated[int, typer.Option("--max-rendered", min=0,
                                              help="html: drill-downs that get drawings at most.")] = 100,
    mix_backends: Annotated[bool, typer.Option("--mix-backends", help="Allow runs of different simulator "
                                               "backends (sapien, maniskill) in one report.")] = False,
    mesh: Annotated[list[Path] | None, typer.Option("--mesh", help="html: a mesh file the runs name as an object "
                                                    "that may be loaded and drawn (repeatable; by default none is "
                                                    "read).")] = None,
) -> None:
    """Print the paper's tables (success per hand, finger removal, per object, penetration, grasp metrics, diversity)."""  # noqa: E501
    found = find_runs(runs) if runs else find_runs([DEFAULT_RESULTS], skip=[REFERENCE_RUNS])
    if not runs and REFERENCE_RUNS.is_dir():  # the committed references are CI's, not the user's runs
        typer.echo(f"(the committed reference runs in {REFERENCE_RUNS} are left out: name the folder to include them)",
                   err=True)
    if not found:
        raise GGNError(f"{', '.join(str(r) for r in runs or [DEFAULT_RESULTS])}: no results runs found "
                       "(a run is a folder with a meta.json, at any depth)")
    typer.echo(f"report of {describe_runs(found)}", err=True)
    df, metas = load_results(found)
    if not mix_backends:
        refuse_mixed_backends(metas, "report")
    if format.value in PAGE_WRITERS:
        request = PageRequest(found, out or Path(f"report.{format.value}"), max_3d, renders, max_rendered,
                              tuple(mesh or ()))
        typer.echo(PAGE_WRITERS[format.value](df, metas, request), err=True)
    else:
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
    against: Annotated[Path, typer.Option("--against", help=(
        "Reference run folder, or folder of runs, to compare with."))],
    alpha: Annotated[
        float, typer.Option("--alpha", help="Significance level of the one-sided drop test.",
                     min=0.0, max=1.0)
    ] = 0.01,
    mix_backends: Annotated[bool, typer.Option("--mix-backends", help="Allow comparing runs of different "
                                               "simulator backends (sapien, maniskill).")] = False,
) -> None:
    """Fail (exit 1) when a success rate dropped significantly against the reference run."""
    result = check_against_reference(run, [against], alpha=alpha, mix_backends=mix_backends)
    typer.echo(result.summary(), nl=False)
    if not result.passed:
        raise typer.Exit(1)
