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
