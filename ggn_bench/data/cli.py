"""``ggn-bench data``: synthesize, import and inspect grasp datasets (thin: parse, call, print)."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from ggn_bench.hands.names import TRAINING_HANDS
from ggn_bench.ranges import COUNT, SEED, STEPS, Range, number_option

app = typer.Typer(help="Grasp datasets: synthesize (any hand), import CMapDataset, statistics.",
                  no_args_is_help=True, add_completion=False)
console = Console(stderr=True, highlight=False)
LOG_EVERY_S = 60.0  # plain progress lines when stderr is a file (nohup, CI logs)


def with_start_options(cfg, items: list[str] | None):
    """``cfg`` with ``--start-opt`` items added to its start generator's options, checked against
    what the generator takes now: it is built later, in the workers, when work has begun."""
    if not items:
        return cfg
    from ggn_bench.generators.registry import checked_options, parse_options

    if cfg.start_method is None:
        raise typer.BadParameter("--start-opt applies only to a recipe that starts from a generator ('learned')")
    options = checked_options(cfg.start_method, {**cfg.start_options, **parse_options(items, "--start-opt")})
    return dataclasses.replace(cfg, start_options=options)


def _log_line(state: dict, elapsed: float) -> None:
    """A plain progress line (stderr not a terminal), at most one per ``LOG_EVERY_S`` and always the last."""
    now = time.monotonic()
    if now - state["logged"] < LOG_EVERY_S and state["pairs"] < state["todo"]:
        return
    state["logged"] = now
    left = elapsed / state["pairs"] * (state["todo"] - state["pairs"])
    console.print(f"progress: {state['pairs']}/{state['todo']} pairs, {state['kept']} grasps kept "
                  f"({state['kept'] / max(elapsed, 1e-9) * 60:.0f}/min), elapsed {elapsed / 60:.1f}m, "
                  f"remaining {left / 60:.1f}m")


def synth_config(recipe: str, start_opt: list[str] | None, steps: int | None, **changes):
    """The named recipe's SynthConfig with the command line's changes."""
    from ggn_bench.data.synth import recipe as recipe_config

    cfg = with_start_options(dataclasses.replace(recipe_config(recipe), **changes), start_opt)
    if steps is not None:
        cfg = dataclasses.replace(cfg, annealing=dataclasses.replace(cfg.annealing, steps=steps))
    return cfg


SYNTH_COLUMNS = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("validated"),
                 TextColumn("{task.fields[cand_rate]:.0f} cand/min"),
                 TextColumn("{task.fields[valid_rate]:.0f} valid/min"), TextColumn("pass {task.fields[pass_rate]}"),
                 TimeElapsedColumn())


@app.command("synth")
def synth_command(
    hands: Annotated[str, typer.Option("--hands", help="Hand name, comma list, 'base' or 'all'.")],
    objects: Annotated[str, typer.Option("--objects", help=(
        "Object set(s) or names, comma list (e.g. proc-train:40,gso-train)."))],
    out: Annotated[Path, typer.Option("--out", help="Dataset folder (created; resumed if it exists).")],
    per_object: Annotated[int, number_option("--per-object", "-n", range=COUNT, help=(
        "Validated grasps wanted per (hand, object)."))] = 100,
    workers: Annotated[int, number_option("--workers", "-j", range=COUNT, help=(
        "Worker processes (one pair each, one torch thread)."))] = 1,
    seed: Annotated[int, number_option("--seed", range=SEED)] = 0,
    recipe: Annotated[str, typer.Option("--recipe", help=(
        "'fast' (default: approach + 30 annealing steps), 'approach' (no optimiser), "
        "'learned' (fast, started from a generator's grasps) or 'dexgraspnet' (150 steps)."))] = "fast",
    start_opt: Annotated[list[str] | None, typer.Option("--start-opt", help=(
        "Option of the start generator (recipe 'learned'), key=value, e.g. checkpoint=PATH (repeatable)."))] = None,
    batch: Annotated[int, number_option("--batch", range=COUNT, help="Candidates optimised per round.")] = 128,
    steps: Annotated[int | None, number_option("--steps", range=STEPS, help="Annealing steps per round.")] = None,
    max_rounds: Annotated[int, number_option("--max-rounds", range=COUNT, help=(
        "Rounds per pair before giving up on the count."))] = 8,
    contact_rule: Annotated[str, typer.Option("--contact-rule", help=(
        "Contact indices: 'any' candidate (DexGraspNet) or 'per_finger' (one per finger)."))] = "any",
    hand_source: Annotated[Path | None, typer.Option("--hand-source", help=(
        "Build base hands from reference URDFs here."))] = None,
    preset: Annotated[str, typer.Option("--preset", help="Object processing preset (CoACD).")] = "fast",
    executor: Annotated[str, typer.Option("--executor", help=(
        "Where the pairs run: 'process' (worker processes here) or 'ray' "
        "(Ray tasks; pip install -e '.[ray]')."))] = "process",
    ray_address: Annotated[str | None, typer.Option("--ray-address", help=(
        "Ray cluster to run on (auto, HOST:6379); default: a local Ray instance."))] = None,
) -> None:
    """Synthesize validated grasps: make candidates (a recipe), simulate, keep successes."""
    from ggn_bench.data.runner import SynthJob, run_synthesis
    from ggn_bench.hands import hand_names
    from ggn_bench.objects import resolve_object_set

    cfg = synth_config(recipe, start_opt, steps, per_object=per_object, batch=batch, max_rounds=max_rounds,
                       contact_rule=contact_rule)
    job = SynthJob(hands=tuple(hand_names(hands)), objects=tuple(resolve_object_set(objects)), out=out,
                   config=cfg, seed=seed, workers=workers, hand_source=hand_source, object_preset=preset,
                   executor=executor, ray_address=ray_address)
    state = {"cand": 0, "sim": 0, "valid": 0, "pairs": 0, "todo": 0, "kept": 0, "logged": float("-inf")}
    plain = not console.is_terminal  # nohup or CI log: a live bar never redraws there, so print lines

    with Progress(*SYNTH_COLUMNS, console=console, transient=False) as bar:
        task = bar.add_task("synth", total=None, cand_rate=0.0, valid_rate=0.0, pass_rate="-")

        def on_event(ev: dict) -> None:
            kind = ev["event"]
            if kind == "start":
                done = ev["pairs"] - ev["todo"]
                console.print(f"dataset {out}: {ev['pairs']} (hand, object) pairs, {done} already done")
                bar.update(task, total=ev["todo"] * ev["per_object"])
                state["todo"] = ev["todo"]
                return
            if kind == "optimised":
                state["cand"] += ev["candidates"]
            elif kind == "simulated":
                state["sim"] += ev["simulated"]
                state["valid"] += ev["validated"]
                bar.advance(task, ev["validated"])
            elif kind == "pair":  # a pair that stopped short frees its share of the bar
                bar.update(task, total=(bar.tasks[0].total or 0) - (per_object - ev["kept"]))
                state["pairs"] += 1
                state["kept"] += ev["kept"]
                if plain:
                    _log_line(state, bar.tasks[0].elapsed or 1e-9)
            else:
                return
            minutes = max(bar.tasks[0].elapsed or 0.0, 1e-9) / 60
            rate = f"{100.0 * state['valid'] / state['sim']:.0f}% of simulated" if state["sim"] else "-"
            bar.update(task, cand_rate=state["cand"] / minutes, valid_rate=state["valid"] / minutes, pass_rate=rate,
                       description=f"{ev.get('hand', '')} {ev.get('object', '')}".strip() or "synth")

        summary = run_synthesis(job, progress=on_event)
    minutes = max(summary.seconds, 1e-9) / 60
    if summary.interrupted:
        console.print(f"[yellow]interrupted[/]: {len(summary.reports)} pairs saved; rerun the same command to resume")
        raise typer.Exit(130)
    console.print(f"wrote {len(summary.reports)} pairs, {summary.kept} grasps to {out} "
                  f"({summary.candidates / minutes:.0f} candidates/min, {summary.kept / minutes:.0f} validated/min)")


@app.command("bench")
def bench_command(
    recipes: Annotated[str, typer.Option("--recipes", help=(
        "Comma list of recipes (fast, approach, learned, dexgraspnet)."))] = "fast",
    start_opt: Annotated[list[str] | None, typer.Option("--start-opt", help=(
        "Option of the start generator (recipe 'learned'), key=value (repeatable)."))] = None,
    hands: Annotated[str, typer.Option("--hands", help=(
        "Comma list of hands, one benchmark row each."))] = ",".join(TRAINING_HANDS),
    objects: Annotated[str, typer.Option("--objects", help=(
        "Object sets or names (training objects, not bench40)."))] = "cmap-train:4,gso-train:4",
    per_object: Annotated[int, number_option("--per-object", "-n", range=COUNT)] = 30,
    workers: Annotated[int, number_option("--workers", "-j", range=COUNT)] = 2,
    out: Annotated[Path | None, typer.Option("--out", help=(
        "Keep the datasets here (default: a temporary folder)."))] = None,
    as_json: Annotated[Path | None, typer.Option("--json", help="Also write the rows to this JSON file.")] = None,
) -> None:
    """Synthesis throughput per recipe and hand: validated grasps per minute, pass rate, diversity."""
    import tempfile

    from ggn_bench.data.bench import bench, prepare, table
    from ggn_bench.data.synth import recipe as recipe_config
    from ggn_bench.objects import resolve_object_set

    names = recipes.split(",")
    configs = {r: recipe_config(r) for r in names}  # an unknown name fails here, before any object is processed
    if start_opt and all(c.start_method is None for c in configs.values()):
        raise typer.BadParameter("--start-opt applies only to a recipe that starts from a generator ('learned')")
    configs = {r: with_start_options(c, start_opt) if c.start_method else c for r, c in configs.items()}
    object_names = resolve_object_set(objects)
    console.print(f"processing {len(object_names)} objects (not timed)")
    prepare(object_names)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = out or Path(tmp)
        for recipe in names:
            for hand in hands.split(","):
                rows.append(bench(recipe, hand, object_names, per_object, workers, root, configs[recipe]))
                console.print(f"{recipe} / {hand}: {rows[-1]['validated_per_min']:.0f} validated/min")
    print(table(rows))
    if as_json:
        as_json.write_text(json.dumps(json_safe(rows), indent=2, allow_nan=False) + "\n")


def json_safe(value):
    """``value`` with every NaN or infinity made ``None``: JSON has no NaN (``json.dumps`` would
    write a bare ``NaN`` that other readers refuse), and a rate of no trials is unknown, not a number."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", None) == 0:
        return json_safe(value.item())  # a numpy scalar
    return value


@app.command("merge")
def merge_command(
    shards: Annotated[list[Path], typer.Argument(help="Shard folders (each from `ggn-bench data synth`).")],
    out: Annotated[Path, typer.Option("--out", help="Dataset folder to create or extend.")],
) -> None:
    """Merge synthesis shards into one dataset (same config and seed; checked before writing)."""
    from ggn_bench.data.merge import merge_datasets

    s = merge_datasets(shards, out)
    console.print(f"{out}: {s.pairs_added} pairs ({s.grasps_added} grasps) added from {len(s.shards)} shards, "
                  f"{s.pairs_present} already there")


@app.command("verify")
def verify_command(
    root: Annotated[Path, typer.Argument(help="Dataset folder (e.g. datasets/v3).")],
) -> None:
    """Check every shard against the manifest: hash, rows, schema, pair and dataset identity."""
    from ggn_bench.data.verify import verify_dataset

    report = verify_dataset(root)
    for problem in report.problems:
        console.print(f"[red]error[/]: {problem}", soft_wrap=True)
    if not report.ok:
        console.print(f"{root}: {len(report.problems)} problems in {report.shards} shards")
        raise typer.Exit(2)
    print(f"{root}: {report.shards} shards, {report.rows} grasps, all as the manifest says")


@app.command("import-cmap")
def import_cmap_command(
    path: Annotated[Path, typer.Argument(help="CMapDataset file, e.g. cmap_dataset.pt.")],
    out: Annotated[Path, typer.Option("--out", help="Dataset folder to write.")],
    hand_source: Annotated[Path | None, typer.Option("--hand-source", help=(
        "Folder with the reference hand URDFs (default: GGN_HAND_SOURCE or ../shared/data/hands)."))] = None,
    tolerance_mm: Annotated[float, number_option("--tolerance-mm", range=Range(0, low_open=True, unit="millimetres"),
                                                 help="Max FK disagreement per link.")] = 1.0,
) -> None:
    """Convert CMapDataset grasps to this benchmark's palm pose + joints, verified by FK."""
    from ggn_bench.data.cmap import import_cmap

    r = import_cmap(path, out, hand_source, tolerance_m=tolerance_mm / 1000.0)
    for hand, err in sorted(r.max_error_m.items()):
        console.print(f"{hand}: max FK error {1000 * err:.4f} mm, {r.rejected_fk[hand]} rejected (> {tolerance_mm} mm)")
    for robot, n in sorted(r.unknown_robot.items()):
        console.print(f"skipped {n} grasps of robot '{robot}' (no such hand here)")
    console.print(f"wrote {r.written} of {r.read} grasps ({r.pairs} pairs) to {out}")


@app.command("stats")
def stats_command(
    root: Annotated[Path, typer.Argument(help="Dataset folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Machine-readable output (hands and pairs).")] = False,
    by_object: Annotated[bool, typer.Option("--by-object", help="Also list every (hand, object).")] = False,
) -> None:
    """Per hand (and object): grasp counts, simulation success, penetration, synthesis pass rate."""
    from ggn_bench.data.summary import dataset_stats

    st = dataset_stats(root)
    if as_json:
        print(json.dumps(st, indent=2, sort_keys=True))
        return
    out = Console()
    table = Table(title=f"{root}: {st['grasps']} grasps")
    for col in ("hand", "objects", "grasps", "per object min/med/max", "sim success", "pen mm mean/max",
                "pass rate", "std transl cm / rot rad / joints rad", "source"):
        table.add_column(col)
    for h in st["hands"]:
        table.add_row(h["hand"], str(h["objects"]), str(h["grasps"]),
                      f"{h['per_object_min']}/{h['per_object_median']:g}/{h['per_object_max']}",
                      _pct(h["sim_success_pct"]), f"{_num(h['penetration_mm_mean'])}/{_num(h['penetration_mm_max'])}",
                      _pct(h["pass_rate_pct"]),
                      f"{_num(h['diversity_translation_cm'])} / {_num(h['diversity_rotation_rad'], 3)} / "
                      f"{_num(h['diversity_joints_rad'], 3)}", h["source"])
    out.print(table)
    if by_object:
        t = Table()
        for col in ("hand", "object", "grasps", "sim success", "pen mm mean/max", "pass rate"):
            t.add_column(col)
        for p in st["pairs"]:
            t.add_row(p["hand"], p["object"], str(p["grasps"]), _pct(p["sim_success_pct"]),
                      f"{_num(p['penetration_mm_mean'])}/{_num(p['penetration_mm_max'])}", _pct(p["pass_rate_pct"]))
        out.print(t)


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f}%"


def _num(v: float | None, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"
