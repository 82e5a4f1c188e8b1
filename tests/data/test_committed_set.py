"""The training set committed in datasets/v3: every shard as its manifest says, and the committed
statistics are what the committed shards give (so a fresh clone reproduces them)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ggn_bench.data.summary import dataset_stats
from ggn_bench.data.verify import verify_dataset

ROOT = Path(__file__).resolve().parents[2]
SET = ROOT / "datasets" / "v3"
STATS = ROOT / "results" / "training-set" / "v3" / "stats.json"

pytestmark = pytest.mark.skipif(not (SET / "manifest.json").is_file(), reason=f"{SET} is not in this checkout")


def test_the_committed_set_verifies():
    report = verify_dataset(SET)
    assert report.ok, "\n".join(map(str, report.problems))
    assert report.shards > 0 and report.rows > 0


def _close(a, b) -> bool:
    """Equal, floats to 1e-9 (the pooled diversity may round differently on another BLAS)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, int | float) and isinstance(b, int | float) and a == pytest.approx(b, rel=1e-9)
    return a == b


def test_the_committed_stats_are_those_of_the_committed_set():
    want = json.loads(STATS.read_text())
    got = json.loads(json.dumps(dataset_stats(SET)))
    want.pop("root"), got.pop("root")
    assert _close(got, want), "results/training-set/v3/stats.json is stale: ggn-bench data stats datasets/v3 --json"


@pytest.mark.shared_data
def test_committed_grasps_replay_from_the_committed_bytes(shared_data, monkeypatch):
    """3 grasps of each of 10 committed pairs (every hand present) re-simulate to success. On the
    machine that made a pair its grasps replay to the bit (330/330 measured); on another machine
    about 4 % are lost to last-bit differences (docs/data.md), so 26 of 30 must hold."""
    import numpy as np

    from ggn_bench.data.format import GraspDataset
    from ggn_bench.generators.grasp import GraspBatch
    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object
    from ggn_bench.sim.sapien_eval import GraspEvaluator

    monkeypatch.setenv("GGN_GSO_DIR", str(shared_data / "objects" / "gso"))
    monkeypatch.setenv("GGN_CMAP_DIR", str(shared_data / "objects" / "cmap"))
    ds = GraspDataset(SET)
    files = sorted(ds.manifest()["files"].values(), key=lambda f: (f["hand"], f["object"]))
    chosen = []
    for hand in sorted({f["hand"] for f in files}):
        chosen += [f for f in files if f["hand"] == hand and f["rows"] >= 3][:4]
    chosen = chosen[:10]
    held = 0
    for f in chosen:
        rows = ds.load(f["hand"], f["object"]).iloc[:3]
        hand, obj = load_hand(f["hand"]), load_object(f["object"])
        batch = GraspBatch(hand.name, np.stack(rows["palm_pose"].map(np.asarray)), np.stack(rows["q"].map(np.asarray)))
        held += sum(r.success for r in GraspEvaluator(hand, obj).run(np.asarray(batch.q), batch.root_poses(hand)))
    assert len(chosen) == 10 and held >= 26, f"{held} of {3 * len(chosen)} committed grasps held"
