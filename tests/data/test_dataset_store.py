"""The committed-set format (format 2): shard hashes, ``data verify``, merge by identity, upgrade
from format 1. Built from hand-written rows, so no physics runs here (test_synth.py runs it)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ggn_bench.cli import main as cli_main
from ggn_bench.data.format import GRASP_SCHEMA, GraspDataset, shard_identity
from ggn_bench.data.merge import merge_datasets
from ggn_bench.data.runner import dataset_identity
from ggn_bench.data.synth import SynthConfig
from ggn_bench.data.verify import verify_dataset
from ggn_bench.errors import GGNError

PAIRS = [("allegro", "proc40/cube_medium", 5), ("barrett", "proc40/cube_medium", 3), ("allegro", "cmap/ycb+lemon", 0)]


def _rows(hand: str, obj: str, n: int, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    return pd.DataFrame({
        "hand": [hand] * n, "hand_hash": ["h"] * n, "object": [obj] * n, "object_hash": ["o"] * n,
        "source": ["synth"] * n, "palm_pose": [rng.normal(size=7).tolist() for _ in range(n)],
        "q": [rng.normal(size=4).tolist() for _ in range(n)], "energy": rng.random(n),
        "energy_terms": ['{"dis": 1.0}'] * n, "sim_success": [True] * n,
        "final_displacement_m": rng.random(n) * 0.01, "penetration_mm": rng.random(n) * 5, "contact_links": [3] * n,
    }, columns=GRASP_SCHEMA.names)


def make_set(root, seed: int = 0, preset: str = "fast", batch: int = 128, pairs=PAIRS, row_seed: int = 0):
    """A synthesis dataset as `data synth` writes it: shards, reports and file entries."""
    info = {"name": root.name, "kind": "synth", "config": json.loads(json.dumps(SynthConfig(batch=batch).to_dict())),
            "seed": seed, "object_preset": preset, "hand_source": None, "hands": [], "objects": [],
            "pairs": {}, "files": {}}
    info["identity"] = dataset_identity(info)
    ds = GraspDataset(root)
    for hand, obj, n in pairs:
        entry = ds.write(hand, obj, _rows(hand, obj, n, row_seed), info["identity"])
        info["files"][ds.relative(hand, obj)] = entry.to_dict()
        info["pairs"][f"{hand}/{obj}"] = {"hand": hand, "object": obj, "wanted": 5, "kept": n, "rounds": 2}
    ds.write_manifest(info)
    return ds


def _problems(root) -> list[str]:
    return [str(p) for p in verify_dataset(root).problems]


def test_a_written_set_verifies_keeps_the_grasp_float64_and_no_pandas_metadata(tmp_path):
    ds = make_set(tmp_path / "set")
    report = verify_dataset(ds.root)
    assert report.ok and report.shards == 3 and report.rows == 8
    path = ds.path("allegro", "proc40/cube_medium")
    schema = pq.read_schema(path)
    assert schema.field("palm_pose").type == pa.list_(pa.float64())  # the grasp as simulated, to the bit
    assert schema.field("q").type == pa.list_(pa.float64())
    assert schema.field("penetration_mm").type == pa.float32()  # a figure about it, not an input
    assert b"pandas" not in (schema.metadata or {})
    assert shard_identity(path) == ds.manifest()["identity"]
    # the empty shard of a hopeless pair is a pair too (a resume skips it, merge carries it)
    assert ("allegro", "cmap/ycb+lemon") in {(p.hand, p.object) for p in ds.pairs()}


def test_one_byte_changed_is_named(tmp_path, capsys):
    ds = make_set(tmp_path / "set")
    path = ds.path("barrett", "proc40/cube_medium")
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    problems = _problems(ds.root)
    assert any(str(path) in p and "damaged: SHA-256" in p for p in problems)
    with pytest.raises(SystemExit) as exc:
        cli_main(["data", "verify", str(ds.root)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert str(path) in err and "Traceback" not in err


def test_a_missing_shard_and_a_stray_file_are_named(tmp_path):
    ds = make_set(tmp_path / "set")
    gone = ds.path("allegro", "proc40/cube_medium")
    gone.unlink()
    stray = ds.root / "grasps" / "allegro" / "extra.parquet"
    shutil.copy(ds.path("barrett", "proc40/cube_medium"), stray)
    problems = _problems(ds.root)
    assert any(str(gone) in p and "missing" in p for p in problems)
    assert any(str(stray) in p and "not listed in the manifest" in p for p in problems)


def test_a_shard_of_another_config_is_named_even_with_its_entry_rewritten(tmp_path):
    ds = make_set(tmp_path / "set")
    other = make_set(tmp_path / "other", batch=64, row_seed=1)
    src, dst = other.path("allegro", "proc40/cube_medium"), ds.path("allegro", "proc40/cube_medium")
    shutil.copy(src, dst)
    m = ds.manifest()
    m["files"][ds.relative("allegro", "proc40/cube_medium")] = (
        other.manifest()["files"][other.relative("allegro", "proc40/cube_medium")])
    ds.write_manifest({k: v for k, v in m.items() if k != "format_version"})
    problems = _problems(ds.root)
    assert len(problems) == 1 and str(dst) in problems[0] and "another config" in problems[0]


def test_a_manifest_entry_that_lies_about_rows_is_named(tmp_path):
    ds = make_set(tmp_path / "set")
    m = ds.manifest()
    m["files"][ds.relative("barrett", "proc40/cube_medium")]["rows"] = 4
    ds.write_manifest({k: v for k, v in m.items() if k != "format_version"})
    assert any("3 rows, the manifest says 4" in p for p in _problems(ds.root))


@pytest.mark.parametrize("change, words", [({"seed": 1}, "another seed"),
                                           ({"preset": "paper"}, "another object preset"),
                                           ({"batch": 64}, "another synthesis config")])
def test_merge_refuses_another_seed_preset_or_config(tmp_path, change, words):
    a = make_set(tmp_path / "a", pairs=PAIRS[:1])
    b = make_set(tmp_path / "b", pairs=PAIRS[1:], **change)
    with pytest.raises(GGNError, match=words):
        merge_datasets([a.root, b.root], tmp_path / "merged")
    assert not (tmp_path / "merged").exists()


def test_merge_upgrades_a_format_1_shard_and_recognises_it_as_the_same_grasps(tmp_path):
    """Format 1 (float64 figures, pandas metadata, no file entries) merges into format 2 with the
    grasps bit for bit; a second merge of the same shard finds every pair already there, by content."""
    old = make_set(tmp_path / "old")
    m = old.manifest()
    for hand, obj, n in PAIRS:  # rewrite as format 1 wrote it
        schema = pa.schema([pa.field(f.name, pa.list_(pa.float64()) if f.name in ("palm_pose", "q") else
                                     pa.float64() if pa.types.is_floating(f.type) else
                                     pa.int64() if pa.types.is_integer(f.type) else f.type) for f in GRASP_SCHEMA])
        table = (pa.Table.from_pandas(_rows(hand, obj, n), schema=schema, preserve_index=False) if n
                 else schema.empty_table())
        pq.write_table(table, old.path(hand, obj), compression="zstd")
    json_m = {k: v for k, v in m.items() if k not in ("files", "identity")}
    old.manifest_path.write_text(json.dumps({**json_m, "format_version": 1}))
    with pytest.raises(GGNError, match="format 1 records no shard hashes"):
        verify_dataset(old.root)
    s = merge_datasets([old.root], tmp_path / "new")
    assert s.pairs_added == 3 and s.grasps_added == 8
    assert verify_dataset(tmp_path / "new").ok
    new = GraspDataset(tmp_path / "new").load("allegro", "proc40/cube_medium")
    want = np.stack(_rows("allegro", "proc40/cube_medium", 5)["q"].map(np.asarray).to_numpy())
    np.testing.assert_array_equal(np.stack(new["q"].to_numpy()), want)  # the grasp, bit for bit
    again = merge_datasets([old.root], tmp_path / "new")
    assert again.pairs_added == 0 and again.pairs_present == 3


def test_training_reads_the_set_where_it_stands(tmp_path):
    from ggn_bench.data.training_set import read_grasps

    ds = make_set(tmp_path / "set")
    df = read_grasps([ds.root])
    assert len(df) == 8 and set(df["hand"]) == {"allegro", "barrett"}
