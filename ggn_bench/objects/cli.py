"""``ggn-bench objects``: list sets, build them into the cache, show one processed object."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table
from rich.text import Text

from ggn_bench.errors import ObjectError
from ggn_bench.objects.asset import DEFAULT_DENSITY, DENSITY, load_object
from ggn_bench.objects.build import BuildResult, build_objects, resolve_sources
from ggn_bench.objects.config import ObjectDirs
from ggn_bench.objects.process import PRESETS, PipelineParams
from ggn_bench.objects.sets import object_sets, resolve_object_set
from ggn_bench.objects.sources import MissingDataError, resolve_source
from ggn_bench.ranges import COUNT, POSITIVE, number_option

app = typer.Typer(
    no_args_is_help=True,
    help="Object sets, the processing pipeline (CoACD, point clouds) and its cache.",
)
_out = Console(highlight=False)
_err = Console(stderr=True, highlight=False)

GsoDir = Annotated[
    Path | None,
    typer.Option(
        "--gso-dir", help="Google Scanned Objects folder (else $GGN_GSO_DIR or the config file)."
    ),
]
CmapDir = Annotated[
    Path | None,
    typer.Option("--cmap-dir", help="CMapDataset folder (else $GGN_CMAP_DIR or the config file)."),
]
AsJson = Annotated[bool, typer.Option("--json", help="Print machine-readable JSON to stdout.")]
Preset = Annotated[str, typer.Option("--preset", help=f"CoACD preset: {', '.join(PRESETS)}.")]
Scale = Annotated[
    float | None,
    number_option(
        "--scale",
        range=POSITIVE,
        help="Multiply source coordinates by this (e.g. 0.001 for mm); skips the size check.",
    ),
]


def _print_json(doc: Any) -> None:
    print(json.dumps(doc, indent=1))


def _table(*columns: str) -> Table:
    table = Table(box=None, header_style="bold")
    for c in columns:
        table.add_column(c)
    return table


@app.command("list")
def list_cmd(
    set_name: Annotated[str | None, typer.Option("--set", help="List this set's objects.")] = None,
    gso_dir: GsoDir = None,
    cmap_dir: CmapDir = None,
    as_json: AsJson = False,
) -> None:
    """List the object sets, or the objects of one set and where each comes from."""
    data = ObjectDirs.discover(gso_dir, cmap_dir)
    if set_name is None:
        rows = []
        for s in object_sets().values():
            try:
                count: int | None = len(s.names(data, None))
            except MissingDataError:
                count = None
            rows.append(
                {
                    "set": s.name,
                    "objects": count,
                    "needs": list(s.needs),
                    "description": s.description,
                }
            )
        if as_json:
            return _print_json(rows)
        table = _table("set", "objects", "description")
        for r in rows:
            table.add_row(
                r["set"], "?" if r["objects"] is None else str(r["objects"]), r["description"]
            )
        return _out.print(table)
    rows = []
    for name in resolve_object_set(set_name, data):
        try:
            src = resolve_source(name, data)
            rows.append({"name": name, "available": True, "kind": src.kind, "source": src.location})
        except MissingDataError as exc:
            rows.append(
                {"name": name, "available": False, "kind": exc.dataset, "source": exc.reason}
            )
    if as_json:
        return _print_json(rows)
    table = _table("object", "kind", "source")
    for r in rows:
        table.add_row(
            r["name"],
            r["kind"],
            r["source"] if r["available"] else Text(f"missing: {r['source']}", "red"),
        )
    _out.print(table)
    _err.print(f"{len(rows)} objects, {sum(not r['available'] for r in rows)} missing")


class _SecondsPerObject(ProgressColumn):
    """Wall seconds per finished object so far (workers overlap, so this is the set's rate)."""

    def render(self, task) -> Text:
        if not task.completed or task.elapsed is None:
            return Text("   -- s/object", style="cyan")
        return Text(f"{task.elapsed / task.completed:5.1f} s/object", style="cyan")


@app.command("build")
def build_cmd(
    set_name: Annotated[
        str, typer.Option("--set", help="Set, object name, mesh path or comma list.")
    ],
    workers: Annotated[
        int, number_option("--workers", range=COUNT, help="Parallel processes.")
    ] = os.cpu_count() or 1,
    preset: Preset = "fast",
    scale: Scale = None,
    num_points: Annotated[
        int, number_option("--points", range=COUNT, help="Surface points per object.")
    ] = 1024,
    gso_dir: GsoDir = None,
    cmap_dir: CmapDir = None,
    as_json: AsJson = False,
) -> None:
    """Process every object of a set into the cache (objects already cached are skipped)."""
    data = ObjectDirs.discover(gso_dir, cmap_dir)
    params = PipelineParams.preset(preset, scale=scale, num_points=num_points)
    sources = resolve_sources(
        resolve_object_set(set_name, data), data, set_name
    )  # fail before work
    start = time.perf_counter()
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        _SecondsPerObject(),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=_err, transient=as_json) as progress:
        task = progress.add_task(f"{set_name} ({preset})", total=len(sources))

        def advance(result: BuildResult) -> None:
            if result.status == "failed":
                progress.console.print(f"[red]failed[/] {result.error}", soft_wrap=True)
            progress.advance(task)

        results = build_objects(
            sources, params, workers=workers, data=data, label=set_name, on_result=advance
        )
    wall = time.perf_counter() - start
    if as_json:
        _print_json(
            [{**r.__dict__, "cache_path": r.cache_path and str(r.cache_path)} for r in results]
        )
    else:
        counts = {s: sum(r.status == s for r in results) for s in ("built", "cached", "failed")}
        _err.print(
            f"{set_name}: {counts['built']} built, {counts['cached']} cached, {counts['failed']} failed "
            f"in {wall:.1f} s ({workers} worker{'s' * (workers > 1)}, preset {preset})"
        )
    failed = [r for r in results if r.status == "failed"]
    if failed:
        raise ObjectError(
            f"{set_name}: {len(failed)} of {len(results)} objects failed, first: {failed[0].error}"
        )


@app.command("show")
def show_cmd(
    name: Annotated[str, typer.Argument(help="Object name or mesh path.")],
    preset: Preset = "fast",
    density: Annotated[float, number_option("--density", range=DENSITY, help="Object density.")] = DEFAULT_DENSITY,
    scale: Scale = None,
    gso_dir: GsoDir = None,
    cmap_dir: CmapDir = None,
    as_json: AsJson = False,
) -> None:
    """Size, convex parts, mass, source and cache path of one object (built on first use)."""
    asset = load_object(
        name, preset, density=density, scale=scale, data=ObjectDirs.discover(gso_dir, cmap_dir)
    )
    mesh = asset.meta["mesh"]
    info = {
        "name": asset.name,
        "source": asset.source,
        "asset_hash": asset.asset_hash,
        "cache_path": str(asset.cache_path),
        "preset": preset,
        "extents_m": mesh["extents_m"],
        "faces": mesh["faces"],
        "watertight": mesh["watertight"],
        "convex_parts": len(asset.convex_parts),
        "points": len(asset.points),
        "density_kg_m3": asset.density,
        "mass_kg": asset.mass,
        "center_of_mass_m": asset.center_of_mass.tolist(),
        "inertia_kg_m2": asset.inertia.tolist(),
        "mass_warning": asset.mass_warning,
    }
    if as_json:
        return _print_json(info)
    table = _table("", asset.name)
    size = " x ".join(f"{e * 100:.1f}" for e in mesh["extents_m"])
    for key, value in [
        ("size", f"{size} cm"),
        ("faces", f"{mesh['faces']} ({'watertight' if mesh['watertight'] else 'open'})"),
        ("convex parts", f"{len(asset.convex_parts)} (preset {preset})"),
        ("mass", f"{asset.mass * 1000:.1f} g at {asset.density:g} kg/m^3"
                 + (" (CoACD's shell of an open mesh: see the warning)" if asset.mass_warning else "")),
        ("centre of mass", " ".join(f"{c * 1000:+.1f}" for c in asset.center_of_mass) + " mm"),
        ("source", asset.source),
        ("asset hash", asset.asset_hash),
        ("cache", str(asset.cache_path)),
    ]:
        table.add_row(key, value)
    _out.print(table)

