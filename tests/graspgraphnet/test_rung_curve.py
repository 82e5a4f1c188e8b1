"""scripts/ggn_rung_curve.py: a rung's learning curve, built a point at a time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from ggn_bench.store import TRIAL_SCHEMA, RunMeta, open_run
from tests.scripts import load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "ggn_rung_curve.py"


@pytest.fixture(scope="module")
def curve_script():
    return load_script(SCRIPT)


def make_run(root: Path, hand: str, seed: int, successes: list[bool]) -> Path:
    """A benchmark run written through the store, one object, the given outcomes."""
    n = len(successes)
    meta = RunMeta(method="graspgraphnet", method_version="1", options={}, protocol={"threshold_m": 0.02},
                   protocol_hash="p0", seed=seed, grasps=n, resolved_options={})
    run = open_run(root, meta)
    rows = pd.DataFrame({
        "run_id": run.run_id, "method": "graspgraphnet", "hand": hand, "hand_hash": "h", "object": "cmap/a",
        "object_hash": "o", "protocol_hash": "p0", "seed": 12345 + seed, "grasp_index": np.arange(n),
        "palm_pose": [[0, 0, 0, 1, 0, 0, 0]] * n, "q": [[0.0] * 4] * n, "seconds_per_grasp": 0.01,
        "success": successes, "final_displacement_m": 0.0, "squeeze_displacement_m": 0.0, "penetration_mm": 1.0,
        "contact_links": 3, "sim_seconds": 0.1, "failure": None, "sim_backend": "sapien", "stopped_at_step": None,
    }, columns=TRIAL_SCHEMA.names)
    run.write_chunk(hand, "cmap/a", rows)
    return root


def checkpoint(path: Path, step: int) -> Path:
    torch.save({"format": "test", "step": step}, path)
    return path


def test_points_are_added_once_per_step_hand_and_seed(tmp_path, curve_script, capsys):
    a = make_run(tmp_path / "a", "allegro", 0, [True, False, True, True])
    b = make_run(tmp_path / "b", "barrett", 0, [False, False, True, False])
    csv = tmp_path / "curve" / "rung.csv"
    args = ["--csv", str(csv), "--runs", f"{a},{b}"]
    assert curve_script.main([*args, "--checkpoint", str(checkpoint(tmp_path / "m1.pt", 100))]) == 0
    assert curve_script.main([*args, "--checkpoint", str(checkpoint(tmp_path / "m1.pt", 100))]) == 0  # again
    a2 = make_run(tmp_path / "a2", "allegro", 0, [True] * 4)
    assert curve_script.main(["--csv", str(csv), "--runs", str(a2),
                              "--checkpoint", str(checkpoint(tmp_path / "m2.pt", 250))]) == 0
    curve = pd.read_csv(csv)
    got = {(r.step, r.hand, r.seed): (r.successes, r.trials) for r in curve.itertuples()}
    assert got == {(100, "allegro", 0): (3, 4), (100, "barrett", 0): (1, 4), (250, "allegro", 0): (4, 4)}
    assert csv.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    assert "100.0" in capsys.readouterr().out  # the table printed: allegro at step 250


def test_a_file_without_a_step_is_refused(tmp_path, curve_script):
    run = make_run(tmp_path / "a", "allegro", 0, [True])
    torch.save({"weights": 1}, tmp_path / "bad.pt")
    with pytest.raises(SystemExit, match="not a GraspGraphNet checkpoint with a training step"):
        curve_script.main(["--csv", str(tmp_path / "c.csv"), "--runs", str(run),
                           "--checkpoint", str(tmp_path / "bad.pt")])
    assert not (tmp_path / "c.csv").exists()


def test_a_pickle_that_would_run_code_is_not_run(tmp_path, curve_script):
    run = make_run(tmp_path / "a", "allegro", 0, [True])

    class Hostile:
        def __reduce__(self):
            return (Path.touch, (tmp_path / "pwned",))

    torch.save({"step": 1, "x": Hostile()}, tmp_path / "hostile.pt")
    with pytest.raises(SystemExit, match="not a readable GraspGraphNet checkpoint"):
        curve_script.main(["--csv", str(tmp_path / "c.csv"), "--runs", str(run),
                           "--checkpoint", str(tmp_path / "hostile.pt")])
    assert not (tmp_path / "pwned").exists()
