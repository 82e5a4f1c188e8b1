"""What a user tried that broke the runner (the probe of issue 16): each case ends as a clear
one-line error with exit code 2, or as failures recorded with their reason, and never loses or
mixes results already written."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
import trimesh

from ggn_bench.bench.run import RunConfig, run_benchmark
from ggn_bench.cli import main
from ggn_bench.errors import GGNError
from ggn_bench.store import find_runs, load_meta, read_chunks


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> list[str]:
    d = tmp_path_factory.mktemp("meshes")
    out = []
    for name, r in (("cyl", 0.03), ("bad_cyl", 0.032)):
        p = d / f"{name}.stl"
        trimesh.creation.cylinder(radius=r, height=0.1, sections=24).export(p)
        out.append(str(p))
    return out


def cli(capsys, *args: str) -> tuple[int, str]:
    """Exit code and stderr of ``ggn-bench ARGS`` in this process."""
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    return exc.value.code, capsys.readouterr().err


def one_line_error(err: str, after_progress: bool = False) -> str:
    """The error line; alone on stderr, or (``after_progress``) the last line after progress lines."""
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error:")]
    assert len(errors) == 1 and lines[-1] == errors[0] and "Traceback" not in err, err
    assert after_progress or len(lines) == 1, err
    return errors[0]


# ---- D1: workers die with their parent --------------------------------------------------------
def _children(pid: int) -> list[int]:
    tasks = Path(f"/proc/{pid}/task")
    return [int(c) for t in tasks.iterdir() for c in (t / "children").read_text().split()]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")  # a zombie has exited; its new parent has not reaped it


GRIDS = {  # the two grids that share bench.grid.WorkerPool
    "run": ["run", "--method", "heuristic", "--hand", "allegro", "--grasps", "40"],
    "data synth": ["data", "synth", "--hands", "allegro", "--per-object", "200"],
}


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="finds the worker processes through Linux /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
@pytest.mark.parametrize("grid", list(GRIDS))
def test_d1_workers_exit_when_the_runner_is_killed(tmp_path, meshes, sig, grid):
    cmd = [sys.executable, "-c", "from ggn_bench.cli import main; main()", *GRIDS[grid],
           "--objects", ",".join(meshes), "--workers", "2", "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "PYTHONWARNINGS": "ignore"})
    deadline = time.time() + 240
    children: list[int] = []
    while time.time() < deadline and len(children) < 3:  # two workers and the resource tracker
        time.sleep(0.2)
        children = _children(proc.pid) if proc.poll() is None else []
    assert len(children) >= 3, f"expected the workers to start, got {children}"
    time.sleep(2.0)  # the workers are simulating the first pair
    proc.send_signal(sig)
    proc.wait(30)
    deadline = time.time() + 20
    while time.time() < deadline and any(_alive(c) for c in children):
        time.sleep(0.2)
    assert not [c for c in children if _alive(c)], "workers outlived the runner"


# ---- D2: the time limit cannot be swallowed or switched off -------------------------------------
def test_d2_a_generator_that_catches_exception_still_hits_the_time_limit(tmp_path, meshes):
    t0 = time.time()
    s = run_benchmark(RunConfig(method="tests.plugins:SwallowingSlowGenerator", hands=("allegro",),
                                objects=(meshes[0],), grasps=2, out=tmp_path, time_limit_s=1.0))
    assert time.time() - t0 < 15  # it would run 30 s per call if the alarm were swallowed
    df = read_chunks(s.run_dir)
    assert df["failure"].str.contains("exceeded the time limit of 1 s").all()


@pytest.mark.parametrize("limit", ["0", "-3", "nan"])
def test_d2_a_time_limit_that_is_not_positive_is_refused(capsys, tmp_path, meshes, limit):
    code, err = cli(capsys, "run", "--method", "random", "--hand", "allegro", "--objects", meshes[0],
                    "--grasps", "1", "--out", str(tmp_path), "--time-limit", limit)
    assert code == 2 and "--time-limit must be a positive number" in one_line_error(err)
    assert not list(tmp_path.iterdir())  # refused before anything is written


# ---- D3, D4: a method that fails in prepare() or returns the wrong thing ---------------------------
def test_d3_prepare_that_raises_fails_that_pair_only(tmp_path, meshes):
    s = run_benchmark(RunConfig(method="tests.plugins:PrepareRaisingGenerator", hands=("allegro",),
                                objects=tuple(meshes), grasps=2, out=tmp_path))
    df = read_chunks(s.run_dir)
    assert len(df) == 4 and s.pairs_written == 2
    bad = df[df["object"].str.contains("bad_cyl")]
    good = df[~df["object"].str.contains("bad_cyl")]
    assert bad["failure"].str.contains("generator.prepare() raised RuntimeError: cannot read the object",
                                       regex=False).all()
    assert good["failure"].isna().all()  # the other pair ran


@pytest.mark.parametrize("method,needle",
                         [("tests.plugins:NoneGenerator", "generator returned NoneType, not a GraspBatch"),
                          ("tests.plugins:TupleGenerator", "generator returned tuple, not a GraspBatch")])
def test_d4_a_generator_returning_something_else_is_a_recorded_failure(tmp_path, meshes, method, needle):
    s = run_benchmark(RunConfig(method=method, hands=("allegro",), objects=(meshes[0],), grasps=2, out=tmp_path))
    df = read_chunks(s.run_dir)
    assert len(df) == 2 and df["failure"].eq(needle).all() and not df["success"].any()


# ---- D12, D13: --opt is checked against what the method takes ---------------------------------------
@pytest.mark.parametrize("method,opt,needle", [
    ("heuristic", "standof=0.01", "unknown option 'standof'; did you mean 'standoff'?"),
    ("heuristic", "foo=1", "unknown option 'foo'"),
    ("random", "foo=1", "unknown option 'foo' (it takes: no options)"),
    ("heuristic", "close_steps=-3", "close_steps must be >= 1, got -3"),
    ("heuristic", "standoff=abc", "--opt standoff='abc': expected a number"),
    ("heuristic", "close_steps=2.5x", "--opt close_steps='2.5x': expected an integer"),
    ("heuristic", "close_steps=2.5", "--opt close_steps=2.5: expected an integer"),
    ("graspgraphnet", "steps=three", "--opt steps='three': expected an integer"),
])
def test_d12_d13_bad_options_are_one_line_errors(capsys, tmp_path, meshes, method, opt, needle):
    code, err = cli(capsys, "run", "--method", method, "--hand", "allegro", "--objects", meshes[0],
                    "--grasps", "1", "--out", str(tmp_path), "--opt", opt)
    assert code == 2 and needle in one_line_error(err)
    assert not list(tmp_path.iterdir())


def test_d12_options_are_converted_to_their_declared_type():
    from ggn_bench.generators.heuristic import HeuristicGenerator
    from ggn_bench.generators.registry import check_options, create_generator

    checked = check_options("heuristic", HeuristicGenerator, {"standoff": 0, "close_steps": 10.0})
    assert checked == {"standoff": 0.0, "close_steps": 10}
    assert isinstance(checked["standoff"], float) and isinstance(checked["close_steps"], int)
    gen = create_generator("heuristic", standoff=0, close_steps=10.0)
    assert gen.standoff == 0.0 and gen.close_steps == 10


# ---- D14: the preset and the hand source are part of what a run is ---------------------------------
def test_d14_another_preset_or_hand_source_is_another_run(tmp_path, meshes, reference_hands):
    base = dict(method="random", hands=("allegro",), objects=(meshes[0],), grasps=1, out=tmp_path)
    fast = run_benchmark(RunConfig(**base))
    paper = run_benchmark(RunConfig(**base, object_preset="paper"))
    source = run_benchmark(RunConfig(**base, hand_source=reference_hands))
    assert len({fast.run_dir, paper.run_dir, source.run_dir}) == 3
    assert paper.pairs_done_before == 0 and source.pairs_done_before == 0
    meta = load_meta(source.run_dir)
    assert meta.object_preset == "fast" and meta.hand_source == str(reference_hands) and meta.hand_source_digest
    assert load_meta(paper.run_dir).object_preset == "paper"
    assert run_benchmark(RunConfig(**base)).pairs_done_before == 1  # the default run resumes as before


@pytest.mark.parametrize("args,needle", [
    (("--preset", "turbo"), "--preset 'turbo': unknown; choose one of fast, paper"),
    (("--hand-source", "/nonexistent"), "--hand-source /nonexistent: no such folder"),
])
def test_d14_an_unknown_preset_or_missing_hand_source_is_refused(capsys, tmp_path, meshes, args, needle):
    first = ["run", "--method", "random", "--hand", "allegro", "--objects", meshes[0], "--grasps", "1",
             "--out", str(tmp_path)]
    run_benchmark(RunConfig(method="random", hands=("allegro",), objects=(meshes[0],), grasps=1, out=tmp_path))
    code, err = cli(capsys, *first, *args)  # the chunks exist: it must not say "already done"
    assert code == 2 and needle in one_line_error(err)


def test_d14_runs_made_before_these_were_recorded_keep_their_ids(tmp_path):
    """A meta.json written before the preset, scale, hand source and the protocol's loading
    policies were recorded (tests/fixtures: the heuristic smoke reference as first committed)
    reads back as the defaults of then: its run id and protocol hash are unchanged."""
    import dataclasses
    import shutil

    from ggn_bench.sim.protocol import Protocol

    run = tmp_path / "heuristic-s0-n10-c36e31f5"
    run.mkdir()
    shutil.copy(Path(__file__).parents[1] / "fixtures" / "legacy_run_meta.json", run / "meta.json")
    raw = json.loads((run / "meta.json").read_text())
    assert "object_preset" not in raw and "zero_effort_nm" not in raw["protocol"]
    meta = load_meta(run)
    assert meta.object_preset == "fast" and meta.hand_source is None and meta.run_id == run.name
    assert Protocol.from_dict(meta.protocol).hash == meta.protocol_hash == "7b6e6ece726d"
    assert dataclasses.replace(meta, object_preset="paper").run_id != run.name


# ---- D10: a mesh in millimetres runs with --scale ----------------------------------------------------
def test_d10_run_takes_scale_for_a_mesh_in_millimetres(capsys, tmp_path):
    mm = tmp_path / "cup_mm.stl"
    trimesh.creation.cylinder(radius=30.0, height=100.0, sections=24).export(mm)
    args = ["run", "--method", "random", "--hand", "allegro", "--objects", str(mm), "--grasps", "1",
            "--out", str(tmp_path / "out")]
    code, err = cli(capsys, *args)
    assert code == 2 and "--scale 0.001" in one_line_error(err, after_progress=True)
    main([*args, "--scale", "0.001"])
    capsys.readouterr()
    # the refused first attempt left its own (empty) run folder: take the scaled run by its meta,
    # not by where its id sorts (ids hash the protocol, which changes with the protocol's fields)
    scaled = [r for r in find_runs([tmp_path / "out"]) if load_meta(r).object_scale == 0.001]
    assert len(scaled) == 1 and len(read_chunks(scaled[0])) == 1
    code, err = cli(capsys, "run", "--method", "random", "--hand", "allegro", "--objects", "proc40/mug",
                    "--grasps", "1", "--out", str(tmp_path / "out"), "--scale", "0.001")
    assert code == 2 and "--scale applies to mesh files" in one_line_error(err)


# ---- D15: unwritable or full output is one line, exit 2, data intact --------------------------------
def test_d15_output_that_cannot_be_written_is_one_line(capsys, meshes):
    code, err = cli(capsys, "run", "--method", "random", "--hand", "allegro", "--objects", meshes[0],
                    "--grasps", "1", "--out", "/proc/nope")
    line = one_line_error(err, after_progress=True)
    assert code == 2 and "/proc/nope" in line


def test_d15_report_plots_into_an_unwritable_folder_is_one_line(capsys, tmp_path, meshes):
    run_benchmark(RunConfig(method="random", hands=("allegro",), objects=(meshes[0],), grasps=1, out=tmp_path))
    code, err = cli(capsys, "report", str(tmp_path), "--plots", "/proc/nope")
    assert code == 2 and "/proc/nope" in one_line_error(err, after_progress=True)  # after "report of 1 run: ..."


def test_d15_a_full_disk_mid_run_is_one_line_and_keeps_what_was_written(capsys, tmp_path, meshes, monkeypatch):
    import errno

    import ggn_bench.store as store

    args = ["run", "--method", "random", "--hand", "allegro", "--objects", ",".join(meshes), "--grasps", "1",
            "--out", str(tmp_path)]
    real = store.atomic_write
    calls = {"n": 0}

    def filling(path, data):
        calls["n"] += 1
        if calls["n"] == 3:  # meta.json, the first chunk, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(path, data)

    monkeypatch.setattr(store, "atomic_write", filling)
    code, err = cli(capsys, *args)
    line = one_line_error(err, after_progress=True)
    assert code == 2 and "No space left on device" in line and "rerun to resume" in line
    run = find_runs([tmp_path])[0]
    assert len(read_chunks(run)) == 1
    monkeypatch.setattr(store, "atomic_write", real)
    main(args)
    assert len(read_chunks(run)) == 2


# ---- D16: results respect the umask ----------------------------------------------------------------
def test_d16_results_and_reports_get_the_umask_mode(tmp_path, meshes):
    old = os.umask(0o022)
    try:
        s = run_benchmark(RunConfig(method="random", hands=("allegro",), objects=(meshes[0],), grasps=1, out=tmp_path))
        from ggn_bench.fileio import atomic_write

        atomic_write(tmp_path / "report.html", b"<html></html>")
    finally:
        os.umask(old)
    files = [s.run_dir / "meta.json", *s.run_dir.glob("chunks/*/*.parquet"), tmp_path / "report.html"]
    assert len(files) == 3
    assert {stat.S_IMODE(f.stat().st_mode) for f in files} == {0o644}


# ---- the smaller ones: damaged chunk, concurrent writer, stale temporaries ----------------------------
def test_a_damaged_chunk_is_set_aside_and_redone_on_resume(tmp_path, meshes):
    cfg = RunConfig(method="random", hands=("allegro",), objects=tuple(meshes), grasps=2, out=tmp_path)
    s = run_benchmark(cfg)
    chunk = sorted(s.run_dir.glob("chunks/*/*.parquet"))[0]
    chunk.write_bytes(b"not parquet")
    events: list[dict] = []
    again = run_benchmark(cfg, progress=events.append)
    assert again.pairs_written == 1
    warnings = [e["message"] for e in events if e["event"] == "warning"]
    assert len(warnings) == 1 and "damaged chunk" in warnings[0] and str(chunk) in warnings[0]
    assert (chunk.parent / f"{chunk.name}.damaged").read_bytes() == b"not parquet"  # kept for inspection
    assert len(read_chunks(s.run_dir)) == 4


def test_a_second_writer_of_the_same_run_is_told_another_run_is_writing(tmp_path, meshes):
    from ggn_bench.bench.run import make_meta
    from ggn_bench.store import open_run

    cfg = RunConfig(method="random", hands=("allegro",), objects=(meshes[0],), grasps=1, out=tmp_path)
    holder = open_run(tmp_path, make_meta(cfg, "1"), lock=True)
    try:
        with pytest.raises(GGNError, match=rf"another ggn-bench run \(pid {os.getpid()}\) is writing to this run"):
            run_benchmark(cfg)
    finally:
        holder.close()
    assert run_benchmark(cfg).pairs_written == 1  # released: the run goes ahead


def test_a_partial_file_left_by_a_kill_is_removed_on_resume(tmp_path, meshes):
    cfg = RunConfig(method="random", hands=("allegro",), objects=(meshes[0],), grasps=1, out=tmp_path)
    s = run_benchmark(cfg)
    stale = s.run_dir / "chunks" / "allegro" / ".x.parquet.abc123.tmp"
    stale.write_bytes(b"half a chunk")
    events: list[dict] = []
    run_benchmark(cfg, progress=events.append)
    assert not stale.exists()
    assert any(e["event"] == "warning" and "partial file" in e["message"] for e in events)


def test_two_files_with_the_same_bytes_are_two_objects_of_a_run(tmp_path):
    """The object cache is keyed by content: a copy of a mesh at another path shares the entry,
    but it is its own object in a run (its name is the path asked for), and the run resumes."""
    from ggn_bench.objects import load_object

    a, b = tmp_path / "a" / "cup.stl", tmp_path / "b" / "cup.stl"
    for p in (a, b):
        p.parent.mkdir()
        trimesh.creation.cylinder(radius=0.031, height=0.09, sections=20).export(p)
    assert a.read_bytes() == b.read_bytes()
    assert load_object(str(a)).name == str(a) and load_object(str(b)).name == str(b)
    cfg = RunConfig(method="random", hands=("allegro",), objects=(str(a), str(b)), grasps=1, out=tmp_path / "r")
    assert run_benchmark(cfg).pairs_written == 2
    again = run_benchmark(cfg)
    assert again.pairs_written == 0 and again.pairs_done_before == 2
    assert sorted(read_chunks(again.run_dir)["object"]) == [str(a), str(b)]
