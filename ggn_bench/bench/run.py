"""The grid runner: method x hands x objects -> one results row per trial.

Per (hand, object) the generator is called once and timed (warm-up excluded, simulation
excluded); the grasps are checked (shape, NaN, joint limits) and simulated in worker
processes (one torch thread each) while the next pair is generated. Each pair's trials are
written as one atomic chunk, so a killed run keeps every finished pair and a rerun of the
same command resumes without duplicating a row.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.util
import math
import signal
import threading
import time
import warnings
from collections.abc import Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ggn_bench.bench.grid import Executor, check_executor, make_executor
from ggn_bench.bench.provenance import git_commit, machine_facts, package_versions, pair_seed
from ggn_bench.errors import GGNError
from ggn_bench.generators.grasp import GraspBatch, problems
from ggn_bench.generators.registry import create_generator, option_defaults
from ggn_bench.metrics.columns import missing_metrics
from ggn_bench.sim.backends import DEFAULT_SIM_BACKEND, check_backend, make_evaluator
from ggn_bench.sim.protocol import Protocol
from ggn_bench.sim.trial import failed_trial
from ggn_bench.store import (
    DEFAULT_PRESET,
    TRIAL_SCHEMA,
    Run,
    RunMeta,
    hand_source_digest,
    open_run,
)


@dataclass(frozen=True)
class RunConfig:
    """Everything ``ggn-bench run`` was asked to do."""

    method: str
    hands: tuple[str, ...]
    objects: tuple[str, ...]
    grasps: int = 100
    seed: int = 0
    workers: int = 1
    out: Path = Path("results")
    options: dict[str, Any] = field(default_factory=dict)
    protocol: Protocol = field(default_factory=Protocol)
    hand_source: Path | None = None
    object_preset: str = DEFAULT_PRESET
    object_scale: float | None = None  # for mesh-file objects in other units (0.001: millimetres)
    time_limit_s: float = 600.0  # per prepare() and per generate() call
    executor: str = "process"  # or "ray" (bench.ray_executor); not part of the run: the rows are the same
    ray_address: str | None = None  # a Ray cluster (--executor ray); None: a local Ray instance
    sim_backend: str = DEFAULT_SIM_BACKEND  # SIM_BACKENDS: the simulator of every trial (recorded)
    # the grasp-quality metrics of each grasp, computed in the simulation workers (docs/metrics.md);
    # not part of the run: without them the rows have none, and ``ggn-bench metrics`` adds them
    grasp_metrics: bool = True

    def validate(self) -> None:
        """Refuse a configuration that would run but mean something else than asked."""
        from ggn_bench.objects.process import PRESETS

        check_executor(self.executor, self.ray_address)
        check_backend(self.sim_backend)
        if self.sim_backend == "maniskill" and importlib.util.find_spec("mani_skill") is None:
            raise GGNError("--sim-backend maniskill needs ManiSkill3, which is not installed: "
                           "pip install -e \".[gpu]\" (docs/maniskill.md)")
        if not self.hands:
            raise GGNError("--hand names no hand: give a hand name, a group ('base', 'ablations', 'all', "
                           "'variants') or a comma list")
        if not self.objects:
            raise GGNError("--objects names no object: give an object set (proc40, bench40, ...), a comma list "
                           "or a mesh path")
        if self.grasps < 1:
            raise GGNError(f"--grasps must be at least 1, got {self.grasps}")
        if self.workers < 1:
            raise GGNError(f"--workers must be at least 1, got {self.workers}")
        limit = self.protocol.max_penetration_mm
        if limit is not None and not (limit >= 0 and math.isfinite(limit)):
            raise GGNError(f"--max-penetration-mm must be a number >= 0 (millimetres), got {limit:g}")
        if not (self.time_limit_s > 0 and not math.isnan(self.time_limit_s)):
            raise GGNError(f"--time-limit must be a positive number of seconds, got {self.time_limit_s:g} "
                           f"(use a large value such as 1e9 for no practical limit)")
        if self.object_preset not in PRESETS:
            raise GGNError(f"--preset '{self.object_preset}': unknown; choose one of {', '.join(PRESETS)}")
        if self.hand_source is not None and not Path(self.hand_source).is_dir():
            raise GGNError(f"--hand-source {self.hand_source}: no such folder")
        if self.object_scale is not None:
            from ggn_bench.objects.sources import is_mesh_path

            if not (self.object_scale > 0 and math.isfinite(self.object_scale)):
                raise GGNError(f"--scale must be a positive number, got {self.object_scale:g}")
            if not any(is_mesh_path(o) for o in self.objects):
                raise GGNError("--scale applies to mesh files given to --objects (a path ending in .obj, .stl, ...); "
                               "registered objects are in metres already")


@dataclass
class RunSummary:
    run_dir: Path
    pairs_total: int
    pairs_done_before: int
    pairs_written: int = 0
    trials: int = 0
    successes: int = 0
    failures: int = 0
    interrupted: bool = False


def make_meta(cfg: RunConfig, method_version: str) -> RunMeta:
    return RunMeta(
        method=cfg.method, method_version=method_version, options=dict(sorted(cfg.options.items())),
        protocol=cfg.protocol.to_dict(), protocol_hash=cfg.protocol.hash, seed=cfg.seed, grasps=cfg.grasps,
        created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        packages=package_versions(), git_commit=git_commit(), machine=machine_facts(),
        object_preset=cfg.object_preset, object_scale=cfg.object_scale,
        hand_source=str(cfg.hand_source) if cfg.hand_source is not None else None,
        hand_source_digest=hand_source_digest(cfg.hand_source) if cfg.hand_source is not None else None,
        resolved_options=dict(sorted({**option_defaults(cfg.method), **cfg.options}.items())),
        sim_backend=cfg.sim_backend,
    )


# ---- generation with a time limit -------------------------------------------------------------------
class GenerationTimeout(BaseException):
    """Raised into a generator that overran ``--time-limit``.

    A ``BaseException`` (like ``KeyboardInterrupt``), so a method's ``except Exception`` retry
    loop cannot swallow it; it is raised again every ``REPEAT_S`` until the call returns."""


REPEAT_S = 0.5


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise GenerationTimeout in the main thread after ``seconds`` (SIGALRM; Unix).

    Signals reach only the main thread: called from another thread (a notebook's worker, a GUI)
    the limit is checked only after the call returns, with a warning, rather than failing
    every generation."""
    if not math.isfinite(seconds) or not hasattr(signal, "setitimer"):
        yield
        return
    if threading.current_thread() is not threading.main_thread():
        warnings.warn("the generator time limit is enforced only when the benchmark runs in the main thread",
                      RuntimeWarning, stacklevel=3)
        yield
        return

    def on_alarm(signum, frame):
        raise GenerationTimeout

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds, REPEAT_S)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def call_limited(what: str, fn, limit_s: float, *args: Any) -> tuple[Any, float, str | None]:
    """(value, seconds, failure reason) of ``fn(*args)`` under the time limit.

    Anything the method raises (or a return after the limit, if it swallowed the alarm) is a
    reason recorded with its trials; only user errors (GGNError) and Ctrl-C stop the run."""
    t0 = time.perf_counter()
    try:
        with time_limit(limit_s):
            value = fn(*args)
    except GenerationTimeout:
        return None, float("nan"), f"{what} exceeded the time limit of {limit_s:g} s"
    except GGNError:
        raise
    except Exception as exc:  # a method's bug must not stop the benchmark
        return None, float("nan"), f"{what} raised {type(exc).__name__}: {exc}"
    elapsed = time.perf_counter() - t0
    if elapsed > limit_s:
        return None, float("nan"), f"{what} exceeded the time limit of {limit_s:g} s (returned after {elapsed:.1f} s)"
    return value, elapsed, None


def generate_timed(generator, hand, obj, n: int, seed: int,
                   limit_s: float) -> tuple[GraspBatch | None, float, str | None]:
    """(batch, seconds per grasp, failure reason); a return value that is not a GraspBatch is
    a failure with the reason, not a crash of the runner."""
    batch, seconds, failure = call_limited("generator", generator.generate, limit_s, hand, obj, n, seed)
    if failure is None and not isinstance(batch, GraspBatch):
        return None, float("nan"), f"generator returned {type(batch).__name__}, not a GraspBatch"
    return batch, (seconds / max(n, 1)) if failure is None else seconds, failure


# ---- simulation workers -------------------------------------------------------------------------------
_WORKER_CACHE: dict[tuple, Any] = {}


def _object_args(cfg: RunConfig, obj_name: str) -> dict[str, Any]:
    from ggn_bench.objects import object_args

    return object_args(cfg.object_preset, cfg.object_scale, obj_name)


def simulate_job(hand_name: str, hand_source: str | None, obj_name: str, load_args: dict, protocol: dict,
                 q: np.ndarray, root_T: np.ndarray, sim_backend: str = DEFAULT_SIM_BACKEND,
                 grasp_metrics: bool = True) -> list[dict]:
    """Run trials in this process (a worker or the main one); returns TrialResult dicts, with
    the grasp metrics' columns when ``grasp_metrics``."""
    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object

    key = (hand_name, hand_source, obj_name, tuple(sorted(load_args.items())),
           tuple(sorted((k, str(v)) for k, v in protocol.items())), sim_backend)
    pair = _WORKER_CACHE.get(key)
    if pair is None:
        hand = load_hand(hand_name, Path(hand_source) if hand_source else None)
        obj = load_object(obj_name, **load_args)
        pair = (make_evaluator(sim_backend, hand, obj, Protocol.from_dict(protocol)), hand, obj)
        _WORKER_CACHE.clear()  # one (hand, object) at a time keeps worker memory flat
        _WORKER_CACHE[key] = pair
    ev, hand, obj = pair
    trials = [dataclasses.asdict(r) for r in ev.run(q, root_T)]
    if not grasp_metrics:
        return trials
    return [{**t, **m} for t, m in zip(trials, _metrics_of(hand, obj, protocol["friction"], q, root_T), strict=True)]


def _metrics_of(hand, obj, friction: float, q: np.ndarray, root_T: np.ndarray) -> list[dict]:
    """The grasp metrics' columns of each grasp. A metric must never fail a trial: where they
    cannot be computed the row has none (``metrics_version`` null), and ``ggn-bench metrics``
    computes them later, reporting the reason."""
    from ggn_bench.metrics.evaluate import GraspMetricsEvaluator

    try:
        return [dataclasses.asdict(m) for m in GraspMetricsEvaluator(hand, obj, friction).evaluate(q, root_T)]
    except Exception:  # see the docstring: the trials stand, their metrics are left for later
        return [missing_metrics()] * len(q)


def _simulator_failure(reason: str) -> dict:
    return dataclasses.asdict(failed_trial(reason))


# ---- rows ------------------------------------------------------------------------------------------------------
def _rows(run: Run, cfg: RunConfig, hand, obj, batch: GraspBatch | None, spg: float,
          reasons: list[str | None], sims: dict[int, dict]) -> pd.DataFrame:
    n = cfg.grasps
    nan = float("nan")
    pp = (np.asarray(batch.palm_pose, float) if batch is not None and np.shape(batch.palm_pose) == (n, 7)
          else np.full((n, 7), nan))
    qq = (np.asarray(batch.q, float) if batch is not None and np.shape(batch.q) == (n, hand.dof)
          else np.full((n, hand.dof), nan))
    records = []
    for i in range(n):
        s = sims.get(i)
        records.append({
            "run_id": run.run_id, "method": cfg.method, "hand": hand.name, "hand_hash": hand.spec.content_hash(),
            "object": obj.name, "object_hash": obj.asset_hash, "protocol_hash": cfg.protocol.hash,
            "seed": pair_seed(cfg.seed, hand.name, obj.name), "grasp_index": i,
            "palm_pose": pp[i].tolist(), "q": qq[i].tolist(), "seconds_per_grasp": spg,
            "success": bool(s["success"]) if s else False,
            "final_displacement_m": s["final_displacement_m"] if s else nan,
            "squeeze_displacement_m": s["squeeze_displacement_m"] if s else nan,
            "penetration_mm": s["penetration_mm"] if s else nan,
            "contact_links": int(s["contact_links"]) if s else -1,
            "sim_seconds": s["sim_seconds"] if s else nan,
            "failure": reasons[i] if reasons[i] is not None else (s.get("failure") if s else None),
            "sim_backend": cfg.sim_backend,
            "stopped_at_step": s.get("stopped_at_step") if s else None,
            **{col: (s or {}).get(col, missing) for col, missing in missing_metrics().items()},
        })
    return pd.DataFrame.from_records(records, columns=TRIAL_SCHEMA.names)


def _submit_trials(executor: Executor, cfg: RunConfig, hand, obj_name: str, batch: GraspBatch | None,
                   ok: list[int]) -> list[tuple[list[int], Any]]:
    """The trials of the grasps ``ok`` as one job per worker: [(grasp indices, future)]."""
    if not ok or batch is None:
        return []
    root_T = batch.root_poses(hand)
    per = max(1, -(-len(ok) // max(cfg.workers, 1)))
    futures = []
    for k in range(0, len(ok), per):
        idx = ok[k:k + per]
        futures.append((idx, executor.submit(
            simulate_job, hand.name, str(cfg.hand_source) if cfg.hand_source else None, obj_name,
            _object_args(cfg, obj_name), cfg.protocol.to_dict(), np.asarray(batch.q)[idx], root_T[idx],
            cfg.sim_backend, cfg.grasp_metrics)))
    return futures


# ---- the grid ------------------------------------------------------------------------------------------------
def run_benchmark(cfg: RunConfig, progress: Any = None, generator: Any = None) -> RunSummary:
    """Run (or resume) the grid; ``progress`` is an optional callback(event: dict).

    ``generator``: the method already made from ``cfg`` (the CLI makes it before it opens the
    progress bar, so a bad ``--opt`` is one clean line); made here when not given."""
    cfg.validate()
    generator = generator if generator is not None else create_generator(cfg.method, **cfg.options)
    run = open_run(cfg.out, make_meta(cfg, getattr(generator, "version", "unknown")), lock=True)
    try:
        return _run_grid(cfg, generator, run, progress or (lambda event: None))
    finally:
        run.close()


def _run_grid(cfg: RunConfig, generator, run: Run, emit) -> RunSummary:
    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object

    pairs = [(h, o) for h in cfg.hands for o in cfg.objects]
    for h, o in pairs:
        aside = run.set_aside_damaged(h, o)
        if aside is not None:
            emit({"event": "warning", "message": f"{run.chunk_path(h, o)}: damaged chunk (unreadable); "
                  f"kept as {aside.name} and redone"})
    for tmp in run.removed_temporaries:
        emit({"event": "warning", "message": f"{tmp}: removed a partial file left by a killed run"})
    todo = [(h, o) for h, o in pairs if not run.has_chunk(h, o)]
    for hand_name in dict.fromkeys(h for h, _ in todo):  # a hand the method refuses: said before any work
        getattr(generator, "check_hand", lambda hand: None)(load_hand(hand_name, cfg.hand_source))
    summary = RunSummary(run.path, len(pairs), len(pairs) - len(todo))
    emit({"event": "start", "run_dir": str(run.path), "pairs": len(pairs), "todo": len(todo), "grasps": cfg.grasps})

    in_flight: list[tuple[Any, ...]] = []
    warmed: set[str] = set()

    def worker_died(what: str) -> GGNError:
        return GGNError(
            f"a simulation worker died while testing {what} (killed by the operating system, most often "
            f"for lack of memory: see `dmesg`); the {summary.pairs_done_before + summary.pairs_written} "
            f"pairs already in {run.path} are kept: rerun the same command to resume")

    def finish(entry) -> None:
        hand, obj, batch, spg, reasons, futures = entry
        sims: dict[int, dict] = {}
        for idx, fut in futures:
            try:
                results = fut.result()
            except BrokenProcessPool:
                raise worker_died(f"hand '{hand.name}' on object '{obj.name}'") from None
            except GGNError as exc:  # the hand or object cannot be simulated: its trials fail
                results = [_simulator_failure(str(exc))] * len(idx)
            except Exception as exc:  # the simulator raised outside a trial (loading the hand)
                results = [_simulator_failure(f"simulator raised {type(exc).__name__} for hand "
                                              f"'{hand.name}' on '{obj.name}': {exc}")] * len(idx)
            for i, r in zip(idx, results):
                sims[i] = r
        rows = _rows(run, cfg, hand, obj, batch, spg, reasons, sims)
        run.write_chunk(hand.name, obj.name, rows)
        summary.pairs_written += 1
        summary.trials += len(rows)
        summary.successes += int(rows["success"].sum())
        summary.failures += int(rows["failure"].notna().sum())
        emit({"event": "chunk", "hand": hand.name, "object": obj.name, "trials": len(rows),
              "successes": int(rows["success"].sum())})

    with make_executor(cfg.executor, cfg.workers, address=cfg.ray_address) as executor:
        for hand_name, obj_name in todo:
            hand = load_hand(hand_name, cfg.hand_source)
            obj = load_object(obj_name, **_object_args(cfg, obj_name))
            _, _, failure = call_limited("generator.prepare()", generator.prepare, cfg.time_limit_s, hand, obj)
            seed = pair_seed(cfg.seed, hand_name, obj_name)
            if failure is None and hand_name not in warmed:  # first call per hand pays for lazy set-up; not timed
                generate_timed(generator, hand, obj, min(cfg.grasps, 2), seed ^ 0x5A5A, cfg.time_limit_s)
                warmed.add(hand_name)
            batch, spg = None, float("nan")
            if failure is None:
                batch, spg, failure = generate_timed(generator, hand, obj, cfg.grasps, seed, cfg.time_limit_s)
            reasons = [failure] * cfg.grasps if batch is None else problems(batch, hand, cfg.grasps)
            ok = [i for i, r in enumerate(reasons) if r is None]
            try:
                futures = _submit_trials(executor, cfg, hand, obj_name, batch, ok)
            except BrokenProcessPool:
                raise worker_died(f"hand '{hand_name}' on object '{obj_name}'") from None
            in_flight.append((hand, obj, batch, spg, reasons, futures))
            # keep at most one pair queued behind the one being simulated
            while len(in_flight) > 1 or (in_flight and all(f.done() for _, f in in_flight[0][5])):
                finish(in_flight.pop(0))
        while in_flight:
            finish(in_flight.pop(0))
    summary.interrupted = executor.interrupted
    emit({"event": "end", **summary.__dict__})
    return summary
