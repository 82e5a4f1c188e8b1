"""scripts/robust_subset.py at the size of a whole training set: pairs of different
grasp counts, a table written after every batch that a later call resumes from, one margin per
table, and the kept grasps rebuilt from the committed table alone. The replay itself is an
ordinary ``ggn-bench run`` (tested with the replay method); here each draw's outcome is a fixed
function of the grasp, so what the script keeps can be checked exactly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ggn_bench.data.format import GRASP_SCHEMA, GraspDataset
from tests.scripts import load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "robust_subset.py"
COUNTS = {"proc40/cube_small": 4, "proc40/cube_medium": 6, "proc40/cube_large": 4, "proc40/cylinder_small": 0}


@pytest.fixture(scope="module")
def rs():
    return load_script(SCRIPT)


@pytest.fixture
def grasp_set(tmp_path) -> Path:
    ds = GraspDataset(tmp_path / "set")
    for obj, n in COUNTS.items():
        rows = pd.DataFrame({
            "hand": ["shadow"] * n, "hand_hash": ["h"] * n, "object": [obj] * n, "object_hash": ["o"] * n,
            "source": ["synth"] * n, "palm_pose": [[0.0, 0, 0.1, 1, 0, 0, 0]] * n, "q": [[float(i)] for i in range(n)],
            "energy": np.zeros(n), "energy_terms": ["{}"] * n, "sim_success": [True] * n,
            "final_displacement_m": np.zeros(n), "penetration_mm": np.zeros(n), "contact_links": [3] * n,
        }, columns=GRASP_SCHEMA.names)
        ds.write("shadow", obj, rows)
    return ds.root


def holds(obj: str, index: int, draw: int) -> bool:
    """The fake replay: grasp 0 of every pair always fails, grasp 1 fails in draw 2 only."""
    return index != 0 and not (index == 1 and draw == 2)


def fake_replays(calls: list, fail_at: int | None = None):
    def replay_draw(args, batch, n, draw):
        calls.append((tuple(batch), n, draw))
        if fail_at is not None and len(calls) > fail_at:
            raise KeyboardInterrupt  # the run killed mid-way
        index = pd.MultiIndex.from_tuples([(o, i) for o in batch for i in range(n)], names=["object", "grasp_index"])
        return pd.Series([holds(o, i, draw) for o, i in index], index=index, name=f"draw{draw}")
    return replay_draw


def argv(grasp_set: Path, tmp_path: Path, *extra: str) -> list[str]:
    return ["--set", str(grasp_set), "--hand", "shadow", "--objects", "proc40:4", "--draws", "2", "--batch", "1",
            "--runs", str(tmp_path / "runs"), *extra]


def test_batches_group_pairs_by_their_grasp_count(rs):
    sizes = {"a": 4, "b": 6, "c": 4, "d": 4}
    assert rs.batches(["a", "b", "c", "d"], sizes, 2) == [(6, ["b"]), (4, ["a", "c"]), (4, ["d"])]


def test_an_interrupted_measurement_resumes_from_its_table_and_keeps_what_held(rs, grasp_set, tmp_path, monkeypatch):
    out = tmp_path / "margin"
    calls: list = []
    monkeypatch.setattr(rs, "replay_draw", fake_replays(calls, fail_at=2))  # dies in the second batch
    with pytest.raises(KeyboardInterrupt):
        rs.main(argv(grasp_set, tmp_path, "--out", str(out)))
    first = pd.read_parquet(out / "robust.parquet")
    assert set(first["object"]) == {"proc40/cube_medium"}  # the 6-grasp pair first, written whole
    assert len(first) == 6 and not (out / "robust.parquet.tmp").exists()

    calls.clear()
    monkeypatch.setattr(rs, "replay_draw", fake_replays(calls))
    rs.main(argv(grasp_set, tmp_path, "--out", str(out)))
    # the pair in the table is not replayed again; the empty pair is not replayed at all
    assert sorted({c[0] for c in calls}) == [("proc40/cube_large",), ("proc40/cube_small",)]
    assert {c[1] for c in calls} == {4}
    doc = json.loads((out / "robust.json").read_text())
    assert {k: doc[k] for k in ("hand", "translate_mm", "draws")} == {"hand": "shadow", "translate_mm": 2.0, "draws": 2}
    # grasps 0 and 1 fail a draw: a pair keeps all but those two
    assert {o: c["robust"] for o, c in doc["pairs"].items()} == {"proc40/cube_small": 2, "proc40/cube_medium": 4,
                                                                 "proc40/cube_large": 2}
    kept = pd.read_parquet(tmp_path / "runs" / "grasps" / "shadow" / "proc40~cube_medium.parquet")
    assert kept["q"].map(list).tolist() == [[2.0], [3.0], [4.0], [5.0]]

    # the kept grasps again from the committed table alone, on another machine: the same grasps
    rs.main(argv(grasp_set, tmp_path / "elsewhere", "--from-table", str(out)))
    again = pd.read_parquet(tmp_path / "elsewhere" / "runs" / "grasps" / "shadow" / "proc40~cube_medium.parquet")
    assert again["q"].map(list).tolist() == kept["q"].map(list).tolist()


def test_a_table_holds_one_margin(rs, grasp_set, tmp_path, monkeypatch):
    out = tmp_path / "margin"
    monkeypatch.setattr(rs, "replay_draw", fake_replays([]))
    rs.main(argv(grasp_set, tmp_path, "--out", str(out)))
    before = (out / "robust.parquet").read_bytes()
    with pytest.raises(SystemExit, match="measured with .*translate_mm.*2.0.*give another --out"):
        rs.main(argv(grasp_set, tmp_path, "--out", str(out), "--translate-mm", "10"))
    assert (out / "robust.parquet").read_bytes() == before  # nothing written over
