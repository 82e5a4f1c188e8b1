"""``--executor ray``: both grids as Ray tasks on a local Ray (2 CPUs, started once here).

The run grid writes row for row what the process pool writes, and resumes a run the pool
began; a synthesis pair comes out byte for byte as it does in this process, its progress
events reach the parent, and a worker that dies is retried once; one that dies every time
stops the grid with the reason, keeping what was written. Bad choices are one-line errors.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import shutil
import sys
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pandas as pd
import pytest

from ggn_bench.bench.run import RunConfig, run_benchmark
from ggn_bench.cli import main
from ggn_bench.data.format import GraspDataset
from ggn_bench.data.optimizer import AnnealingParams
from ggn_bench.data.runner import SynthJob, run_synthesis
from ggn_bench.data.synth import fast_recipe
from ggn_bench.errors import GGNError
from ggn_bench.generators.heuristic import HeuristicGenerator
from ggn_bench.store import find_runs, read_chunks
from tests.bench.test_grid import square_and_report

ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")

from ggn_bench.bench.ray_executor import RayExecutor, WorkerDied  # noqa: E402 - needs ray

HERE = "tests.bench.test_ray_executor"
HANDS, OBJECTS = ("allegro", "barrett"), ("proc40/cube_medium", "proc40/cylinder_medium")
VOLATILE = ["seconds_per_grasp", "sim_seconds"]  # wall-clock measurements


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """One local Ray for the module; the executors find it initialised and leave it running."""
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
    yield
    ray.shutdown()


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=VOLATILE).sort_values(["hand", "object", "grasp_index"]).reset_index(drop=True)


# ---- jobs that misbehave in their worker ----------------------------------------------------------
def exit_unless_marked(marker: str, value: int) -> int:
    """Kill this worker the first time (no marker yet), as the OOM killer would; return ``value`` after."""
    if not Path(marker).exists():
        Path(marker).touch()
        os._exit(1)
    return value


def always_exit() -> None:
    os._exit(1)


class ExitOnce(HeuristicGenerator):
    """The heuristic, but the first ``generate`` in a fresh state kills its worker (``always``: every one)."""

    def __init__(self, marker: str = "", always: bool = False) -> None:
        super().__init__()
        self.marker, self.always = marker, always

    def generate(self, hand, obj, n, seed):
        if self.always or not Path(self.marker).exists():
            Path(self.marker).touch()
            os._exit(1)
        return super().generate(hand, obj, n, seed)


# ---- the executor itself ------------------------------------------------------------------------
def test_jobs_run_in_ray_workers_and_their_events_reach_the_parent():
    events: list[dict] = []
    with RayExecutor(2, events.append) as pool:
        results = [f.result() for f in [pool.submit(square_and_report, x) for x in range(5)]]
        bad = pool.submit(int, "not a number")
        with pytest.raises(ValueError, match="not a number"):  # the job's own exception, not Ray's wrapper
            bad.result()
    assert [r for r, _ in results] == [0, 1, 4, 9, 16]
    assert os.getpid() not in {pid for _, pid in results}
    assert sorted(e["x"] for e in events) == [0, 1, 2, 3, 4]
    assert not pool.interrupted and ray.is_initialized()  # not ours to shut down


def test_a_killed_worker_is_retried_once_and_a_second_death_is_reported(tmp_path):
    marker = tmp_path / "died"
    with RayExecutor(2) as pool:
        assert pool.submit(exit_unless_marked, str(marker), 7).result() == 7
        assert marker.exists()  # the first try did die
        with pytest.raises(WorkerDied, match=r"the Ray worker running always_exit\(\) died 2 times") as exc:
            pool.submit(always_exit).result()
    assert isinstance(exc.value, BrokenProcessPool) and isinstance(exc.value, GGNError)


# ---- the run grid -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The same tiny heuristic grid through the process pool and through Ray (2 workers each)."""
    root = tmp_path_factory.mktemp("runs")
    base = dict(method="heuristic", hands=HANDS, objects=OBJECTS, grasps=3, workers=2)
    pool = run_benchmark(RunConfig(**base, out=root / "process"))
    on_ray = run_benchmark(RunConfig(**base, out=root / "ray", executor="ray"))
    return pool, on_ray


def test_a_ray_run_is_row_for_row_the_process_pool_run(two_runs):
    pool, on_ray = two_runs
    assert on_ray.run_dir.name == pool.run_dir.name  # the executor is not part of what a run is
    assert on_ray.trials == pool.trials == 12 and on_ray.pairs_written == 4
    a, b = comparable(read_chunks(pool.run_dir)), comparable(read_chunks(on_ray.run_dir))
    pd.testing.assert_frame_equal(a, b)
    assert a["failure"].isna().all() and a["success"].any()


def test_ray_resumes_a_run_and_does_only_the_missing_pairs(two_runs, tmp_path, capsys):
    pool, _ = two_runs
    out = tmp_path / "out"
    shutil.copytree(pool.run_dir, out / pool.run_dir.name)
    shutil.rmtree(out / pool.run_dir.name / "chunks" / "barrett")  # as if killed after the allegro pairs
    kept = {p: p.stat().st_mtime_ns for p in (out / pool.run_dir.name).glob("chunks/*/*.parquet")}
    assert len(kept) == 2
    main(["run", "--method", "heuristic", "--hand", ",".join(HANDS), "--objects", ",".join(OBJECTS),
          "--grasps", "3", "--workers", "2", "--out", str(out), "--executor", "ray"])
    err = capsys.readouterr().err
    assert "4 (hand, object) pairs, 2 already done" in err and "wrote 2 pairs (6 trials" in err
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # the finished pairs were not redone
    (run,) = find_runs([out])
    pd.testing.assert_frame_equal(comparable(read_chunks(run)), comparable(read_chunks(pool.run_dir)))


# ---- the synthesis grid ----------------------------------------------------------------------------
def _synth_job(out: Path, marker: Path, **kw) -> SynthJob:
    cfg = dataclasses.replace(fast_recipe(), per_object=2, batch=8, max_rounds=1, annealing=AnnealingParams(steps=10),
                              start_method=f"{HERE}:ExitOnce",
                              start_options={"marker": str(marker), "always": kw.pop("always", False)})
    return SynthJob(hands=("allegro",), objects=(OBJECTS[0],), out=out, config=cfg, **kw)


def test_a_synthesis_pair_on_ray_survives_its_worker_dying_and_matches_this_process(tmp_path):
    marker = tmp_path / "died"
    events: list[dict] = []
    on_ray = run_synthesis(_synth_job(tmp_path / "ray", marker, workers=2, executor="ray"), events.append)
    assert marker.exists()  # the first try killed its worker; Ray ran the pair again
    here = run_synthesis(_synth_job(tmp_path / "here", marker))  # inline, the marker is there now
    (a,), (b,) = here.reports, on_ray.reports
    assert (dataclasses.replace(a, optimize_s=0.0, simulate_s=0.0)
            == dataclasses.replace(b, optimize_s=0.0, simulate_s=0.0))
    assert a.simulated > 0
    pd.testing.assert_frame_equal(GraspDataset(tmp_path / "here").load("allegro", OBJECTS[0]),
                                  GraspDataset(tmp_path / "ray").load("allegro", OBJECTS[0]))
    kinds = [e["event"] for e in events]
    assert "simulated" in kinds and kinds.index("simulated") < kinds.index("pair")  # through the queue actor


def test_a_synthesis_pair_whose_worker_always_dies_stops_the_run_with_the_reason(tmp_path):
    out = tmp_path / "set"
    with pytest.raises(GGNError, match=r"_pair_job\(allegro, proc40/cube_medium\) died 2 times"):
        run_synthesis(_synth_job(out, tmp_path / "died", workers=2, executor="ray", always=True))
    assert not GraspDataset(out).has("allegro", OBJECTS[0])  # not written as done: a rerun tries it again


# ---- choosing the executor ---------------------------------------------------------------------------
@pytest.mark.parametrize("args,needle", [
    (("--executor", "dask"), "--executor 'dask': unknown; choose one of process, ray"),
    (("--ray-address", "auto"), "--ray-address applies to --executor ray only"),
    (("--executor", "ray", "--ray-address", "127.0.0.1:1"), "--ray-address 127.0.0.1:1: nothing answers there"),
])
@pytest.mark.parametrize("grid", ["run", "data synth"])
def test_a_bad_executor_choice_is_one_line(capsys, tmp_path, grid, args, needle):
    first = {"run": ["run", "--method", "random", "--hand", "allegro", "--grasps", "1"],
             "data synth": ["data", "synth", "--hands", "allegro"]}[grid]
    with pytest.raises(SystemExit) as exc:
        main([*first, "--objects", OBJECTS[0], "--out", str(tmp_path / "out"), *args])
    errors = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("error:")]
    assert exc.value.code == 2 and len(errors) == 1 and needle in errors[0]
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_without_ray_installed_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if not installed
    cfg = RunConfig(method="random", hands=("allegro",), objects=(OBJECTS[0],), executor="ray")
    with pytest.raises(GGNError, match=r"--executor ray needs Ray, which is not installed: pip install -e '\.\[ray\]'"):
        cfg.validate()
