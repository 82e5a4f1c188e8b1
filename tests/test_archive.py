"""Run archives (``ggn-bench pack`` / ``unpack``): a run survives the round trip row for row (its
metrics sidecars included), unpacking resumes a run without touching its chunks, packing never
drops committed pairs, and a damaged or hostile archive is refused naming the file, before
anything is written."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ggn_bench.archive import archive_path, pack_run, read_archive, unpack_archive
from ggn_bench.errors import GGNError
from ggn_bench.store import METRICS_SCHEMA, find_run, load_meta, open_run, read_chunks
from tests.clirun import cli
from tests.report.test_report import make_run

PAIRS = {("allegro", "proc40/obj0"): (3, 5), ("allegro", "gso/Mug~1"): (1, 5), ("shadow", "proc40/obj0"): (0, 4)}


def sorted_rows(run_dir: Path) -> pd.DataFrame:
    return read_chunks(run_dir).sort_values(["hand", "object", "grasp_index"], ignore_index=True)


@pytest.fixture
def run(tmp_path: Path) -> Path:
    """A run of three pairs; one chunk has its grasp metrics in a sidecar, as `ggn-bench metrics` leaves them."""
    path = make_run(tmp_path / "runs", PAIRS)
    opened = open_run(tmp_path / "runs", load_meta(path))
    side = pd.DataFrame({"grasp_index": range(4), "q1": 0.25, "dfc": 0.5, "qp_residual": 0.1, "contact_count": 3,
                         "contact_distance_mm": 1.5, "self_penetration_mm": 0.0, "metrics_version": 1})
    opened.write_metrics("shadow", "proc40/obj0", side[METRICS_SCHEMA.names])
    return path


def test_a_run_survives_the_round_trip_row_for_row(tmp_path: Path, run: Path) -> None:
    packed = pack_run(run, archive_path(tmp_path / "packs", run.name))
    assert packed.archive.name == f"{run.name}.run.parquet" and (packed.pairs, packed.trials) == (3, 14)
    done = unpack_archive(packed.archive, tmp_path / "restored")
    assert (done.written, done.kept) == (3, 0) and done.run_dir.name == run.name
    assert load_meta(done.run_dir) == load_meta(run)
    restored = sorted_rows(done.run_dir)
    pd.testing.assert_frame_equal(restored, sorted_rows(run))
    assert (restored[restored["hand"] == "shadow"]["q1"] == 0.25).all()  # the sidecar's metrics came along


def test_unpacking_into_a_run_adds_only_the_pairs_it_lacks(tmp_path: Path, run: Path) -> None:
    archive = pack_run(run, tmp_path / "a.run.parquet").archive
    partial = make_run(tmp_path / "local", {("allegro", "proc40/obj0"): (3, 5)})
    assert partial.name == run.name  # same configuration, same run
    chunk = next((partial / "chunks").rglob("*.parquet"))
    before = chunk.read_bytes()
    done = unpack_archive(archive, tmp_path / "local")
    assert (done.written, done.kept) == (2, 1) and chunk.read_bytes() == before
    assert len(read_chunks(partial)) == 14


def test_packing_never_drops_pairs_the_archive_holds(tmp_path: Path, run: Path) -> None:
    dest = tmp_path / "a.run.parquet"
    pack_run(run, dest)
    committed = dest.read_bytes()
    smaller = make_run(tmp_path / "other", {("allegro", "proc40/obj0"): (3, 5)})
    want = r"a\.run\.parquet: holds 2 \(hand, object\) pairs that .* lacks.*ggn-bench unpack"
    with pytest.raises(GGNError, match=want):
        pack_run(smaller, dest)
    assert dest.read_bytes() == committed
    unpack_archive(dest, tmp_path / "other")  # the way the error says: unpack, then pack the whole run
    assert pack_run(smaller, dest).pairs == 3
    other_run = make_run(tmp_path / "seed1", PAIRS, seed=1)
    with pytest.raises(GGNError, match="holds run .* not "):
        pack_run(other_run, dest)


def write_archive(path: Path, rows: pd.DataFrame, metadata: dict[bytes, bytes]) -> Path:
    table = pa.Table.from_pandas(rows, preserve_index=False)
    pq.write_table(table.replace_schema_metadata(metadata), path)
    return path


@pytest.mark.parametrize("damage", ["garbage", "plain parquet", "version", "meta", "run id", "hand", "columns"])
def test_a_damaged_or_hostile_archive_is_refused_naming_it(tmp_path: Path, run: Path, damage: str) -> None:
    good = pack_run(run, tmp_path / "good.run.parquet").archive
    table = pq.read_table(good)
    metadata, rows = dict(table.schema.metadata), table.to_pandas()
    bad = tmp_path / "bad.run.parquet"
    if damage == "garbage":
        bad.write_bytes(b"PAR1 not really")
        want = "unreadable run archive"
    elif damage == "plain parquet":
        write_archive(bad, rows, {})
        want = "not a ggn-bench run archive"
    elif damage == "version":
        write_archive(bad, rows, {**metadata, b"ggn_bench.format_version": b"9"})
        want = "run archive version 9"
    elif damage == "meta":
        meta = json.loads(metadata[b"ggn_bench.run_meta"])
        write_archive(bad, rows, {**metadata, b"ggn_bench.run_meta": json.dumps({**meta, "seed": "0"}).encode()})
        want = "field 'seed' must be an integer"
    elif damage == "run id":
        write_archive(bad, rows.assign(run_id="ggn-s9-n5-00000000"), metadata)
        want = "rows of run_id ggn-s9-n5-00000000"
    elif damage == "hand":  # would write outside the run's chunks/
        write_archive(bad, rows.assign(hand=".."), metadata)
        want = "a row's hand is '..', which names no chunk"
    else:
        write_archive(bad, rows.drop(columns=["success"]), metadata)
        want = "do not have the trial columns"
    with pytest.raises(GGNError, match=f"bad.run.parquet.*{want}"):
        read_archive(bad)
    with pytest.raises(GGNError, match="bad.run.parquet"):
        unpack_archive(bad, tmp_path / "restored")
    assert not (tmp_path / "restored").exists()


def test_the_commands(capsys, tmp_path: Path, run: Path) -> None:
    code, out, err = cli(capsys, "pack", str(tmp_path / "runs"), "--to", str(tmp_path / "packs"))
    assert code == 0, err
    assert f"{run.name}.run.parquet\t3 pairs\t14 trials" in out
    code, out, err = cli(capsys, "unpack", str(tmp_path / "packs"), "--to", str(tmp_path / "restored"))
    assert code == 0, err
    assert "3 pairs written\t0 already there" in out
    pd.testing.assert_frame_equal(sorted_rows(find_run(tmp_path / "restored")), sorted_rows(run))
    (tmp_path / "empty").mkdir()
    code, _, err = cli(capsys, "unpack", str(tmp_path / "empty"), "--to", str(tmp_path / "x"))
    assert code != 0 and "no run archives" in err
    code, _, err = cli(capsys, "pack", str(tmp_path / "empty"), "--to", str(tmp_path / "x"))
    assert code != 0 and "no results runs" in err
