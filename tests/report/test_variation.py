"""The "Topology and shape variation" tables: each variant family against its base hand, paired."""

from __future__ import annotations

from pathlib import Path

from tests.report.test_report import FIVE, make_run, per_object, tables_of

FAMILY = "Topology and shape variation: success difference to the base hand, per family"
EACH = "Topology and shape variation: every variant against its base hand"


def test_variants_are_paired_with_their_base_hand_on_shared_objects(tmp_path: Path) -> None:
    counts = {**per_object("allegro", [8, 8, 8, 8, 8]), **per_object("shadow", [4, 4, 4, 4, 4]),
              **per_object("allegro_s1.2", [5, 5, 5, 5, 5]), **per_object("shadow_s0.8", [4, 4, 4, 4, 4]),
              **per_object("allegro_lock_f3", [8, 8], objects=FIVE[:2]),
              **per_object("allegro_wo_f2", [1, 1, 1, 1, 1])}
    tabs = tables_of(make_run(tmp_path, counts))
    fam = tabs[FAMILY]
    assert fam.columns == ["Method", "scaled (2)", "finger locked (1)"]
    # scaled: allegro -30 points, shadow 0: the mean of the members' differences
    assert fam.rows[0][1].startswith("-15.00 [")
    assert fam.rows[0][2].startswith("+0.00 ["), "locked: only the two objects it ran, against the base there"
    each = {row[1]: row for row in tabs[EACH].rows}
    assert list(each) == ["allegro_s1.2", "allegro_lock_f3", "shadow_s0.8"], "paper order, each base's families"
    assert each["allegro_s1.2"][2:7] == ["scaled", "allegro", "50.00 (25/50)", "80.00 (40/50)",
                                         "-30.00 [-30.0, -30.0]"]
    assert each["allegro_lock_f3"][4:6] == ["80.00 (16/20)", "80.00 (16/20)"]
    assert "allegro_wo_f2" not in each, "finger removal keeps its own tables"
    assert tabs["Finger removal"].columns == ["Method", "allegro_wo_f2", "Avg"]
    assert "allegro_s1.2" not in tabs["Finger removal"].columns


def test_the_interval_is_paired_over_objects(tmp_path: Path) -> None:
    """Objects differ a lot, the variant follows its base on each: a narrow paired interval."""
    counts = {**per_object("allegro", [10, 9, 2, 1, 6]), **per_object("allegro_s0.8", [9, 8, 1, 0, 5])}
    row = tables_of(make_run(tmp_path, counts))[EACH].rows[0]
    est, interval = row[6].split(" ", 1)
    lo, hi = (float(x) for x in interval.strip("[]").split(", "))
    assert float(est) == -10.0 and -14.0 <= lo <= hi <= -6.0, row


def test_no_shape_variants_no_section(tmp_path: Path) -> None:
    tabs = tables_of(make_run(tmp_path, {**per_object("allegro", [8] * 5), **per_object("allegro_wo_f1", [2] * 5)}))
    assert FAMILY not in tabs and EACH not in tabs
