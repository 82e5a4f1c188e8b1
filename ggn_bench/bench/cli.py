"""``ggn-bench run``, ``methods``, ``verify``, ``pack`` and ``unpack``: parse, resolve names, show progress,
print a summary."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from ggn_bench.bench.run import RunConfig, run_benchmark
from ggn_bench.errors import GGNError
from ggn_bench.generators.registry import parse_options
from ggn_bench.ranges import COUNT, FRACTION, POSITIVE, SEED, Range, number_option
from ggn_bench.sim.protocol import Protocol

console = Console(stderr=True, highlight=False)

LOG_EVERY_S = 60.0  # plain progress lines when stderr is a file (nohup, CI logs)
TIME_LIMIT = Range(0, low_open=True, unit="seconds")
PENETRATION_MM = Range(0, unit="millimetres")


class ProgressLines:
    """Throttled one-line progress reports for a non-terminal stderr, where a live bar never redraws.

    The first chunk is always reported, then at most one line per ``every_s`` seconds.
    """

    def __init__(self, every_s: float = LOG_EVERY_S) -> None:
        self.every_s = every_s
        self._last = float("-inf")

    def __call__(self, done: int, total: int, trials: int, successes: int, elapsed_s: float) -> str | None:
        now = time.monotonic()
        if now - self._last < self.every_s and done < total:
            return None
        self._last = now
        rate = trials / max(elapsed_s, 1e-9)
        eta = (elapsed_s / done) * (total - done) if done else float("nan")
        return (f"progress: {done}/{total} pairs, {trials} trials, {rate:.1f} trials/s, "
                f"success {100.0 * successes / max(trials, 1):.1f}%, "
                f"elapsed {_minutes(elapsed_s)}, remaining {_minutes(eta)}")


def _minutes(seconds: float) -> str:
    if seconds != seconds:  # NaN
        return "?"
    return f"{int(seconds // 3600)}h{int(seconds % 3600 // 60):02d}m" if seconds >= 3600 else f"{seconds / 60:.1f}m"


class RunProgress:
    """The progress of ``run``: a bar on a terminal, one line per few pairs elsewhere (logs), the
    run's warnings and its start line; called with each event of the runner."""

    def __init__(self, method: str) -> None:
        self.method = method
        self.state = {"trials": 0, "succ": 0, "pairs": 0, "todo": 0}
        self.lines = None if console.is_terminal else ProgressLines()
        columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("trials"), TextColumn("{task.fields[rate]:.1f}/s"),
                   TextColumn("success {task.fields[success]}"), TimeElapsedColumn(), TimeRemainingColumn())
        self.bar = Progress(*columns, console=console, transient=False)

    def __enter__(self) -> RunProgress:
        self.bar.__enter__()
        self.task = self.bar.add_task(self.method, total=None, rate=0.0, success="-")
        return self

    def __exit__(self, *exc) -> None:
        self.bar.__exit__(*exc)

    def __call__(self, ev: dict) -> None:
        state, bar, task = self.state, self.bar, self.task
        if ev["event"] == "warning":
            console.print(f"[yellow]warning:[/] {escape(ev['message'])}", soft_wrap=True)
        elif ev["event"] == "start":
            done = ev["pairs"] - ev["todo"]
            console.print(f"run {ev['run_dir']}: {ev['pairs']} (hand, object) pairs, {done} already done")
            bar.update(task, total=ev["todo"] * ev["grasps"])
            state["todo"] = ev["todo"]
        elif ev["event"] == "chunk":
            state["trials"] += ev["trials"]
            state["succ"] += ev["successes"]
            state["pairs"] += 1
            elapsed = bar.tasks[0].elapsed or 1e-9
            line = self.lines and self.lines(state["pairs"], state["todo"], state["trials"], state["succ"], elapsed)
            if line:
                console.print(line)
            bar.update(task, advance=ev["trials"], rate=state["trials"] / elapsed,
                       success=f"{100.0 * state['succ'] / state['trials']:.1f}%",
                       description=f"{self.method} {ev['hand']} {ev['object']}")


def run_command(
    method: Annotated[str, typer.Option("--method", "-m", help="Generator name (see `ggn-bench methods`).")],
    hand: Annotated[str, typer.Option("--hand", help=(
        "Hand name, group (base, ablations, all, variants, a family) or comma list."))] = "base",
    objects: Annotated[str, typer.Option("--objects", help=(
        "Object set (proc40, bench40, ...), comma list or mesh path."))] = "proc40",
    grasps: Annotated[int, number_option("--grasps", "-n", range=COUNT, help="Grasps per (hand, object).")] = 100,
    seed: Annotated[int, number_option("--seed", range=SEED)] = 0,
    workers: Annotated[int, number_option("--workers", "-j", range=COUNT, help="Simulation worker processes.")] = 1,
    out: Annotated[Path, typer.Option("--out", help="Results root; the run goes to OUT/<run_id>/.")] = Path("results"),
    opt: Annotated[list[str] | None, typer.Option("--opt", help="Method option key=value (repeatable).")] = None,
    hand_source: Annotated[Path | None, typer.Option("--hand-source", help=(
        "Build base hands from reference URDFs here."))] = None,
    preset: Annotated[str, typer.Option("--preset", help="Object processing preset (CoACD): fast or paper.")] = "fast",
    scale: Annotated[float | None, number_option("--scale", range=POSITIVE, help=(
        "Scale mesh-file objects by this (0.001: the file is in millimetres)."))] = None,
    time_limit: Annotated[float, number_option("--time-limit", range=TIME_LIMIT, help=(
        "Seconds allowed per prepare() and generate() call."))] = 600.0,
    max_penetration: Annotated[float | None, number_option("--max-penetration-mm", range=PENETRATION_MM, help=(
        "Also require penetration <= this for success."))] = None,
    executor: Annotated[str, typer.Option("--executor", help=(
        "Where the simulation jobs run: 'process' (worker processes here) or 'ray' "
        "(Ray tasks; pip install -e '.[ray]')."))] = "process",
    ray_address: Annotated[str | None, typer.Option("--ray-address", help=(
        "Ray cluster to run on (auto, HOST:6379); default: a local Ray instance."))] = None,
    sim_backend: Annotated[str, typer.Option("--sim-backend", help=(
        "Simulator: 'sapien' (SAPIEN 3 CPU) or 'maniskill' "
        "(ManiSkill3; pip install -e '.[gpu]'; docs/maniskill.md)."))] = "sapien",
    early_exit: Annotated[bool, typer.Option("--early-exit/--no-early-exit", help=(
        "Stop a trial once its failure is certain (the same outcome as the full simulation; "
        "docs/reproducibility.md); --no-early-exit simulates every step."))] = True,
    grasp_metrics: Annotated[bool, typer.Option("--grasp-metrics/--no-grasp-metrics", help=(
        "Compute each grasp's quality metrics (Q1, force closure, contacts; docs/metrics.md) in the workers; "
        "--no-grasp-metrics leaves them for `ggn-bench metrics RUN`. Not part of the run's identity."))] = True,
) -> None:
    """Generate grasps with METHOD and test each in the physics protocol; resumable."""
    from ggn_bench.generators.registry import create_generator
    from ggn_bench.hands import hand_names
    from ggn_bench.objects import resolve_object_set

    cfg = RunConfig(
        method=method, hands=tuple(hand_names(hand)), objects=tuple(resolve_object_set(objects)),
        grasps=grasps, seed=seed, workers=workers, out=out, options=parse_options(opt or []),
        protocol=Protocol(max_penetration_mm=max_penetration, early_exit=early_exit), hand_source=hand_source,
        object_preset=preset, object_scale=scale, time_limit_s=time_limit,
        executor=executor, ray_address=ray_address, sim_backend=sim_backend, grasp_metrics=grasp_metrics,
    )
    cfg.validate()  # before the progress bar opens, so that an error is one clean line
    generator = create_generator(cfg.method, **cfg.options)
    with RunProgress(method) as on_event:
        summary = run_benchmark(cfg, progress=on_event, generator=generator)
    if summary.interrupted:
        console.print(f"[yellow]interrupted[/]: {summary.pairs_written} pairs saved; rerun the same command to resume")
        raise typer.Exit(130)
    rate = 100.0 * summary.successes / summary.trials if summary.trials else float("nan")
    console.print(f"wrote {summary.pairs_written} pairs ({summary.trials} trials, success {rate:.1f}%, "
                  f"{summary.failures} not run) to {summary.run_dir}")
    print(summary.run_dir)


def methods_command() -> None:
    """List the available grasp generators (built-in and plug-in)."""
    from ggn_bench.generators.registry import available_methods

    for name, target in sorted(available_methods().items()):
        print(f"{name}\t{target}")


def verify_command(
    run: Annotated[Path, typer.Argument(help="A results run folder (results/<run_id>).", show_default=False)],
    pairs: Annotated[int, number_option("--pairs", range=COUNT, help="How many (hand, object) pairs to sample.")] = 5,
    per_pair: Annotated[int, number_option("--per-pair", range=COUNT, help="Trials to re-simulate per pair.")] = 4,
    seed: Annotated[int, number_option("--seed", range=SEED, help="Seed of the sample.")] = 0,
    hand_source: Annotated[Path | None, typer.Option("--hand-source", help=(
        "As for `run` (default: the run's own)."))] = None,
    preset: Annotated[str | None, typer.Option("--preset", help=(
        "Object processing preset (default: the run's own)."))] = None,
    mode: Annotated[str, typer.Option("--mode", help=(
        "auto (bitwise on the machine that made the run, else statistical), bitwise or statistical."))] = "auto",
    margin_mm: Annotated[float, number_option("--margin-mm", range=Range(0, unit="millimetres"), help=(
        "Statistical check: displacements this close to the threshold are borderline."))] = 5.0,
    jitter: Annotated[int, number_option("--jitter", range=COUNT, help=(
        "Statistical check: jittered copies per trial (palm moved 1 um) that decide borderline."))] = 4,
    alpha: Annotated[float, number_option("--alpha", range=FRACTION, help=(
        "Statistical check: significance of a real disagreement."))] = 0.01,
) -> None:
    """Re-simulate a sample of a run's trials; fail (exit 1) on a real disagreement with the stored ones.

    On the machine that made the run every trial must come back bit-identical; elsewhere outcomes
    may differ only for borderline trials, and the success rate must agree (docs/reproducibility.md)."""
    from ggn_bench.bench.verify import verify_run
    from ggn_bench.store import find_run

    result = verify_run(find_run(run), pairs=pairs, per_pair=per_pair, seed=seed, hand_source=hand_source,
                        preset=preset, mode=mode, margin_m=margin_mm / 1000.0, jitter=jitter, alpha=alpha)
    typer.echo(result.summary(), nl=False)
    if not result.passed:
        raise typer.Exit(1)


def pack_command(
    runs: Annotated[list[Path], typer.Argument(help="Run folders, or folders holding runs.", show_default=False)],
    to: Annotated[Path, typer.Option("--to", help="Folder of the archives (one <run_id>.run.parquet per run).",
                                     show_default=False)],
) -> None:
    """Pack each run into one Parquet file to commit (about 0.3 KB per trial); `unpack` restores it.

    An archive that already holds pairs the run lacks is refused, so packing never drops trials."""
    from ggn_bench.archive import archive_path, pack_run
    from ggn_bench.store import find_runs, load_meta

    found = find_runs(runs)
    if not found:
        raise GGNError(f"no results runs under {', '.join(map(str, runs))}")
    for run_dir in found:
        packed = pack_run(run_dir, archive_path(to, load_meta(run_dir).run_id))
        print(f"{packed.archive}\t{packed.pairs} pairs\t{packed.trials} trials\t{packed.bytes / 1024:.0f} KiB")


def unpack_command(
    archives: Annotated[list[Path], typer.Argument(help="Run archives (*.run.parquet), or folders holding them.",
                                                   show_default=False)],
    to: Annotated[Path, typer.Option("--to", help="Results root to write the runs under (root/<run_id>).",
                                     show_default=False)],
) -> None:
    """Restore packed runs as ordinary run folders (`run` resumes them, `report` reads them);
    pairs the run already holds are kept as they are."""
    from ggn_bench.archive import SUFFIX, unpack_archive

    files = [f for a in archives for f in (sorted(a.glob(f"*{SUFFIX}")) if a.is_dir() else [a])]
    if not files:
        raise GGNError(f"no run archives (*{SUFFIX}) in {', '.join(map(str, archives))}")
    for archive in files:
        done = unpack_archive(archive, to)
        print(f"{done.run_dir}\t{done.written} pairs written\t{done.kept} already there")
