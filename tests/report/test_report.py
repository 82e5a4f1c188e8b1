"""Report tables, statistics, renderers, plots and the ``report`` command on synthetic runs."""

from __future__ import annotations

import io
import json
import math
import warnings
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import typer
from scipy import stats as sps
from typer.testing import CliRunner

from ggn_bench.diversity import grasp_diversity
from ggn_bench.errors import GGNError
from ggn_bench.hands.names import base_hand, hand_sort_key
from ggn_bench.report.cli import check_command, report_command
from ggn_bench.report.formats import FORMATS, format_tables
from ggn_bench.report.frame import trials_frame
from ggn_bench.report.labels import run_labels
from ggn_bench.report.plots import (
    plot_ablations,
    plot_per_object,
    plot_success,
    plot_sweep,
    write_plots,
)
from ggn_bench.report.sweeps import option_sweeps
from ggn_bench.report.table import Table
from ggn_bench.report.tables import build_tables
from ggn_bench.stats import (
    bootstrap_difference_interval,
    bootstrap_mean_rate_interval,
    bootstrap_rate_interval,
    drop_test,
    holm_adjust,
    wilson_interval,
)
from ggn_bench.store import TRIAL_SCHEMA, RunMeta, load_results, open_run

Pair = tuple[str, str]
FIVE = [f"proc40/obj{i}" for i in range(5)]
FAIL_REASON = "generator raised RuntimeError: boom\ntraceback line"


def make_run(
    root: Path,
    counts: dict[Pair, tuple[int, int]],
    *,
    method: str = "ggn",
    options: dict | None = None,
    version: str = "1",
    seed: int = 0,
    failures: dict[Pair, int] | None = None,
    deep: dict[Pair, int] | None = None,
    failed_success: bool = False,
    seconds: float = 0.01,
    resolved: dict | None = None,
) -> Path:
    """A run under ``root`` with ``counts[(hand, obj)] = (successes, trials)``.

    ``failures[pair]`` of the unsuccessful trials carry a failure reason (marked success when
    ``failed_success``, to check that a failure always counts as one); ``deep[pair]`` of the
    successful trials penetrate 8 mm (the rest 1 mm).
    """
    meta = RunMeta(method=method, method_version=version, options=options or {}, protocol={},
                   protocol_hash="p0", seed=seed, grasps=max(n for _, n in counts.values()),
                   resolved_options=resolved or {})
    run = open_run(root, meta)
    rng = np.random.default_rng([zlib.crc32(method.encode()), seed])
    for (hand, obj), (k, n) in counts.items():
        f = (failures or {}).get((hand, obj), 0)
        d = (deep or {}).get((hand, obj), 0)
        assert k + f <= n and d <= k
        rows = []
        for i in range(n):
            failed = k <= i < k + f
            quat = rng.normal(size=4)
            rows.append({
                "run_id": run.run_id, "method": method, "hand": hand, "hand_hash": "h",
                "object": obj, "object_hash": "o", "protocol_hash": "p0", "seed": seed, "grasp_index": i,
                "palm_pose": [*rng.normal(0, 0.05, 3), *(quat / np.linalg.norm(quat))],
                "q": list(rng.normal(0, 0.3, 4)),
                "seconds_per_grasp": seconds, "success": (i < k) or (failed and failed_success),
                "final_displacement_m": 0.0 if i < k else 0.1, "squeeze_displacement_m": 0.0,
                "penetration_mm": math.nan if failed else (8.0 if i < d else 1.0),
                "contact_links": 3, "sim_seconds": 0.1, "failure": FAIL_REASON if failed else None,
            })
        run.write_chunk(hand, obj, pd.DataFrame(rows, columns=TRIAL_SCHEMA.names))
    return run.path


def per_object(hand: str, ks: list[int], n: int = 10, objects: list[str] = FIVE) -> dict[Pair, tuple[int, int]]:
    return {(hand, o): (k, n) for o, k in zip(objects, ks, strict=True)}


def tables_of(*paths: Path, **kw) -> dict[str, Table]:
    df, metas = load_results(list(paths))
    return {t.title: t for t in build_tables(df, metas, n_boot=200, **kw)}


@pytest.fixture
def two_hands(tmp_path: Path) -> Path:
    """allegro 40/50 and shadow 30/50 over five objects."""
    return make_run(tmp_path, {**per_object("allegro", [8] * 5), **per_object("shadow", [6] * 5)})


# --------------------------------------------------------------------------------------------
# tables


def test_table_one_cells_average_and_time(two_hands: Path) -> None:
    t = tables_of(two_hands)["Success rate per hand"]
    assert t.columns == ["Method", "allegro", "shadow", "Avg", "ms/grasp"]
    assert t.rows == [["ggn", "80.00 (40/50)", "60.00 (30/50)", "70.00", "10.0"]]
    assert any("0 of 100 trials could not be run" in n for n in t.notes)


def test_average_is_mean_of_hand_rates_not_pooled(tmp_path: Path) -> None:
    run = make_run(tmp_path, {("allegro", "a"): (9, 10), ("leap", "a"): (10, 40)})
    row = tables_of(run)["Success rate per hand"].rows[0]
    assert row[1:4] == ["90.00 (9/10)", "25.00 (10/40)", "57.50"]  # pooled would be 38.00


def test_runs_covering_different_objects_are_flagged(tmp_path: Path) -> None:
    full = tables_of(make_run(tmp_path / "one", per_object("allegro", [8] * 5)))["Success rate per hand"]
    assert not any("like for like" in n for n in full.notes)
    make_run(tmp_path / "two", per_object("allegro", [8] * 5))
    make_run(tmp_path / "two", {**per_object("allegro", [0, 0], objects=FIVE[:2]), **per_object("shadow", [1] * 5)},
             options={"steps": 1})
    notes = tables_of(tmp_path / "two")["Success rate per hand"].notes
    assert [n for n in notes if "like for like" in n] == [
        "Not like for like: ggn [steps=1] has 2 of 5 objects on allegro. "
        "The ablation tables compare on shared pairs only."]


def test_failures_count_as_failures(tmp_path: Path) -> None:
    fails = {("allegro", o): 1 for o in FIVE}
    run = make_run(tmp_path, per_object("allegro", [8] * 5), failures=fails, failed_success=True)
    tabs = tables_of(run)
    assert tabs["Success rate per hand"].rows[0][1] == "80.00 (40/50)"
    failures = tabs["Trials that could not be run"]
    assert failures.rows == [["ggn", "generator raised RuntimeError: boom", "allegro", "5"]]
    assert "5 of 50 trials could not be run" in failures.notes[0]
    pen = tabs["Penetration per method and hand"]
    assert pen.rows[0][2] == "45" and pen.rows[0][-1] == "5"


def test_penetration_filtered_rate(tmp_path: Path) -> None:
    deep = {("allegro", o): 2 for o in FIVE}
    run = make_run(tmp_path, per_object("allegro", [8] * 5), deep=deep)
    tabs = tables_of(run)
    assert tabs["Success rate per hand"].rows[0][1] == "80.00 (40/50)"
    assert tabs["Success rate per hand (success, penetration <= 5 mm)"].rows[0][1] == "60.00 (30/50)"
    pen = tabs["Penetration per method and hand"].rows[0]
    # 10 trials at 8 mm, 40 at 1 mm (failed grasps included: they ran)
    assert pen[:7] == ["ggn", "allegro", "50", "2.40", "1.00", "8.00", "20.00"]


def test_interval_table_matches_stats(two_hands: Path) -> None:
    t = tables_of(two_hands)["95% intervals: success rate per hand"]
    lo, hi = wilson_interval(40, 50)
    assert t.rows[0][1].startswith(f"[{100 * lo:.1f}, {100 * hi:.1f}] / boot [")
    # every object has the same rate: the object bootstrap has zero width
    assert t.rows[0][1].endswith("boot [80.0, 80.0]")


def test_finger_removal_table_grouped_by_base(tmp_path: Path) -> None:
    counts = {("shadow_wo_f4", "a"): (5, 10), ("allegro_wo_f2", "a"): (2, 10),
              ("allegro_wo_f1", "a"): (4, 10), ("allegro", "a"): (9, 10)}
    tabs = tables_of(make_run(tmp_path, counts))
    t = tabs["Finger removal"]
    assert t.columns == ["Method", "allegro_wo_f1", "allegro_wo_f2", "shadow_wo_f4", "Avg"]
    assert t.rows == [["ggn", "40.00 (4/10)", "20.00 (2/10)", "50.00 (5/10)", "36.67"]]
    assert tabs["Success rate per hand"].columns[1:-2] == ["allegro"]


ABLATIONS = "Ablations of ggn: difference to ggn [default options]"


def test_ablation_table_compares_each_variant_with_the_default_run(tmp_path: Path) -> None:
    make_run(tmp_path, {**per_object("allegro", [2, 4, 6, 8, 9]), **per_object("shadow", [1, 1, 1, 1, 1])})
    make_run(tmp_path, {**per_object("allegro", [4, 6, 8, 10, 10]), **per_object("shadow", [1, 1, 1, 1, 1])},
             options={"steps": 10})
    make_run(tmp_path, per_object("allegro", [0, 0, 0], objects=FIVE[:3]), options={"steps": 1})
    t = tables_of(tmp_path)[ABLATIONS]
    assert t.columns == ["Variant", "allegro", "shadow", "Avg", "Verdict", "Trials"]
    one, ten = t.rows  # sorted by label, numbers as numbers
    # steps=10: +1.8 successes per allegro object on average (+18 points), shadow unchanged
    assert ten[0] == "ggn [steps=10]" and ten[1].startswith("+18.00 [") and ten[2] == "+0.00 [+0.0, +0.0]"
    assert ten[3].startswith("+9.00 [") and ten[4:] == ["higher", "100"]
    # steps=1 ran on 3 objects of one hand: only those pairs are compared (2, 4, 6 -> 0)
    assert one[1].startswith("-40.00 [") and one[2] == "-" and one[3].startswith("-40.00 [")
    assert one[4:] == ["lower", "30"]


def test_finger_removal_hands_get_their_own_ablation_table(tmp_path: Path) -> None:
    make_run(tmp_path, {**per_object("allegro", [5] * 5), **per_object("allegro_wo_f1", [2] * 5)})
    make_run(tmp_path, {**per_object("allegro", [5] * 5), **per_object("allegro_wo_f1", [4] * 5)},
             options={"refine": True})
    tabs = tables_of(tmp_path)
    assert tabs[ABLATIONS].rows[0][1:5] == ["+0.00 [+0.0, +0.0]", "+0.00 [+0.0, +0.0]", "no clear difference", "50"]
    removal = tabs["Ablations of ggn (finger removal): difference to ggn [default options]"]
    assert removal.columns[1] == "allegro_wo_f1" and removal.rows[0][1] == "+20.00 [+20.0, +20.0]"


def test_no_ablation_table_without_a_single_default_run(tmp_path: Path) -> None:
    make_run(tmp_path, per_object("allegro", [5] * 5), options={"steps": 1})
    make_run(tmp_path, per_object("allegro", [6] * 5), options={"steps": 10})
    assert not [title for title in tables_of(tmp_path) if title.startswith("Ablations")]


def test_methods_are_compared_pairwise_the_one_ahead_first(tmp_path: Path) -> None:
    make_run(tmp_path, {**per_object("allegro", [2, 4, 6, 8, 10]), **per_object("shadow", [5] * 5)}, method="alpha")
    make_run(tmp_path, {**per_object("allegro", [4, 6, 8, 10, 10]), **per_object("shadow", [5] * 5)}, method="beta")
    make_run(tmp_path, per_object("allegro", [9] * 5), method="beta", options={"steps": 1})  # a variant, not beta
    make_run(tmp_path, per_object("allegro", [1] * 5), method="gamma", options={"steps": 1})  # no default run
    t = tables_of(tmp_path)["Differences between methods"]
    assert t.columns == ["Comparison", "allegro", "shadow", "Avg", "Verdict", "Trials"]
    (row,) = t.rows
    # beta is ahead: 8 more allegro successes in 50 trials (+16 points), shadow level
    assert (row[0] == "beta [default options] - alpha" and row[1].startswith("+16.00 [")
            and row[2] == "+0.00 [+0.0, +0.0]")
    assert row[3].startswith("+8.00 [") and row[4:] == ["higher", "100"]


def test_no_method_table_for_one_method_or_an_ambiguous_default(tmp_path: Path) -> None:
    make_run(tmp_path, per_object("allegro", [5] * 5), method="alpha")
    make_run(tmp_path, per_object("allegro", [6] * 5), method="alpha", options={"steps": 1})
    assert "Differences between methods" not in tables_of(tmp_path)
    make_run(tmp_path, per_object("allegro", [7] * 5), method="beta", seed=0)
    make_run(tmp_path, per_object("allegro", [8] * 5), method="beta", seed=1)  # which beta?
    assert "Differences between methods" not in tables_of(tmp_path)


def steps_default(meta: RunMeta, option: str) -> object:
    return 3 if option == "steps" else None


SWEEP = "Sweep of ggn over steps"


def test_sweep_table_orders_values_and_places_the_default_run_at_its_value(tmp_path: Path) -> None:
    make_run(tmp_path, {**per_object("allegro", [5] * 5), **per_object("shadow", [3] * 5)}, seconds=0.002)
    make_run(tmp_path, {**per_object("allegro", [8] * 5), **per_object("shadow", [4] * 5)},
             options={"steps": 10}, seconds=0.007)
    make_run(tmp_path, {**per_object("allegro", [2] * 5), **per_object("shadow", [1] * 5)},
             options={"steps": 1}, seconds=0.001)
    # not on the sweep: another option beside steps, and a switch that is not a number
    make_run(tmp_path, per_object("allegro", [9] * 5), options={"steps": 5, "refine": True})
    make_run(tmp_path, per_object("allegro", [9] * 5), options={"refine": True})
    t = tables_of(tmp_path, option_default=steps_default)[SWEEP]
    assert t.columns == ["steps", "allegro", "shadow", "Avg", "ms/grasp"]
    assert [r[0] for r in t.rows] == ["1", "3 (default)", "10"]
    assert t.rows[1][1:3] == ["50.00 (25/50)", "30.00 (15/50)"]
    assert [r[3].split(" [")[0] for r in t.rows] == ["15.00", "40.00", "60.00"]
    assert [r[4] for r in t.rows] == ["1.0", "2.0", "7.0"]
    assert t.rows[1][3] == "40.00 [40.0, 40.0]"  # every object alike: no spread to resample
    assert "the 5 objects every run has" in t.notes[0]


def test_no_sweep_without_three_values(tmp_path: Path) -> None:
    make_run(tmp_path, per_object("allegro", [5] * 5))
    make_run(tmp_path, per_object("allegro", [8] * 5), options={"steps": 10})
    make_run(tmp_path, per_object("allegro", [2] * 5), options={"steps": 1})
    # the default run's value is unknown: two points are an ablation, not a sweep
    assert SWEEP not in tables_of(tmp_path, option_default=lambda m, o: None)
    assert SWEEP in tables_of(tmp_path, option_default=steps_default)


def test_sweep_places_the_default_run_at_the_value_it_recorded(tmp_path: Path) -> None:
    """Read from the run (``RunMeta.resolved_options``), never from today's code: a default that
    changed since does not move an old run; a run that recorded nothing is not placed."""
    make_run(tmp_path, per_object("allegro", [5] * 5), resolved={"steps": 4, "refine": False})
    make_run(tmp_path, per_object("allegro", [8] * 5), options={"steps": 10})
    make_run(tmp_path, per_object("allegro", [2] * 5), options={"steps": 1})
    assert [r[0] for r in tables_of(tmp_path)[SWEEP].rows] == ["1", "4 (default)", "10"]
    old = tmp_path / "made-before-recording"
    make_run(old, per_object("allegro", [5] * 5))
    make_run(old, per_object("allegro", [8] * 5), options={"steps": 10})
    make_run(old, per_object("allegro", [2] * 5), options={"steps": 1})
    assert SWEEP not in tables_of(old)


def test_sweep_counts_only_the_pairs_every_run_has(tmp_path: Path) -> None:
    make_run(tmp_path, {**per_object("allegro", [5, 6, 7, 8, 9]), **per_object("shadow", [1] * 5)})
    make_run(tmp_path, {**per_object("allegro", [9] * 5), **per_object("shadow", [2] * 5)}, options={"steps": 10})
    make_run(tmp_path, per_object("allegro", [0, 0], objects=FIVE[:2]), options={"steps": 1})  # still running
    df, metas = load_results([tmp_path])
    (sweep,) = option_sweeps(trials_frame(df, metas), metas, ["allegro", "shadow"], n_boot=200, seed=0,
                             option_default=steps_default)
    assert sweep.hands == ["allegro"] and sweep.objects == [2]  # shadow: steps=1 never ran it
    assert [p.counts for p in sweep.points] == [[(0, 20)], [(11, 20)], [(18, 20)]]
    t = tables_of(tmp_path, option_default=steps_default)[SWEEP]
    assert "the 2 objects every run has" in t.notes[0]


def test_sweep_plot_is_written_and_deterministic(tmp_path: Path) -> None:
    make_run(tmp_path / "r", per_object("allegro", [5, 6, 7, 8, 9]))
    for k, ks in ((1, [1, 2, 3, 4, 5]), (20, [9, 9, 9, 9, 10])):
        make_run(tmp_path / "r", per_object("allegro", ks), options={"steps": k})
    df, metas = load_results([tmp_path / "r"])
    written = write_plots(df, metas, tmp_path / "a", option_default=steps_default)
    assert [p.name for p in written][-1] == "sweep_ggn_steps.png"
    again = write_plots(df, metas, tmp_path / "b", option_default=steps_default)[-1]
    assert again.read_bytes() == written[-1].read_bytes()
    (sweep,) = option_sweeps(trials_frame(df, metas), metas, ["allegro"], n_boot=50, seed=0,
                             option_default=steps_default)
    assert plot_sweep(sweep, tmp_path / "c.png").read_bytes().startswith(b"\x89PNG")


def test_per_object_table(tmp_path: Path) -> None:
    run = make_run(tmp_path, {("allegro", "cmap/contactdb+apple"): (3, 4), ("barrett", "gso/5_HTP"): (1, 4)})
    t = tables_of(run)["Per-object success: ggn"]
    assert t.columns == ["Object", "barrett", "allegro"]
    assert t.rows == [["cmap/contactdb+apple", "-", "75.00 (3/4)"], ["gso/5_HTP", "25.00 (1/4)", "-"]]


def test_labels_distinguish_runs_of_one_method(tmp_path: Path) -> None:
    make_run(tmp_path, {("allegro", "a"): (1, 2)}, options={"steps": 10})
    make_run(tmp_path, {("allegro", "a"): (2, 2)}, options={"steps": 20})
    make_run(tmp_path, {("allegro", "a"): (0, 2)}, method="dro")
    rows = tables_of(tmp_path)["Success rate per hand"].rows
    assert [r[:2] for r in rows] == [["dro", "0.00 (0/2)"], ["ggn [steps=10]", "50.00 (1/2)"],
                                     ["ggn [steps=20]", "100.00 (2/2)"]]


def test_rows_are_ordered_with_numbers_compared_as_numbers(tmp_path: Path) -> None:
    for k in (10, 2, 1, 20):
        make_run(tmp_path, {("allegro", "a"): (1, 2)}, options={"steps": k})
    rows = tables_of(tmp_path)["Success rate per hand"].rows
    assert [r[0] for r in rows] == ["ggn [steps=1]", "ggn [steps=2]", "ggn [steps=10]", "ggn [steps=20]"]


def test_run_labels_fall_back_to_run_id() -> None:
    a = RunMeta("m", "1", {}, {}, "p", 0, 10)
    b = RunMeta("m", "2", {}, {}, "p", 0, 10)
    assert run_labels({"r1": a, "r2": b}) == {"r1": "m [1]", "r2": "m [2]"}
    assert run_labels({"r1": a, "r2": a}) == {"r1": "m (r1)", "r2": "m (r2)"}


def test_a_version_is_named_only_on_the_runs_that_differ_from_most() -> None:
    def meta(version: str, **options: object) -> RunMeta:
        return RunMeta("m", version, dict(options), {}, "p", 0, 10)

    labels = run_labels({"default": meta("1"), "k2": meta("1", steps=2), "k5": meta("1", steps=5),
                         "direct": meta("2", checkpoint="direct.pt")})
    assert labels == {"default": "m [default options]", "k2": "m [steps=2]", "k5": "m [steps=5]",
                      "direct": 'm [2, checkpoint="direct.pt"]'}


def test_same_run_twice_is_refused(two_hands: Path, tmp_path: Path) -> None:
    import shutil

    df, metas = load_results([two_hands, two_hands])  # the same folder twice is read once
    assert len(df) == len(load_results([two_hands])[0])
    copy = shutil.copytree(two_hands, tmp_path / "copy" / two_hands.name)  # a copy is the same run again
    df, metas = load_results([two_hands, copy])
    with pytest.raises(GGNError, match="appear twice"):
        build_tables(df, metas)


def test_hand_names() -> None:
    assert base_hand("allegro_wo_f2") == "allegro" and base_hand("leap") == "leap"
    hands = ["leap", "shadow_wo_f4", "allegro_wo_f10", "zhand", "allegro_wo_f2", "barrett", "allegro"]
    assert sorted(hands, key=hand_sort_key) == [
        "barrett", "allegro", "allegro_wo_f2", "allegro_wo_f10", "shadow_wo_f4", "leap", "zhand"]


def test_diversity_values() -> None:
    poses = [[0.0, 0, 0, 1, 0, 0, 0], [0.02, 0, 0, 1, 0, 0, 0], [0.04, 0, 0, 1, 0, 0, 0]]
    d = grasp_diversity(poses, [[0.0, 1.0], [0.1, 1.0], [0.2, 1.0]])
    assert d.translation_cm == pytest.approx(2.0 / 3.0)  # std of x (2 cm, ddof=1) over 3 axes
    assert d.rotation_rad == pytest.approx(0.0, abs=1e-12)
    assert d.joints_rad == pytest.approx(0.05)
    angle = 0.2  # rotations about z by -0.2, 0, 0.2: std of the z angle = 0.2
    quats = [[math.cos(a / 2), 0, 0, math.sin(a / 2)] for a in (-angle, 0.0, angle)]
    d = grasp_diversity([[0, 0, 0, *q] for q in quats], [[0.0]] * 3)
    assert d.rotation_rad == pytest.approx(angle / 3)
    assert math.isnan(grasp_diversity(poses[:1], [[0.0]]).translation_cm)


def test_diversity_table_counts_successes_only(two_hands: Path) -> None:
    rows = tables_of(two_hands)["Grasp diversity (successful grasps)"].rows
    assert [r[:3] for r in rows] == [["ggn", "allegro", "40"], ["ggn", "shadow", "30"]]
    assert all(float(c) > 0 for r in rows for c in r[3:])


# --------------------------------------------------------------------------------------------
# statistics


def test_wilson_interval_by_hand() -> None:
    lo, hi = wilson_interval(40, 50)
    z = 1.959963984540054
    p, n = 0.8, 50
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert (lo, hi) == pytest.approx((centre - half, centre + half))
    assert (lo, hi) == pytest.approx((0.6696, 0.8876), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    lo2, hi2 = wilson_interval(10, 50)
    assert (lo2, hi2) == pytest.approx((1 - hi, 1 - lo))
    with pytest.raises(ValueError):
        wilson_interval(5, 4)


def test_bootstrap_interval_contains_estimate_and_is_seeded() -> None:
    k, n = [10, 2, 7, 9, 4, 8], [10] * 6
    a = bootstrap_rate_interval(k, n, seed=3)
    assert a == bootstrap_rate_interval(k, n, seed=3)
    assert a[0] <= sum(k) / sum(n) <= a[1]
    assert a[0] < a[1]
    assert bootstrap_rate_interval([], []) == (0.0, 1.0)
    assert bootstrap_rate_interval([4, 4], [5, 5]) == pytest.approx((0.8, 0.8))


def test_mean_rate_interval_is_the_average_of_hand_rates() -> None:
    k, n = [10, 2, 7, 9, 4, 8], [10] * 6
    # one column: the same statistic, resamples and interval as the single-hand bootstrap
    est, interval = bootstrap_mean_rate_interval(np.array(k)[:, None], np.array(n)[:, None], seed=3)
    assert est == pytest.approx(40 / 60) and interval == bootstrap_rate_interval(k, n, seed=3)
    # two hands: mean of the hands' rates (0.9 and 0.1), not the pooled rate
    kk, nn = np.array([[9, 1], [9, 1]]), np.array([[10, 10], [10, 10]])
    assert bootstrap_mean_rate_interval(kk, nn) == (pytest.approx(0.5), pytest.approx((0.5, 0.5)))
    spread = bootstrap_mean_rate_interval(np.array([[10, 0], [0, 0]]), np.array([[10, 10], [10, 10]]), n_boot=500)
    assert spread[1][0] < spread[0] < spread[1][1]
    assert math.isnan(bootstrap_mean_rate_interval(np.zeros((0, 2)), np.zeros((0, 2)))[0])
    with pytest.raises(ValueError, match="0 <= successes <= trials"):
        bootstrap_mean_rate_interval(np.array([[3]]), np.array([[2]]))


def test_paired_difference_interval() -> None:
    n = np.full((6, 2), 20)
    ref = np.array([[1, 2], [5, 6], [10, 10], [15, 14], [17, 18], [2, 3]])
    # the same objects on both sides give a zero-width interval at 0
    assert bootstrap_difference_interval((ref, n), (ref, n)) == (0.0, (0.0, 0.0))
    # a constant shift of 2 successes per object is +10 points, whatever the spread between
    # objects: pairing takes that spread out (an unpaired interval would be tens of points wide)
    est, (lo, hi) = bootstrap_difference_interval((ref, n), (ref + 2, n))
    assert est == pytest.approx(0.10) and (lo, hi) == pytest.approx((0.10, 0.10))
    # mixed changes: the estimate is the mean of the column differences, inside the interval
    var = ref + np.array([[3, 0], [0, -1], [4, 1], [-2, 0], [1, 1], [3, 2]])
    est, (lo, hi) = bootstrap_difference_interval((ref, n), (var, n), n_boot=500, seed=3)
    assert est == pytest.approx(((9 / 120) + (3 / 120)) / 2)
    assert lo < est < hi and (lo, hi) == bootstrap_difference_interval((ref, n), (var, n), n_boot=500, seed=3)[1]
    # one column (a single hand) may be given as 1-D arrays
    assert bootstrap_difference_interval((ref[:, 0], n[:, 0]), (ref[:, 0] + 1, n[:, 0]))[0] == pytest.approx(0.05)
    with pytest.raises(ValueError, match="shape"):
        bootstrap_difference_interval((ref, n), (ref[:3], n[:3]))
    with pytest.raises(ValueError, match="successes <= trials"):
        bootstrap_difference_interval((ref, n), (ref + 20, n))


def test_drop_test_z_and_fisher() -> None:
    t = drop_test(40, 50, 20, 50)
    z = (0.4 - 0.8) / math.sqrt(0.6 * 0.4 * (2 / 50))
    assert t.test == "z" and t.p_value == pytest.approx(sps.norm.cdf(z))
    t = drop_test(9, 10, 3, 10)  # expected failures 4 < 5
    assert t.test == "fisher"
    assert t.p_value == pytest.approx(sps.fisher_exact([[3, 7], [9, 1]], alternative="less").pvalue)
    assert drop_test(20, 50, 40, 50).p_value > 0.99
    assert drop_test(5, 5, 5, 5).p_value == pytest.approx(1.0)
    assert drop_test(0, 0, 3, 5).p_value == 1.0


def test_holm_adjust() -> None:
    assert holm_adjust([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm_adjust([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    assert holm_adjust([]) == []


# --------------------------------------------------------------------------------------------
# renderers


@pytest.fixture
def tables(tmp_path: Path) -> list[Table]:
    counts = {**per_object("allegro", [8] * 5), ("allegro_wo_f2", FIVE[0]): (3, 10)}
    run = make_run(tmp_path, counts, failures={("allegro", FIVE[1]): 2})
    df, metas = load_results([run])
    return build_tables(df, metas, n_boot=100)


def test_json_renderer(tables: list[Table]) -> None:
    data = json.loads(format_tables(tables, "json"))
    assert [d["title"] for d in data] == [t.title for t in tables]
    assert set(data[0]) == {"title", "columns", "rows", "notes"}
    assert data[0]["rows"][0][1] == "80.00 (40/50)"


def test_csv_renderer_sections_read_with_pandas(tables: list[Table]) -> None:
    sections = format_tables(tables, "csv").rstrip("\n").split("\n\n")
    assert len(sections) == len(tables)
    for section, table in zip(sections, tables, strict=True):
        assert section.splitlines()[0] == f"# {table.title}"
        body = "\n".join(line for line in section.splitlines() if not line.startswith("#"))
        frame = pd.read_csv(io.StringIO(body), dtype=str, keep_default_na=False)
        assert list(frame.columns) == table.columns
        assert frame.values.tolist() == table.rows


def test_latex_renderer(tables: list[Table]) -> None:
    text = format_tables(tables, "latex")
    assert text.count(r"\toprule") == len(tables) == text.count(r"\bottomrule")
    assert r"allegro\_wo\_f2" in text and "allegro_wo_f2" not in text
    assert r"80.00 (40/50)" in text and r"\textless{}= 5 mm" in text


def test_markdown_and_html_renderers(tables: list[Table]) -> None:
    md = format_tables(tables, "md")
    assert "### Success rate per hand\n\n| Method | allegro | Avg | ms/grasp |\n| :--- | ---: | ---: | ---: |" in md
    assert "| ggn | 80.00 (40/50) | 80.00 | 10.0 |" in md
    page = format_tables(tables, "html")
    assert page.count("<table>") == len(tables) and "<td>80.00 (40/50)</td>" in page


def test_unknown_format_is_a_user_error(tables: list[Table]) -> None:
    assert set(FORMATS) >= {"md", "latex", "csv", "json"}
    with pytest.raises(GGNError, match="xls: unknown report format"):
        format_tables(tables, "xls")


# --------------------------------------------------------------------------------------------
# plots and the command


def test_plots_write_deterministic_pngs(tmp_path: Path) -> None:
    counts = {**per_object("allegro", [8, 7, 9, 6, 10]), **per_object("shadow_wo_f4", [2, 3, 4, 5, 6])}
    make_run(tmp_path / "r", counts)
    make_run(tmp_path / "r", per_object("allegro", [1, 2, 3, 4, 5]), method="dro")
    df, metas = load_results([tmp_path / "r"])
    paths = [plot_success(df, metas, tmp_path / "a" / "s.png"), plot_per_object(df, metas, tmp_path / "a" / "o.png")]
    for p in paths:
        data = p.read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 2000
    again = plot_success(df, metas, tmp_path / "b.png")
    assert again.read_bytes() == paths[0].read_bytes()


def test_the_per_object_map_makes_room_for_long_object_names(tmp_path: Path) -> None:
    """40 Google Scanned Objects names beside three hands once collapsed the axes to nothing
    (matplotlib's constrained layout gave up with a warning and drew the map unlaid)."""
    names = [f"gso/Marc_Anthony_True_Professional_Strictly_Curls_Lotion_{i:02d}" for i in range(40)]
    counts = {pair: kn for h in ("barrett", "allegro", "shadow")
              for pair, kn in per_object(h, [i % 10 for i in range(40)], objects=names).items()}
    make_run(tmp_path / "r", counts)
    df, metas = load_results([tmp_path / "r"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        png = plot_per_object(df, metas, tmp_path / "o.png")
    assert png.read_bytes().startswith(b"\x89PNG")


def test_write_plots_adds_the_ablation_plot_when_a_method_has_variants(tmp_path: Path) -> None:
    make_run(tmp_path / "r", per_object("allegro", [8, 7, 9, 6, 10]))
    df, metas = load_results([tmp_path / "r"])
    assert [p.name for p in write_plots(df, metas, tmp_path / "one")] == ["success.png", "per_object.png"]
    make_run(tmp_path / "r", per_object("allegro", [5, 7, 3, 6, 2]), options={"steps": 1})
    df, metas = load_results([tmp_path / "r"])
    written = write_plots(df, metas, tmp_path / "two")
    assert [p.name for p in written] == ["success.png", "per_object.png", "ablations.png"]
    assert written[2].read_bytes().startswith(b"\x89PNG")
    assert write_plots(df, metas, tmp_path / "three")[2].read_bytes() == written[2].read_bytes()
    with pytest.raises(GGNError, match="no ablations to plot"):
        plot_ablations([], tmp_path / "none.png")


def _app() -> typer.Typer:
    app = typer.Typer()
    app.command("report")(report_command)
    app.command("check")(check_command)
    return app


def test_report_command(two_hands: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(_app(), ["report", str(two_hands.parent), "--format", "json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)[0]["rows"][0][1] == "80.00 (40/50)"
    out, plots = tmp_path / "out" / "report.tex", tmp_path / "plots"
    res = runner.invoke(_app(), ["report", str(two_hands), "-f", "latex", "--out", str(out), "--plots", str(plots)])
    assert res.exit_code == 0, res.output
    assert r"\toprule" in out.read_text()
    assert sorted(p.name for p in plots.iterdir()) == ["per_object.png", "success.png"]


def test_report_command_without_runs_is_a_user_error(tmp_path: Path) -> None:
    with pytest.raises(GGNError, match="no results runs found"):
        report_command([tmp_path])
    with pytest.raises(GGNError, match="no such results folder"):
        report_command([tmp_path / "nope"])
