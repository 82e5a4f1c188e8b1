"""scripts/precision_map.py: its committed trial table, success counted among the grasps whose
exact replay holds, and the sizes of an error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.scripts import load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "precision_map.py"


@pytest.fixture(scope="module")
def pm():
    return load_script(SCRIPT)


def trial_rows(successes: list[bool], objects: list[str] | None = None, with_grasps: bool = False) -> pd.DataFrame:
    n = len(successes)
    rows = pd.DataFrame({"object": objects or ["cmap/a"] * n, "grasp_index": np.arange(n), "success": successes,
                         "final_displacement_m": 0.001, "penetration_mm": 1.5, "stopped_at_step": None,
                         "failure": None})
    if with_grasps:
        rows["palm_pose"] = [[0.0, 0, 0, 1, 0, 0, 0]] * n
        rows["q"] = [[0.1, 0.2]] * n
    return rows


def test_trials_round_trip_replace_and_refuse_a_partial_condition(pm, tmp_path):
    path = tmp_path / "trials.parquet"
    t = pm.Trials(path)
    t.put("leap", "exact", trial_rows([True, False, True]), with_grasps=False)
    t.put("leap", "ggn", trial_rows([False, True], with_grasps=True), with_grasps=True)

    again = pm.Trials(path)  # what a fresh clone reads back
    exact = again.get("leap", "exact", expected=3)
    assert exact["success"].tolist() == [True, False, True]
    assert "palm_pose" not in exact.columns and "failure" not in exact.columns  # only what is kept
    assert again.get("leap", "ggn", expected=2)["q"].map(list).tolist() == [[0.1, 0.2]] * 2
    # a condition with fewer trials than asked for is run again, not taken as done
    assert again.get("leap", "exact", expected=4) is None
    assert again.get("shadow", "exact", expected=3) is None

    again.put("leap", "exact", trial_rows([False, False, False]), with_grasps=False)
    final = pm.Trials(path)
    assert final.get("leap", "exact", expected=3)["success"].tolist() == [False] * 3
    assert len(final.table) == 5 and not path.with_suffix(".tmp").exists()


def test_held_among_counts_only_grasps_whose_exact_replay_holds(pm):
    base = trial_rows([True, True, False, True], objects=["cmap/a", "cmap/a", "cmap/b", "cmap/b"])
    perturbed = trial_rows([True, False, True, False], objects=["cmap/a", "cmap/a", "cmap/b", "cmap/b"])
    got = pm.held_among(perturbed, base)
    # grasp 2 fails exactly, so its perturbed success is not credited: 1 of the 3 that hold
    assert (got["held"], got["of"]) == (1, 3)
    assert got["rate"] == pytest.approx(1 / 3)
    assert got["low"] < 1 / 3 < got["high"]
    # the same grasp index on another object is another grasp
    other = trial_rows([True] * 4, objects=["cmap/b"] * 4)
    assert pm.held_among(other, base)["of"] == 1


def test_error_sizes(pm):
    a = math.radians(30)
    rz = [[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]]
    err = pd.DataFrame({"dt": [[0.003, 0.004, 0.0], [0.0, 0.0, 0.0]],
                        "dR": [np.ravel(rz).tolist(), np.eye(3).ravel().tolist()],
                        "dq": [[0.1, -0.1, 0.1, -0.1], [0.0, 0.0, 0.3, 0.0]],
                        "surface_mm": [7.0, 2.0]})
    got = pm.error_sizes(err)
    np.testing.assert_allclose(got["translation_mm"], [5.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(got["rotation_deg"], [30.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(got["joint_rms_rad"], [0.1, 0.15], atol=1e-12)
    np.testing.assert_allclose(got["joint_max_rad"], [0.1, 0.3], atol=1e-12)
    assert got["surface_mm"].tolist() == [7.0, 2.0]


def test_a_condition_reads_only_the_run_made_with_its_options(pm, tmp_path):
    """A condition's folder may keep a run of an earlier call under other options (the model
    since retrained); the map reads the run of its own options and never the other one."""
    from ggn_bench.store import RunMeta, open_run

    def make(options: dict) -> Path:
        meta = RunMeta(method="graspgraphnet", method_version="1", options=options, protocol={}, protocol_hash="p0",
                       seed=0, grasps=10)
        return open_run(tmp_path / "ggn-v3", meta).path

    old = make({"checkpoint": "runs/rung-b/model.pt"})
    new = make({"checkpoint": "runs/rung-c/model.pt", "allow_unseen_hands": True})
    folder = tmp_path / "ggn-v3"
    assert old != new and len(list(folder.iterdir())) == 2
    # --opt parses `true` into True: the text of the options is what is compared
    want = {"checkpoint": "runs/rung-c/model.pt", "allow_unseen_hands": "true"}
    assert pm.condition_run(folder, "graspgraphnet", 0, 10, want) == new
    assert pm.condition_run(folder, "graspgraphnet", 0, 10, {"checkpoint": "runs/rung-b/model.pt"}) == old
    assert pm.condition_run(folder, "graspgraphnet", 0, 10, {"checkpoint": "runs/other.pt"}) is None
    assert pm.condition_run(folder, "graspgraphnet", 1, 10, want) is None  # another seed
    assert pm.condition_run(folder, "replay", 0, 10, want) is None
    assert pm.condition_run(tmp_path / "absent", "graspgraphnet", 0, 10, want) is None
