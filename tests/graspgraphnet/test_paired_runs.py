"""scripts/measurements/paired_runs.py: two checkpoints judged on the same pairs."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.report.test_report import make_run
from tests.scripts import load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "measurements" / "paired_runs.py"


@pytest.fixture(scope="module")
def paired():
    return load_script(SCRIPT)


def test_the_difference_is_taken_on_the_pairs_both_sides_ran(paired, tmp_path: Path) -> None:
    a = make_run(tmp_path / "a", {("allegro", "cmap/x"): (2, 10), ("allegro", "cmap/y"): (4, 10),
                                  ("shadow", "cmap/x"): (1, 10)}, options={"checkpoint": "a.pt"})
    b = make_run(tmp_path / "b", {("allegro", "cmap/x"): (6, 10), ("allegro", "cmap/y"): (8, 10),
                                  ("shadow", "cmap/x"): (1, 10), ("shadow", "cmap/only-b"): (10, 10)},
                 options={"checkpoint": "b.pt"})
    table = paired.compare(paired.trials(str(a)), paired.trials(str(b)), n_boot=500).set_index("hand")
    assert table.loc["allegro", "difference"] == pytest.approx(40.0)
    assert table.loc["shadow", "difference"] == pytest.approx(0.0)  # cmap/only-b has no partner
    assert table.loc["shadow", "b_trials"] == 10
    assert table.loc["mean", "difference"] == pytest.approx(20.0)
    assert table.loc["allegro", "lo"] > 0  # both objects moved by +40: every resample agrees


def test_two_runs_with_nothing_in_common_are_refused(paired, tmp_path: Path) -> None:
    a = make_run(tmp_path / "a", {("allegro", "cmap/x"): (2, 10)})
    b = make_run(tmp_path / "b", {("barrett", "cmap/x"): (2, 10)})
    with pytest.raises(SystemExit, match="share no"):
        paired.compare(paired.trials(str(a)), paired.trials(str(b)))


def test_grasps_pairs_the_first_grasps_of_a_longer_run(paired, tmp_path: Path) -> None:
    a = make_run(tmp_path / "a", {("allegro", "cmap/x"): (3, 10)})  # grasps 0-2 hold
    b = make_run(tmp_path / "b", {("allegro", "cmap/x"): (1, 4)})
    table = paired.compare(paired.trials(str(a), grasps=4), paired.trials(str(b), grasps=4), n_boot=200)
    row = table.set_index("hand").loc["allegro"]
    assert (row["a_trials"], row["b_trials"]) == (4, 4)
    assert row["a"] == pytest.approx(75.0) and row["difference"] == pytest.approx(-50.0)
