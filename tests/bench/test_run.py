"""The runner and store: exact repeatability, resume after SIGKILL, failures with reasons."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
import trimesh

from ggn_bench.bench.cli import ProgressLines
from ggn_bench.bench.run import RunConfig, run_benchmark
from ggn_bench.store import find_runs, read_chunks

VOLATILE = ["seconds_per_grasp", "sim_seconds"]  # wall-clock measurements


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> list[str]:
    d = tmp_path_factory.mktemp("meshes")
    out = []
    for i, r in enumerate([0.028, 0.032, 0.036]):
        p = d / f"cyl{i}.stl"
        trimesh.creation.cylinder(radius=r, height=0.1, sections=24).export(p)
        out.append(str(p))
    return out


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=VOLATILE).sort_values(["hand", "object", "grasp_index"]).reset_index(drop=True)


def test_identical_results_across_runs_and_worker_counts(tmp_path, meshes):
    base = dict(method="heuristic", hands=("allegro", "barrett"), objects=tuple(meshes[:2]), grasps=3)
    a = run_benchmark(RunConfig(**base, out=tmp_path / "a"))
    b = run_benchmark(RunConfig(**base, out=tmp_path / "b", workers=2))
    assert a.trials == 12 and a.run_dir.name == b.run_dir.name
    da, db = comparable(read_chunks(a.run_dir)), comparable(read_chunks(b.run_dir))
    pd.testing.assert_frame_equal(da, db)
    assert da["failure"].isna().all()
    assert (da["seed"].nunique() == 4) and set(da["hand"]) == {"allegro", "barrett"}


def test_rerun_resumes_without_duplicates(tmp_path, meshes):
    cfg = RunConfig(method="random", hands=("allegro",), objects=tuple(meshes[:2]), grasps=2, out=tmp_path)
    first = run_benchmark(cfg)
    again = run_benchmark(cfg)
    assert first.pairs_written == 2 and again.pairs_written == 0 and again.pairs_done_before == 2
    bigger = run_benchmark(RunConfig(**{**cfg.__dict__, "objects": tuple(meshes)}))
    assert bigger.pairs_written == 1
    df = read_chunks(first.run_dir)
    assert len(df) == 6 and not df.duplicated(["hand", "object", "grasp_index"]).any()


def test_sigkill_mid_run_then_rerun_matches_uninterrupted(tmp_path, meshes):
    args = ["--method", "heuristic", "--hand", "allegro", "--objects", ",".join(meshes), "--grasps", "3"]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    cmd = [sys.executable, "-c", "from ggn_bench.cli import main; main()", "run", *args]
    killed_out = tmp_path / "killed"
    proc = subprocess.Popen([*cmd, "--out", str(killed_out)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    while time.time() < deadline and not list(killed_out.glob("*/chunks/*/*.parquet")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    written = list(killed_out.glob("*/chunks/*/*.parquet"))
    assert 1 <= len(written) < 3, "expected the kill to land mid-run"
    rerun = subprocess.run([*cmd, "--out", str(killed_out)], env=env, check=True, capture_output=True, text=True)
    assert "progress: 1/" in rerun.stderr, "a log file (stderr not a terminal) gets plain progress lines"
    subprocess.run([*cmd, "--out", str(tmp_path / "clean")], env=env, check=True, capture_output=True)
    resumed = comparable(read_chunks(find_runs([killed_out])[0]))
    clean = comparable(read_chunks(find_runs([tmp_path / "clean"])[0]))
    pd.testing.assert_frame_equal(resumed, clean)
    assert len(resumed) == 9


def test_progress_lines_are_throttled_but_report_the_first_and_last_chunk():
    lines = ProgressLines(every_s=3600.0)
    first = lines(1, 4, 100, 25, 20.0)
    assert first is not None and "1/4 pairs" in first and "5.0 trials/s" in first and "success 25.0%" in first
    assert "remaining 1.0m" in first
    assert lines(2, 4, 200, 50, 40.0) is None
    assert "4/4 pairs" in lines(4, 4, 400, 100, 80.0)


@pytest.mark.parametrize("method,needle,count", [
    ("tests.plugins:RaisingGenerator", "generator raised RuntimeError: model exploded", 3),
    ("tests.plugins:NaNGenerator", "non-finite grasp", 2),
    ("tests.plugins:WrongShapeGenerator", "expected (3, 7) and (3, 16)", 3),
])
def test_bad_generators_are_recorded_as_failures(tmp_path, meshes, method, needle, count):
    s = run_benchmark(RunConfig(method=method, hands=("allegro",), objects=(meshes[0],), grasps=3, out=tmp_path))
    df = read_chunks(s.run_dir)
    assert len(df) == 3 and not df["success"].any()
    assert df["failure"].fillna("").str.contains(needle, regex=False).sum() == count


def test_hanging_generator_hits_the_time_limit(tmp_path, meshes):
    t0 = time.time()
    s = run_benchmark(RunConfig(method="tests.plugins:SlowGenerator", hands=("allegro",), objects=(meshes[0],),
                                grasps=2, out=tmp_path, time_limit_s=1.0))
    assert time.time() - t0 < 20
    df = read_chunks(s.run_dir)
    assert df["failure"].str.contains("time limit of 1 s").all()


@pytest.mark.skipif(not os.path.exists("/proc/self/task"), reason="finds the worker processes through Linux /proc")
def test_a_killed_simulation_worker_is_a_clear_error_and_keeps_finished_pairs(tmp_path, meshes):
    import threading
    from pathlib import Path

    from ggn_bench.errors import GGNError

    cfg = RunConfig(method="heuristic", hands=("allegro",), objects=tuple(meshes), grasps=40, workers=2, out=tmp_path)
    outcome: dict = {}

    def target() -> None:
        try:
            outcome["summary"] = run_benchmark(cfg)
        except BaseException as exc:  # noqa: BLE001 - inspected below
            outcome["error"] = exc

    thread = threading.Thread(target=target)
    thread.start()
    deadline = time.time() + 240
    while time.time() < deadline and not list(tmp_path.glob("*/chunks/*/*.parquet")):
        time.sleep(0.05)  # the first pair is written; the second is being simulated
    tasks = Path(f"/proc/{os.getpid()}/task")
    children = [int(pid) for t in tasks.iterdir() for pid in (t / "children").read_text().split()]
    workers = [pid for pid in children if "resource_tracker" not in Path(f"/proc/{pid}/cmdline").read_text()]
    assert workers, "expected live simulation workers"
    os.kill(workers[0], signal.SIGKILL)
    thread.join(240)
    error = outcome.get("error")
    assert isinstance(error, GGNError), f"expected a GGNError, got {outcome}"
    assert "simulation worker died" in str(error) and "rerun the same command to resume" in str(error)
    assert "allegro" in str(error)
    kept = read_chunks(find_runs([tmp_path])[0])
    assert len(kept) >= 40 and len(kept) % 40 == 0  # whole pairs only
