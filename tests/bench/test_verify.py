"""``ggn-bench verify``: a run's stored trials re-simulate to the same outcomes; a stored
outcome that does not (a tampered or stale row) fails the command, and a pair whose hand
changed since is skipped with the reason."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import trimesh
from typer.testing import CliRunner

from ggn_bench.bench.run import RunConfig, run_benchmark
from ggn_bench.bench.verify import sample_trials, verify_run
from ggn_bench.cli import app
from ggn_bench.store import TRIAL_SCHEMA, read_chunks


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("verify")
    mesh = tmp / "cyl.stl"
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24).export(mesh)
    run_benchmark(RunConfig(method="heuristic", hands=("barrett", "allegro"), objects=(str(mesh),), grasps=3,
                            workers=1, out=tmp / "results"))
    return next((tmp / "results").iterdir())


def _rewrite(chunk: Path, change) -> None:
    df = pq.read_table(chunk, schema=TRIAL_SCHEMA).to_pandas()
    change(df)
    pq.write_table(pa.Table.from_pandas(df, schema=TRIAL_SCHEMA, preserve_index=False), chunk)


def test_sample_is_deterministic_and_skips_trials_that_did_not_run() -> None:
    rows = pd.DataFrame({"hand": ["a"] * 4 + ["b"] * 4, "object": ["o"] * 8, "grasp_index": [0, 1, 2, 3] * 2,
                         "failure": [None, "boom", None, None] * 2})
    a, b = sample_trials(rows, pairs=2, per_pair=2, seed=3), sample_trials(rows, pairs=2, per_pair=2, seed=3)
    assert a.equals(b) and len(a) == 4 and a["failure"].isna().all()
    assert len(sample_trials(rows, pairs=1, per_pair=10, seed=0)) == 3  # all that ran of one pair


def test_a_run_re_simulates_to_its_stored_outcomes(run_dir: Path) -> None:
    report = verify_run(run_dir, pairs=2, per_pair=3)
    assert len(report.checks) == 6 and report.passed, report.summary()
    assert all(c.identical for c in report.checks)
    assert "same outcome: 6/6; bit-identical: 6/6" in report.summary()


def test_a_stored_outcome_that_does_not_reproduce_fails(run_dir: Path, tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / run_dir.name
    shutil.copytree(run_dir, copy)
    chunk = next((copy / "chunks" / "allegro").glob("*.parquet"))

    def flip(df: pd.DataFrame) -> None:
        df.loc[1, "success"] = not df.loc[1, "success"]
    _rewrite(chunk, flip)
    res = CliRunner().invoke(app, ["verify", str(copy), "--pairs", "2", "--per-pair", "3"])
    assert res.exit_code == 1
    assert "DIFFERS allegro x " in res.output and "#1" in res.output and "FAILED" in res.output


def test_a_pair_whose_hand_changed_is_skipped_with_the_reason(run_dir: Path, tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / run_dir.name
    shutil.copytree(run_dir, copy)
    chunk = next((copy / "chunks" / "barrett").glob("*.parquet"))

    def stale(df: pd.DataFrame) -> None:
        df["hand_hash"] = "0000"
    _rewrite(chunk, stale)
    report = verify_run(copy, pairs=2, per_pair=3)
    assert {c.hand for c in report.checks} == {"allegro"} and report.passed
    assert any("barrett" in s and "hand hash differs" in s for s in report.skipped)
    assert read_chunks(run_dir)["hand_hash"].ne("0000").all()  # the original is untouched


# ---- where the run was made decides the check --------------------------------------------------------
def _as_if_from(run: Path, dst: Path, cpu: str) -> Path:
    """A copy of ``run`` whose meta.json says it was made on another CPU."""
    import json
    import shutil

    copy = dst / run.name
    shutil.copytree(run, copy)
    meta = json.loads((copy / "meta.json").read_text())
    meta["machine"] = {**meta["machine"], "cpu_model_name": cpu}
    (copy / "meta.json").write_text(json.dumps(meta))
    return copy


def test_a_run_made_here_is_checked_bitwise(run_dir: Path) -> None:
    report = verify_run(run_dir, pairs=2, per_pair=3)
    assert report.mode == "bitwise" and "made on this machine" in report.why_mode


def test_bitwise_check_fails_on_a_last_bit_change_with_the_same_outcome(run_dir: Path, tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / run_dir.name
    shutil.copytree(run_dir, copy)
    chunk = next((copy / "chunks" / "allegro").glob("*.parquet"))

    def nudge(df: pd.DataFrame) -> None:
        df.loc[0, "squeeze_displacement_m"] = df.loc[0, "squeeze_displacement_m"] * (1 + 1e-12) + 1e-15
    _rewrite(chunk, nudge)
    report = verify_run(copy, pairs=2, per_pair=3)
    assert not report.passed and not report.outcome_mismatches
    assert "NOT BIT-IDENTICAL allegro x " in report.summary() and "squeeze_displacement_m" in report.summary()


@pytest.fixture(scope="module")
def far_run(tmp_path_factory) -> Path:
    """Every trial fails by metres (the hand never touches the object), on any machine."""
    tmp = tmp_path_factory.mktemp("verify-far")
    mesh = tmp / "box.stl"
    trimesh.creation.box((0.06, 0.06, 0.06)).export(mesh)
    run_benchmark(RunConfig(method="tests.plugins:FarGenerator", hands=("allegro",), objects=(str(mesh),), grasps=8,
                            out=tmp / "r"))
    return next((tmp / "r").iterdir())


def test_a_run_from_another_machine_is_checked_statistically_and_passes(run_dir: Path, tmp_path: Path) -> None:
    other = _as_if_from(run_dir, tmp_path, "Some Other CPU @ 3.0GHz")
    res = CliRunner().invoke(app, ["verify", str(other), "--pairs", "2", "--per-pair", "3"])
    assert res.exit_code == 0, res.output
    assert "check: statistical (the run was made on Some Other CPU" in res.output
    assert "borderline: " in res.output and "outcome changes outside them: 0" in res.output and "PASSED" in res.output


def test_statistical_check_fails_when_clear_outcomes_change(far_run: Path, tmp_path: Path) -> None:
    other = _as_if_from(far_run, tmp_path, "Some Other CPU")
    rows = read_chunks(other)
    assert (~rows["success"]).all() and (rows["final_displacement_m"] > 0.1).all()  # clear failures
    chunk = next(other.glob("chunks/*/*.parquet"))

    def flip(df: pd.DataFrame) -> None:
        df.loc[:3, "success"] = True  # four clear failures stored as successes
    _rewrite(chunk, flip)
    report = verify_run(other, pairs=1, per_pair=8, mode="auto")
    assert report.mode == "statistical" and len(report.unexplained_flips) == 4, report.summary()
    assert not report.passed and "(NOT borderline)" in report.summary()


def test_statistical_check_accepts_a_changed_outcome_near_the_threshold(far_run: Path, tmp_path: Path) -> None:
    other = _as_if_from(far_run, tmp_path, "Some Other CPU")
    chunk = next(other.glob("chunks/*/*.parquet"))

    def near(df: pd.DataFrame) -> None:
        df.loc[0, "success"] = True
        df.loc[0, "final_displacement_m"] = 0.018  # stored 2 mm inside the threshold
    _rewrite(chunk, near)
    report = verify_run(other, pairs=1, per_pair=8, mode="statistical")
    assert len(report.outcome_mismatches) == 1 and not report.unexplained_flips
    assert report.passed, report.summary()
    assert "(borderline)" in report.summary()


def test_verify_mode_is_checked() -> None:
    from ggn_bench.bench.verify import choose_mode
    from ggn_bench.errors import GGNError

    assert choose_mode("statistical", {})[0] == "statistical"
    assert choose_mode("auto", {})[0] == "statistical"  # a run that recorded no machine facts
    with pytest.raises(GGNError, match="--mode 'exact'"):
        choose_mode("exact", {})
