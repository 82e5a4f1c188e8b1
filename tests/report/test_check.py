"""``check``: regression of success rates against a reference run, per hand and per object."""

from __future__ import annotations

from pathlib import Path

import pytest
import typer

from ggn_bench.errors import GGNError
from ggn_bench.report.check import check_against_reference
from ggn_bench.report.cli import check_command
from tests.report.test_report import FIVE, make_run, per_object

MUG, CUBE = "proc40/mug_small", "proc40/cube"


def reference(root: Path) -> Path:
    """allegro 40/50 on each of two objects, shadow 30/50 on five objects of 10 trials."""
    counts = {("allegro", MUG): (40, 50), ("allegro", CUBE): (40, 50), **per_object("shadow", [6] * 5)}
    return make_run(root / "ref", counts)


def test_identical_run_passes(tmp_path: Path) -> None:
    ref = reference(tmp_path)
    cur = reference(tmp_path / "cur")
    res = check_against_reference([cur], [ref])
    assert res.passed and not res.drops and not res.missing and not res.extra
    assert len(res.comparisons) == 2 + 2 + 5  # 2 hands, 7 objects
    text = res.summary()
    assert text.startswith("check: PASSED  (alpha = 0.01;")
    assert "ggn / allegro: 80.00 (80/100) -> 80.00 (80/100)" in text


def test_large_drop_fails_and_names_hand_and_objects(tmp_path: Path) -> None:
    ref = reference(tmp_path)
    counts = {("allegro", MUG): (20, 50), ("allegro", CUBE): (20, 50), **per_object("shadow", [6] * 5)}
    cur = make_run(tmp_path / "cur", counts)
    res = check_against_reference([cur], [ref])
    assert not res.passed
    assert {(c.hand, c.object) for c in res.drops} == {("allegro", None), ("allegro", MUG), ("allegro", CUBE)}
    hand = next(c for c in res.drops if c.object is None)
    assert hand.reference == (80, 100) and hand.current == (40, 100) and hand.p_drop < 1e-6
    text = res.summary()
    assert "FAILED" in text and "alpha = 0.01" in text
    assert "ggn / allegro: 80.00 (80/100) -> 40.00 (40/100)" in text and "DROP" in text
    assert f"ggn / allegro / {MUG}: 80.00 (40/50) -> 40.00 (20/50)" in text and "Holm" in text
    assert "shadow / proc40" not in text  # unchanged objects are not listed
    with pytest.raises(typer.Exit) as exc:
        check_command([cur], against=ref)
    assert exc.value.exit_code == 1


def test_the_console_command_exits_non_zero_on_a_regression(tmp_path: Path) -> None:
    """What CI runs: ``ggn-bench check`` through the console entry point, not the typer app."""
    import subprocess
    import sys

    ref = reference(tmp_path)
    same = reference(tmp_path / "same")
    worse = make_run(tmp_path / "worse", {("allegro", MUG): (20, 50), ("allegro", CUBE): (20, 50),
                                          **per_object("shadow", [6] * 5)})
    cmd = [sys.executable, "-c", "from ggn_bench.cli import main; main()", "check"]
    failed = subprocess.run([*cmd, str(worse), "--against", str(ref)], capture_output=True, text=True)
    assert failed.returncode == 1 and "FAILED" in failed.stdout + failed.stderr
    passed = subprocess.run([*cmd, str(same), "--against", str(ref)], capture_output=True, text=True)
    assert passed.returncode == 0, passed.stderr


def test_small_drop_within_chance_passes(tmp_path: Path) -> None:
    ref = make_run(tmp_path / "ref", per_object("allegro", [8] * 5))  # 40/50
    cur = make_run(tmp_path / "cur", per_object("allegro", [8, 8, 8, 7, 7]))  # 38/50
    res = check_against_reference([cur], [ref])
    assert res.passed
    hand = next(c for c in res.comparisons if c.object is None)
    assert hand.current == (38, 50) and hand.p_drop > 0.1 and hand.test == "z"
    check_command([cur], against=ref)  # no exit


def test_object_drops_are_holm_corrected(tmp_path: Path) -> None:
    ref = make_run(tmp_path / "ref", per_object("allegro", [9] * 5))
    cur = make_run(tmp_path / "cur", per_object("allegro", [9, 9, 9, 9, 4]))  # Fisher p ~ 0.03 for obj4
    res = check_against_reference([cur], [ref], alpha=0.05)
    obj = next(c for c in res.comparisons if c.object == FIVE[4])
    assert obj.p_drop < 0.05 and obj.p_drop_adjusted == pytest.approx(min(1.0, 5 * obj.p_drop))
    assert obj.test == "fisher" and not obj.dropped


def test_missing_pairs_fail_and_extra_pairs_are_notes(tmp_path: Path) -> None:
    ref = reference(tmp_path)
    counts = {("allegro", MUG): (40, 50), ("allegro", "proc40/new"): (1, 2), ("leap", MUG): (3, 5)}
    cur = make_run(tmp_path / "cur", counts)
    res = check_against_reference([cur], [ref])
    assert not res.passed and not res.drops
    assert res.missing == ["ggn / shadow: reference 60.00 (30/50)",
                           f"ggn / allegro / {CUBE}: reference 80.00 (40/50)"]
    assert res.extra == ["ggn / leap: current 60.00 (3/5)", "ggn / allegro / proc40/new: current 50.00 (1/2)"]
    text = res.summary()
    assert "Missing in current (fails the check):" in text and "Only in current (not compared):" in text
    # the hand rate is over the objects both sides have
    hand = next(c for c in res.comparisons if c.object is None)
    assert hand.reference == (40, 50) == hand.current


def test_extra_only_passes(tmp_path: Path) -> None:
    ref = make_run(tmp_path / "ref", {("allegro", MUG): (8, 10)})
    cur = make_run(tmp_path / "cur", {("allegro", MUG): (8, 10), ("shadow", MUG): (1, 10)})
    make_run(tmp_path / "cur", {("allegro", MUG): (1, 10)}, method="dro")
    res = check_against_reference([tmp_path / "cur"], [ref])
    assert res.passed
    assert res.extra == ["dro: the whole method (no reference run)", "ggn / shadow: current 10.00 (1/10)"]
    assert cur.parent == tmp_path / "cur"


def test_runs_match_by_method_and_options(tmp_path: Path) -> None:
    ref = make_run(tmp_path / "ref", {("allegro", MUG): (8, 10)}, options={"steps": 10})
    cur = make_run(tmp_path / "cur", {("allegro", MUG): (8, 10)}, options={"steps": 20}, version="2", seed=1)
    res = check_against_reference([cur], [ref])
    assert not res.passed
    assert res.missing == ['ggn [steps=10]: the whole method (reference has 1 hand-object pairs)']
    same = make_run(tmp_path / "cur2", {("allegro", MUG): (8, 10)}, options={"steps": 10}, version="2", seed=1)
    res = check_against_reference([same], [ref])
    assert res.passed
    assert any("method_version differs" in n for n in res.notes)
    assert any("seed differs" in n for n in res.notes)


def test_user_errors(tmp_path: Path) -> None:
    ref = reference(tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(GGNError, match="no results runs found"):
        check_against_reference([tmp_path / "empty"], [ref])
    with pytest.raises(GGNError, match="no such results folder"):
        check_against_reference([ref], [tmp_path / "nope"])
    make_run(tmp_path / "two", {("allegro", MUG): (1, 2)}, seed=1)
    make_run(tmp_path / "two", {("allegro", MUG): (1, 2)}, seed=2)
    with pytest.raises(GGNError, match="pass one run folder per method"):
        check_against_reference([tmp_path / "two"], [ref])
    with pytest.raises(GGNError, match="alpha"):
        check_against_reference([ref], [ref], alpha=0.0)
