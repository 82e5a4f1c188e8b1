"""Run discovery: runs at any depth under the folders given, each once, and the report says which."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ggn_bench.errors import GGNError
from ggn_bench.report.labels import describe_runs
from ggn_bench.store import find_runs

from .test_report import _app, make_run, per_object


def test_runs_are_found_at_any_depth_and_hidden_folders_are_skipped(tmp_path: Path) -> None:
    a = make_run(tmp_path / "results" / "reference" / "heuristic-smoke", per_object("allegro", [1] * 5))
    b = make_run(tmp_path / "results" / "x" / "y" / "z", per_object("allegro", [2] * 5), method="dro")
    c = make_run(tmp_path / "results", per_object("allegro", [3] * 5), method="random")
    make_run(tmp_path / "results" / ".trash", per_object("allegro", [4] * 5), method="hidden")
    assert find_runs([tmp_path / "results"]) == sorted([a, b, c])
    assert find_runs([tmp_path / "results" / ".trash"])[0].parent.name == ".trash"  # named: read
    # a run given twice (itself and under its parent) is taken once, in argument order
    assert find_runs([b, tmp_path / "results" / "x"]) == [b]
    assert find_runs([a]) == [a]
    (tmp_path / "empty").mkdir()
    assert find_runs([tmp_path / "empty"]) == []
    with pytest.raises(GGNError, match="nope: no such results folder"):
        find_runs([tmp_path / "nope"])


def test_a_run_folder_is_not_searched_below_its_metadata(tmp_path: Path) -> None:
    run = make_run(tmp_path, per_object("allegro", [1] * 5))
    make_run(run / "chunks" / "odd", per_object("allegro", [2] * 5), method="dro")  # never a run of its own
    assert find_runs([tmp_path]) == [run]


def test_describe_runs_names_them() -> None:
    assert describe_runs([Path("r/a")]) == "1 run: r/a"
    many = [Path(f"r/{i}") for i in range(10)]
    assert describe_runs(many, most=2) == "10 runs: r/0, r/1, ... (8 more)"


def test_report_reads_runs_one_folder_further_down_and_says_which(tmp_path: Path) -> None:
    make_run(tmp_path / "reference" / "heuristic-smoke", per_object("allegro", [8] * 5), method="heuristic")
    make_run(tmp_path / "reference" / "ggn-smoke", per_object("allegro", [6] * 5))
    res = CliRunner().invoke(_app(), ["report", str(tmp_path / "reference"), "--format", "json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)[0]["rows"]
    assert [r[0] for r in rows] == ["ggn", "heuristic"]
    assert "report of 2 runs:" in res.stderr and "heuristic-smoke" in res.stderr and "ggn-smoke" in res.stderr


def test_skipped_folders_leave_their_runs_out(tmp_path: Path) -> None:
    ref = make_run(tmp_path / "results" / "reference" / "smoke", per_object("allegro", [1] * 5))
    mine = make_run(tmp_path / "results", per_object("allegro", [2] * 5), method="dro")
    assert find_runs([tmp_path / "results"], skip=[tmp_path / "results" / "reference"]) == [mine]
    assert find_runs([tmp_path / "results"]) == sorted([ref, mine])


def test_the_default_report_leaves_the_committed_references_out(tmp_path: Path, monkeypatch) -> None:
    make_run(tmp_path / "results" / "reference" / "heuristic-smoke", per_object("allegro", [8] * 5), method="heuristic")
    make_run(tmp_path / "results", per_object("allegro", [6] * 5))
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(_app(), ["report", "--format", "json"])
    assert res.exit_code == 0, res.output
    assert [r[0] for r in json.loads(res.stdout)[0]["rows"]] == ["ggn"]
    assert "reference runs in results/reference are left out" in res.stderr
    named = CliRunner().invoke(_app(), ["report", "results", "--format", "json"])  # named: everything
    assert [r[0] for r in json.loads(named.stdout)[0]["rows"]] == ["ggn", "heuristic"]
