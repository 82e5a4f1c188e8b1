"""The grid runner: method x hands x objects -> one results row per trial.

Per (hand, object) the generator is called once and timed (warm-up excluded, simulation
excluded); the grasps are checked (shape, NaN, joint limits) and simulated in worker
processes (one torch thread each) while the next pair is generated. Each pair's trials are
written as one atomic chunk, so a killed run keeps every finished pair and a rerun of the
same command resumes without duplicating a row.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import signal
import subprocess
import threading
import time
import warnings
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ggn_bench import __version__, paths
from ggn_bench.errors import GGNError
from ggn_bench.generators.registry import create_generator
from ggn_bench.grasp import GraspBatch, problems
from ggn_bench.sim.protocol import Protocol
from ggn_bench.store import TRIAL_SCHEMA, Run, RunMeta, open_run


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
    object_preset: str = "fast"
    time_limit_s: float = 600.0  # per generate() call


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


def pair_seed(seed: int, hand: str, obj: str) -> int:
    """A per-(hand, object) seed: results do not depend on grid order or on what else ran."""
    h = hashlib.sha256(f"{seed}|{hand}|{obj}".encode()).digest()
    return int.from_bytes(h[:4], "little")


# ---- provenance ---------------------------------------------------------------------------------
def _package_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"ggn-bench": __version__}
    for pkg in ("torch", "sapien", "numpy", "trimesh", "coacd", "yourdfpy", "pandas"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "absent"
    return out


def _git_commit() -> str:
    """HEAD of the checkout the package runs from, with ``+dirty`` for uncommitted changes."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(paths.REPO_DIR), *args], capture_output=True,
                              text=True, timeout=5).stdout.strip()
    try:
        head = git("rev-parse", "HEAD")
        return f"{head}+dirty" if head and git("status", "--porcelain", "--untracked-files=no") else head
    except (OSError, subprocess.SubprocessError):
        return ""


def make_meta(cfg: RunConfig, method_version: str) -> RunMeta:
    return RunMeta(
        method=cfg.method, method_version=method_version, options=dict(sorted(cfg.options.items())),
        protocol=cfg.protocol.to_dict(), protocol_hash=cfg.protocol.hash, seed=cfg.seed, grasps=cfg.grasps,
        created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        packages=_package_versions(), git_commit=_git_commit(),
        machine={"platform": platform.platform(), "python": platform.python_version(),
                 "cpus": os.cpu_count(), "processor": platform.processor()},
    )


# ---- generation with a time limit -------------------------------------------------------------------
class GenerationTimeout(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise GenerationTimeout in the main thread after ``seconds`` (SIGALRM; Unix).

    Signals reach only the main thread: called from another thread (a notebook's worker, a GUI)
    the limit is not enforced, with a warning, rather than failing every generation."""
    if seconds <= 0 or not hasattr(signal, "setitimer"):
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
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def generate_timed(generator, hand, obj, n: int, seed: int, limit_s: float) -> tuple[GraspBatch | None, float, str | None]:
    """(batch, seconds per grasp, failure reason)."""
    t0 = time.perf_counter()
    try:
        with time_limit(limit_s):
            batch = generator.generate(hand, obj, n, seed)
    except GenerationTimeout:
        return None, float("nan"), f"generator exceeded the time limit of {limit_s:g} s"
    except GGNError:
        raise
    except Exception as exc:  # a method's bug must not stop the benchmark
        return None, float("nan"), f"generator raised {type(exc).__name__}: {exc}"
    return batch, (time.perf_counter() - t0) / max(n, 1), None


# ---- simulation workers -------------------------------------------------------------------------------
_WORKER_CACHE: dict[tuple, Any] = {}


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C


def simulate_job(hand_name: str, hand_source: str | None, obj_name: str, preset: str, protocol: dict,
                 q: np.ndarray, root_T: np.ndarray) -> list[dict]:
    """Run trials in this process (a worker or the main one); returns TrialResult dicts."""
    import dataclasses

    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object
    from ggn_bench.sim.sapien_eval import GraspEvaluator

    key = (hand_name, hand_source, obj_name, preset, tuple(sorted((k, str(v)) for k, v in protocol.items())))
    ev = _WORKER_CACHE.get(key)
    if ev is None:
        hand = load_hand(hand_name, Path(hand_source) if hand_source else None)
        obj = load_object(obj_name, preset=preset)
        ev = GraspEvaluator(hand, obj, Protocol.from_dict(protocol))
        _WORKER_CACHE.clear()  # one (hand, object) at a time keeps worker memory flat
        _WORKER_CACHE[key] = ev
    return [dataclasses.asdict(r) for r in ev.run(q, root_T)]


class _InlineExecutor:
    """workers=1: simulate in this process (same results, easier to debug)."""

    def submit(self, fn, *args) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            fut.set_exception(exc)
        return fut

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        pass


# ---- rows ------------------------------------------------------------------------------------------------------
def _rows(run: Run, cfg: RunConfig, hand, obj, batch: GraspBatch | None, spg: float,
          reasons: list[str | None], sims: dict[int, dict]) -> pd.DataFrame:
    n = cfg.grasps
    nan = float("nan")
    pp = np.asarray(batch.palm_pose, float) if batch is not None and np.shape(batch.palm_pose) == (n, 7) else np.full((n, 7), nan)
    qq = np.asarray(batch.q, float) if batch is not None and np.shape(batch.q) == (n, hand.dof) else np.full((n, hand.dof), nan)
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
            "failure": reasons[i],
        })
    return pd.DataFrame.from_records(records, columns=TRIAL_SCHEMA.names)


# ---- the grid ------------------------------------------------------------------------------------------------
def run_benchmark(cfg: RunConfig, progress: Any = None) -> RunSummary:
    """Run (or resume) the grid; ``progress`` is an optional callback(event: dict)."""
    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object

    if cfg.grasps < 1:
        raise GGNError(f"--grasps must be at least 1, got {cfg.grasps}")
    generator = create_generator(cfg.method, **cfg.options)
    run = open_run(cfg.out, make_meta(cfg, getattr(generator, "version", "unknown")))
    pairs = [(h, o) for h in cfg.hands for o in cfg.objects]
    todo = [(h, o) for h, o in pairs if not run.has_chunk(h, o)]
    summary = RunSummary(run.path, len(pairs), len(pairs) - len(todo))
    emit = progress or (lambda event: None)
    emit({"event": "start", "run_dir": str(run.path), "pairs": len(pairs), "todo": len(todo), "grasps": cfg.grasps})

    executor = (_InlineExecutor() if cfg.workers <= 1 else
                ProcessPoolExecutor(max_workers=cfg.workers, initializer=_worker_init,
                                    mp_context=__import__("multiprocessing").get_context("spawn")))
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

    try:
        for hand_name, obj_name in todo:
            hand = load_hand(hand_name, cfg.hand_source)
            obj = load_object(obj_name, preset=cfg.object_preset)
            generator.prepare(hand, obj)
            seed = pair_seed(cfg.seed, hand_name, obj_name)
            if hand_name not in warmed:  # first call per hand pays for lazy set-up; not timed
                generate_timed(generator, hand, obj, min(cfg.grasps, 2), seed ^ 0x5A5A, cfg.time_limit_s)
                warmed.add(hand_name)
            batch, spg, failure = generate_timed(generator, hand, obj, cfg.grasps, seed, cfg.time_limit_s)
            reasons = [failure] * cfg.grasps if batch is None else problems(batch, hand, cfg.grasps)
            ok = [i for i, r in enumerate(reasons) if r is None]
            futures = []
            if ok:
                root_T = batch.root_poses(hand) if batch is not None else None
                per = max(1, -(-len(ok) // max(cfg.workers, 1)))
                for k in range(0, len(ok), per):
                    idx = ok[k:k + per]
                    try:
                        futures.append((idx, executor.submit(
                            simulate_job, hand_name, str(cfg.hand_source) if cfg.hand_source else None, obj_name,
                            cfg.object_preset, cfg.protocol.to_dict(), np.asarray(batch.q)[idx], root_T[idx])))
                    except BrokenProcessPool:
                        raise worker_died(f"hand '{hand_name}' on object '{obj_name}'") from None
            in_flight.append((hand, obj, batch, spg, reasons, futures))
            # keep at most one pair queued behind the one being simulated
            while len(in_flight) > 1 or (in_flight and all(f.done() for _, f in in_flight[0][5])):
                finish(in_flight.pop(0))
        while in_flight:
            finish(in_flight.pop(0))
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        executor.shutdown(wait=not summary.interrupted, cancel_futures=True)
    emit({"event": "end", **summary.__dict__})
    return summary
