"""The report's grasp-metric tables and ROC plot, from runs with known metric values."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ggn_bench.report.formats import format_tables
from ggn_bench.report.plots import write_plots
from ggn_bench.report.tables import build_tables
from ggn_bench.store import TRIAL_SCHEMA, RunMeta, load_results, open_run

OBJECTS = [f"proc40/obj{i}" for i in range(4)]


def make_run(root: Path, *, metrics: bool = True, method: str = "ggn") -> Path:
    """Allegro on four objects, 10 grasps each; objects 0-2 succeed on their first k = 6, 3, 1
    grasps, object 3 never. Q1 is 1 on successes and 0 on failures (a perfect predictor), self-
    penetration its opposite; contacts 3, contact distance 1 mm; object 0's grasps have no DFC."""
    meta = RunMeta(method=method, method_version="1", options={}, protocol={"friction": 3.0}, protocol_hash="p0",
                   seed=0, grasps=10)
    run = open_run(root, meta)
    rng = np.random.default_rng(0)
    for o, k in zip(OBJECTS, (6, 3, 1, 0), strict=True):
        rows = []
        for i in range(10):
            ok = i < k
            m = {"q1": 1.0 if ok else 0.0, "dfc": float("nan") if o.endswith("0") else 2.0, "qp_residual": 0.5,
                 "contact_count": 3, "contact_distance_mm": 1.0, "self_penetration_mm": 0.0 if ok else 2.0,
                 "metrics_version": 1} if metrics else {}
            rows.append({"run_id": run.run_id, "method": method, "hand": "allegro", "hand_hash": "h", "object": o,
                         "object_hash": "o", "protocol_hash": "p0", "seed": 0, "grasp_index": i,
                         "palm_pose": [0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0], "q": list(rng.normal(0, 0.3, 16)),
                         "seconds_per_grasp": 0.01, "success": ok, "final_displacement_m": 0.0,
                         "squeeze_displacement_m": 0.0, "penetration_mm": 1.0, "contact_links": 3, "sim_seconds": 0.1,
                         "failure": None, **m})
        run.write_chunk("allegro", o, pd.DataFrame(rows, columns=TRIAL_SCHEMA.names))
    return run.path


def tables(*paths: Path) -> dict:
    df, metas = load_results(list(paths))
    return {t.title: t for t in build_tables(df, metas, n_boot=200)}


def cells(table, row: int = 0) -> dict[str, str]:
    return dict(zip(table.columns, table.rows[row], strict=True))


def test_metric_summaries_success_per_object_and_pca_diversity(tmp_path):
    t = tables(make_run(tmp_path))
    fc = cells(t["Grasp metrics: force closure"])
    assert fc["Grasps"] == "40" and fc["Force-closure (%)"] == "25.0"
    assert fc["Q1 mean"] == "0.250" and fc["Q1 median"] == "0.000"
    assert fc["DFC mean"] == "2.000" and fc["QP residual median"] == "0.500"  # object 0's missing DFC left out
    ct = cells(t["Grasp metrics: contacts and penetration"])
    assert ct["Contacts mean"] == "3.00" and ct["Contact distance (mm) median"] == "1.00"
    assert ct["Self-penetration (mm) mean"] == "1.50" and ct["Penetration (mm) mean"] == "1.00"
    per_object = cells(t["Success per object: objects with a successful grasp"])
    assert per_object["allegro"] == "75.00 (3/4)" and per_object["Avg"] == "75.00"
    pca = cells(t["Grasp diversity, DexGraspBench-style (PCA of the joints)"])
    assert pca["Grasps"] == "40" and 0 < float(pca["PC1"]) < float(pca["PC1-5"]) <= 100


def test_auc_table_shows_a_perfect_and_a_useless_predictor(tmp_path):
    auc = cells(tables(make_run(tmp_path))["How well each grasp metric predicts success (ROC AUC)"])
    assert auc["Trials"] == "40" and auc["Successes"] == "10"
    assert auc["Q1"].startswith("1.000 [1.00, 1.00]")
    assert auc["Self-penetration"].startswith("1.000")  # lower is better
    assert auc["Contacts"].startswith("0.500") and auc["QP residual"].startswith("0.500")


def test_runs_without_metrics_show_no_metric_tables_and_no_roc_plot(tmp_path):
    t = tables(make_run(tmp_path, metrics=False))
    assert not [title for title in t if title.startswith("Grasp metrics") or "ROC" in title]
    assert "Success per object: objects with a successful grasp" in t
    df, metas = load_results([tmp_path])
    assert [p.name for p in write_plots(df, metas, tmp_path / "plots")] == ["success.png", "per_object.png"]


def test_every_format_carries_the_metric_tables_and_the_roc_plot_is_drawn(tmp_path):
    make_run(tmp_path / "a", method="ggn")
    make_run(tmp_path / "b", method="other")
    df, metas = load_results([tmp_path])
    built = build_tables(df, metas, n_boot=100)
    titles = [t.title for t in built]
    assert "How well each grasp metric predicts success (ROC AUC)" in titles
    assert "### Grasp metrics: force closure" in format_tables(built, "md")
    assert "# How well each grasp metric predicts success (ROC AUC)" in format_tables(built, "csv")
    assert "Grasp metrics: contacts and penetration" in [d["title"] for d in json.loads(format_tables(built, "json"))]
    written = write_plots(df, metas, tmp_path / "plots")
    assert written[-1].name == "roc.png" and written[-1].stat().st_size > 10_000
    again = write_plots(df, metas, tmp_path / "again")[-1]
    assert again.read_bytes() == written[-1].read_bytes()


@pytest.mark.parametrize("fmt", ["md", "csv", "json"])
def test_a_partly_backfilled_report_says_how_many_trials_lack_metrics(tmp_path, fmt):
    make_run(tmp_path / "a", method="ggn")
    make_run(tmp_path / "b", method="old", metrics=False)
    df, metas = load_results([tmp_path])
    assert "40 trials that ran have no metrics" in format_tables(build_tables(df, metas, n_boot=50), fmt)
