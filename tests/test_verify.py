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

from ggn_bench.cli import app
from ggn_bench.run import RunConfig, run_benchmark
from ggn_bench.store import TRIAL_SCHEMA, read_chunks
from ggn_bench.verify import sample_trials, verify_run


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
