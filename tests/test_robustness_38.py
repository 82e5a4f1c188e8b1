"""Issue 38, through the command line: numbers out of range, empty names, unparsable ``--opt``
values, a foreign run meta.json, NaN in ``data bench --json`` and two writers of one dataset.
Each refusal comes before any work, as one line without a traceback."""

from __future__ import annotations

import json
import math
import os

import pytest

from ggn_bench.errors import GGNError
from ggn_bench.fileio import folder_lock, lock_folder
from ggn_bench.store import RunMeta, open_run
from tests.clirun import cli


def refused(capsys, *args: str) -> str:
    """The command exits 2 with one error line (ours or click's, below its usage) and no traceback."""
    code, _, err = cli(capsys, *args)
    assert code == 2, err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.lower().startswith("error")]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("args, needles", [
    (["run", "-m", "heuristic", "--max-penetration-mm", "nan"], ["--max-penetration-mm", ">= 0", "nan"]),
    (["run", "-m", "heuristic", "--max-penetration-mm", "-1"], ["--max-penetration-mm", ">= 0", "-1"]),
    (["run", "-m", "heuristic", "--workers", "0"], ["--workers", "1"]),
    (["run", "-m", "heuristic", "--workers", "-1"], ["--workers", "1"]),
    (["data", "synth", "--hands", "allegro", "--objects", "proc40", "--out", "OUT", "--batch", "0"], ["--batch", "1"]),
    (["data", "synth", "--hands", "allegro", "--objects", "proc40", "--out", "OUT", "--max-rounds", "0"],
     ["--max-rounds", "1"]),
    (["data", "synth", "--hands", "allegro", "--objects", "proc40", "--out", "OUT", "--per-object", "0"],
     ["--per-object", "1"]),
    (["data", "synth", "--hands", "allegro", "--objects", "proc40", "--out", "OUT", "--workers", "0"],
     ["--workers", "1"]),
    (["data", "bench", "--per-object", "0"], ["--per-object", "1"]),
    (["train", "graspgraphnet", "--checkpoint-every", "0"], ["--checkpoint-every", "1"]),
    (["train", "graspgraphnet", "--threads", "0"], ["--threads", "1"]),
    (["train", "graspgraphnet", "--steps", "-1"], ["--steps", "0"]),
    (["train", "graspgraphnet", "--max-minutes", "nan"], ["--max-minutes", ">= 0", "nan"]),
    (["objects", "show", "proc40/cube", "--density", "-5"], ["--density", "positive", "-5"]),
    (["objects", "show", "proc40/cube", "--density", "nan"], ["--density", "positive", "nan"]),
])
def test_numbers_out_of_range_are_refused_with_the_range(capsys, tmp_path, args, needles):
    args = [str(tmp_path / "out") if a == "OUT" else a for a in args]
    line = refused(capsys, *args, *(["--out", str(tmp_path / "run")] if args[0] in ("run", "train") else []))
    for n in needles:
        assert n in line, (n, line)
    assert not (tmp_path / "out").exists() and not (tmp_path / "run").exists()


@pytest.mark.parametrize("flag, needle", [("--hand", "--hand names no hand"),
                                          ("--objects", "--objects names no object")])
def test_an_empty_hand_or_object_list_is_an_error(capsys, tmp_path, flag, needle):
    line = refused(capsys, "run", "-m", "heuristic", flag, "", "--out", str(tmp_path))
    assert needle in line


def test_an_opt_value_that_is_not_yaml_is_one_line_naming_the_option(capsys, tmp_path):
    line = refused(capsys, "run", "-m", "heuristic", "--opt", "ik_iters=[1", "--out", str(tmp_path))
    assert "--opt ik_iters" in line and "not valid YAML" in line and "[1" in line


def test_a_run_meta_json_that_is_not_utf8_is_one_line(tmp_path):
    meta = RunMeta(method="heuristic", method_version="1", options={}, protocol={}, protocol_hash="p0",
                   seed=0, grasps=1)
    open_run(tmp_path, meta).close()
    meta_file = tmp_path / meta.run_id / "meta.json"
    meta_file.write_bytes(meta_file.read_bytes().replace(b'"created": ""', b'"created": "\xff"'))
    with pytest.raises(GGNError, match=rf"^{meta_file}: unreadable run metadata \(not UTF-8"):
        open_run(tmp_path, meta)


def test_data_bench_json_writes_null_for_nan(capsys, tmp_path, monkeypatch):
    from ggn_bench.data import bench

    row = {"recipe": "fast", "hand": "allegro", "validated_per_min": 0.0, "pass_rate": math.nan,
           "diversity": [math.inf, 1.5]}
    monkeypatch.setattr(bench, "prepare", lambda names: None)
    monkeypatch.setattr(bench, "bench", lambda *args: dict(row))
    monkeypatch.setattr(bench, "table", lambda rows: "table")
    out = tmp_path / "bench.json"
    code, _, err = cli(capsys, "data", "bench", "--hands", "allegro", "--objects", "proc40/cube",
                       "--json", str(out))
    assert code == 0, err
    text = out.read_text()
    assert "NaN" not in text and "Infinity" not in text
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c} in JSON"))
    assert doc == [{**row, "pass_rate": None, "diversity": [None, 1.5]}]


def test_a_second_synth_into_one_dataset_is_refused_naming_the_folder(capsys, tmp_path):
    out = tmp_path / "ds"
    with folder_lock(out, "held by this test (pid {pid})"):
        line = refused(capsys, "data", "synth", "--hands", "allegro", "--objects", "proc40/cube", "--out", str(out))
        assert f"{out}: another ggn-bench data synth" in line and "is writing to this dataset" in line
        assert sorted(p.name for p in out.iterdir()) == [".lock"]  # no manifest, no pair started
    os.close(lock_folder(out, "{pid}"))  # released with its holder


def test_a_second_writer_of_one_run_is_still_refused(tmp_path):
    meta = RunMeta(method="heuristic", method_version="1", options={}, protocol={}, protocol_hash="p0",
                   seed=0, grasps=1)
    with open_run(tmp_path, meta, lock=True):
        with pytest.raises(GGNError, match=r"another ggn-bench run \(pid \d+\) is writing to this run"):
            open_run(tmp_path, meta, lock=True)
    open_run(tmp_path, meta, lock=True).close()
