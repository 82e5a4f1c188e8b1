"""Grasp metrics in the trial rows: stored by new runs, added to old ones by ``ggn-bench metrics``
(beside the chunks, atomically, resumably), read back by every reader of the store."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import trimesh

from ggn_bench.bench.run import RunConfig, run_benchmark
from ggn_bench.errors import GGNError
from ggn_bench.hands import load_hand
from ggn_bench.metrics.columns import GraspMetrics
from ggn_bench.objects import load_object
from ggn_bench.store import (
    METRIC_COLUMNS,
    TRIAL_SCHEMA,
    RunMeta,
    find_runs,
    open_run,
    read_chunks,
    sidecar_path,
)
from tests.clirun import cli

RADIUS = 0.03


@pytest.fixture(scope="module")
def sphere(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("meshes") / "sphere.stl"
    trimesh.creation.icosphere(subdivisions=3, radius=RADIUS).export(path)
    return str(path)


def old_run(root: Path, sphere: str, *, hand_hash: str | None = None, hand_source: str | None = None) -> Path:
    """A run as made before the metrics: the open Allegro hand's palm 1 mm from the sphere, the
    same hand 5 cm farther, and a grasp the generator failed to make."""
    hand, obj = load_hand("allegro"), load_object(sphere)
    meta = RunMeta(method="heuristic", method_version="1", options={}, protocol={"friction": 3.0},
                   protocol_hash="p0", seed=0, grasps=3, hand_source=hand_source)
    run = open_run(root, meta)
    poses = [[0, 0, -(RADIUS + 0.001), 1, 0, 0, 0], [0, 0, -(RADIUS + 0.051), 1, 0, 0, 0], [math.nan] * 7]
    rows = [{"run_id": run.run_id, "method": "heuristic", "hand": "allegro",
             "hand_hash": hand_hash or hand.spec.content_hash(),
             "object": obj.name, "object_hash": obj.asset_hash, "protocol_hash": "p0", "seed": 0, "grasp_index": i,
             "palm_pose": pose, "q": hand.open_q.tolist() if i < 2 else [math.nan] * hand.dof,
             "seconds_per_grasp": 0.01, "success": i == 0, "final_displacement_m": 0.0, "squeeze_displacement_m": 0.0,
             "penetration_mm": 0.0, "contact_links": 1, "sim_seconds": 0.1,
             "failure": "generator raised RuntimeError: boom" if i == 2 else None}
            for i, pose in enumerate(poses)]
    run.write_chunk("allegro", obj.name, pd.DataFrame(rows, columns=TRIAL_SCHEMA.names))
    return run.path


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_metrics_command_adds_metrics_beside_the_chunk_and_resumes(tmp_path, sphere, capsys):
    run = old_run(tmp_path, sphere)
    (chunk,) = run.glob("chunks/*/*.parquet")
    before = digest(chunk)
    assert read_chunks(run)["metrics_version"].isna().all()
    code, _, err = cli(capsys, "metrics", str(tmp_path))
    assert code == 0 and "1 chunks (2 grasps) computed" in err
    df = read_chunks(run).sort_values("grasp_index")
    assert digest(chunk) == before and sidecar_path(chunk).is_file()
    assert df["metrics_version"].tolist()[:2] == [1, 1] and math.isnan(df["metrics_version"].iloc[2])
    assert df["contact_count"].tolist()[:2] == [1, 0] and df["q1"].tolist()[:2] == [0.0, 0.0]
    assert df["dfc"].iloc[0] == pytest.approx(1.0, abs=1e-3) and math.isnan(df["dfc"].iloc[1])
    side = digest(sidecar_path(chunk))
    code, _, err = cli(capsys, "metrics", str(run))
    assert code == 0 and "0 chunks (0 grasps) computed, 1 had them" in err
    assert digest(sidecar_path(chunk)) == side


def test_a_damaged_sidecar_is_an_error_naming_it_and_is_computed_again(tmp_path, sphere, capsys):
    run = old_run(tmp_path, sphere)
    assert cli(capsys, "metrics", str(run))[0] == 0
    (chunk,) = run.glob("chunks/*/*.parquet")
    sidecar_path(chunk).write_bytes(b"not parquet")
    with pytest.raises(GGNError, match=f"{sidecar_path(chunk)}: unreadable metrics sidecar"):
        read_chunks(run)
    code, _, err = cli(capsys, "metrics", str(run))
    assert code == 0 and f"warning: {sidecar_path(chunk)}: damaged metrics sidecar, computed again" in err
    assert read_chunks(run)["contact_count"].iloc[:2].notna().all()


def test_a_sidecar_of_other_grasps_is_refused(tmp_path, sphere, capsys):
    run = old_run(tmp_path, sphere)
    assert cli(capsys, "metrics", str(run))[0] == 0
    (chunk,) = run.glob("chunks/*/*.parquet")
    side = pd.read_parquet(sidecar_path(chunk))
    side.iloc[:2].to_parquet(sidecar_path(chunk))
    with pytest.raises(GGNError, match="grasp indices do not match"):
        read_chunks(run)


def test_a_hand_changed_since_the_run_is_refused_naming_the_chunk(tmp_path, sphere, capsys):
    run = old_run(tmp_path, sphere, hand_hash="0123456789abcdef")
    code, _, err = cli(capsys, "metrics", str(run))
    assert code == 2 and "allegro" in err and ".parquet: the run's hand 'allegro' had hash 0123456789abcdef" in err
    assert not list(run.glob("metrics/*/*.parquet"))


def test_a_missing_hand_source_is_one_line_naming_meta_json(tmp_path, sphere, capsys):
    run = old_run(tmp_path, sphere, hand_source=str(tmp_path / "gone"))
    code, _, err = cli(capsys, "metrics", str(run))
    assert code == 2 and "meta.json: the run's --hand-source" in err and "not a folder here" in err
    code, _, err = cli(capsys, "metrics", str(tmp_path / "nothing"))
    assert code == 2 and "no such results folder" in err


def test_new_runs_store_the_metrics_and_the_command_gives_the_same_values(tmp_path, sphere, capsys):
    base = dict(method="heuristic", hands=("allegro",), objects=(sphere,), grasps=2)
    with_m = read_chunks(run_benchmark(RunConfig(**base, out=tmp_path / "a")).run_dir)
    code, _, err = cli(capsys, "run", "--method", "heuristic", "--hand", "allegro", "--objects", sphere,
                       "--grasps", "2", "--out", str(tmp_path / "b"), "--no-grasp-metrics")
    assert code == 0, err
    without = find_runs([tmp_path / "b"])[0]
    assert with_m["metrics_version"].eq(1).all() and read_chunks(without)["metrics_version"].isna().all()
    assert read_chunks(without)["success"].tolist() == with_m["success"].tolist(), "the same trials, metrics aside"
    assert cli(capsys, "metrics", str(without))[0] == 0
    later = read_chunks(find_runs([tmp_path / "b"])[0])
    for col in METRIC_COLUMNS:
        assert np.allclose(later[col].astype(float), with_m[col].astype(float), rtol=1e-6, atol=1e-9,
                           equal_nan=True), col


def test_the_metric_columns_are_the_records_fields():
    import dataclasses

    assert tuple(f.name for f in dataclasses.fields(GraspMetrics)) == METRIC_COLUMNS
    assert set(METRIC_COLUMNS) <= set(TRIAL_SCHEMA.names)
