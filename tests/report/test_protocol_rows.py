"""Issue 38: rows prove their protocol, and a run's meta.json that is not what the store wrote
(another encoding, a field of the wrong type) is one line naming the file."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ggn_bench.errors import GGNError
from ggn_bench.store import TRIAL_SCHEMA, load_meta, load_results, read_chunks
from tests.clirun import cli
from tests.report.test_report import FIVE, make_run, per_object

REFERENCE = Path(__file__).resolve().parents[2] / "results" / "reference"


def allegro(*ks: int) -> dict:
    """allegro on the first ``len(ks)`` objects, ``ks[i]`` of 10 trials successful."""
    return per_object("allegro", list(ks), objects=FIVE[:len(ks)])



def one_line(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.startswith("error:")]  # after "report of N runs"
    assert len(lines) == 1, err
    text = lines[0]
    for n in needles:
        assert n in text, (n, err)


def set_rows_protocol(chunk: Path, protocol_hash: str) -> None:
    table = pq.read_table(chunk, schema=TRIAL_SCHEMA)
    column = pa.array([protocol_hash] * table.num_rows, pa.string())
    pq.write_table(table.set_column(TRIAL_SCHEMA.get_field_index("protocol_hash"), "protocol_hash", column), chunk)


def set_run_protocol(run: Path, protocol_hash: str) -> None:
    """The run (meta.json and every row) as if judged by another protocol."""
    meta = json.loads((run / "meta.json").read_text())
    meta["protocol_hash"] = protocol_hash
    (run / "meta.json").write_text(json.dumps(meta))
    for chunk in (run / "chunks").glob("*/*.parquet"):
        set_rows_protocol(chunk, protocol_hash)


def test_a_chunk_of_another_protocol_is_an_error_naming_it(tmp_path, capsys):
    run = make_run(tmp_path / "cur", allegro(8, 7))
    ref = make_run(tmp_path / "ref", allegro(8, 7))
    chunk = sorted((run / "chunks").glob("*/*.parquet"))[1]
    set_rows_protocol(chunk, "p9")

    for read in (lambda: read_chunks(run), lambda: load_results([run])):
        with pytest.raises(GGNError) as exc:
            read()
        assert str(exc.value).startswith(f"{chunk}: ") and "p9" in str(exc.value) and "p0" in str(exc.value)
    one_line(*cli(capsys, "report", str(run), "--format", "md")[::2], str(chunk), "protocol p9")
    one_line(*cli(capsys, "check", str(run), "--against", str(ref))[::2], str(chunk), "protocol p9")
    # verify reads the sample through the same reader (its meta.json's protocol does not hash
    # to p0 here, which it checks first, so the reader is checked directly above)


def test_rows_of_the_run_protocol_read_as_before(tmp_path):
    run = make_run(tmp_path, allegro(8, 7))
    assert len(read_chunks(run)) == 20 and set(read_chunks(run)["protocol_hash"]) == {"p0"}


def test_the_report_says_which_protocol_each_table_uses_when_they_differ(tmp_path, capsys):
    make_run(tmp_path, allegro(8, 7), method="ggn")
    other = make_run(tmp_path, allegro(5, 6), method="heuristic")
    code, same, err = cli(capsys, "report", str(tmp_path), "--format", "md")
    assert code == 0, err
    assert "protocol hash per run" not in same

    set_run_protocol(other, "p1")
    code, out, err = cli(capsys, "report", str(tmp_path), "--format", "md")
    assert code == 0, err
    sections = out.split("### ")[1:]
    assert sections and all("protocol hash per run" in s for s in sections)
    first = sections[0]  # success per hand: both runs are rows
    assert "ggn: p0" in first and "heuristic: p1" in first
    per_obj = next(s for s in sections if s.startswith("Per-object success: heuristic"))
    assert "heuristic: p1" in per_obj and "ggn: p0" not in per_obj


def test_the_committed_reference_runs_still_report(capsys):
    code, out, err = cli(capsys, "report", str(REFERENCE), "--format", "md")
    assert code == 0, err
    assert "### Success rate per hand" in out and "protocol hash per run" not in out


@pytest.mark.parametrize("field, value, needle", [
    ("options", [1, 2], "field 'options' must be an object, got list"),
    ("seed", "zero", "field 'seed' must be an integer, got str"),
    ("grasps", True, "field 'grasps' must be an integer, got bool"),
    ("protocol_hash", 7, "field 'protocol_hash' must be a string, got int"),
    ("object_scale", "big", "field 'object_scale' must be a number or null, got str"),
])
def test_a_meta_field_of_the_wrong_type_is_one_line_naming_file_and_field(tmp_path, capsys, field, value, needle):
    run = make_run(tmp_path, allegro(8))
    meta = json.loads((run / "meta.json").read_text())
    meta[field] = value
    (run / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(GGNError, match="field") as exc:
        load_meta(run)
    assert str(exc.value).startswith(f"{run / 'meta.json'}: ") and needle in str(exc.value)
    one_line(*cli(capsys, "report", str(run))[::2], str(run / "meta.json"), needle)


def test_a_meta_json_that_is_not_utf8_is_one_line(tmp_path, capsys):
    run = make_run(tmp_path, allegro(8))
    text = (run / "meta.json").read_text().replace('"method": "ggn"', '"method": "g\xe9n"')
    (run / "meta.json").write_bytes(text.encode("latin-1"))
    one_line(*cli(capsys, "report", str(run))[::2], str(run / "meta.json"), "not UTF-8")


@pytest.mark.parametrize("column, value", [("object", "/etc/passwd"), ("hand", "shadow")])
def test_a_chunk_whose_rows_name_another_pair_is_an_error_naming_it(tmp_path, capsys, column, value):
    """Rows edited (or a chunk copied under another pair's name) would count under a pair they
    are not of; every reader refuses them, naming the chunk (found by the fresh probe)."""
    run = make_run(tmp_path / "cur", allegro(8, 7))
    chunk = sorted((run / "chunks").glob("*/*.parquet"))[0]
    table = pq.read_table(chunk, schema=TRIAL_SCHEMA)
    i = TRIAL_SCHEMA.get_field_index(column)
    pq.write_table(table.set_column(i, column, pa.array([value] * table.num_rows, pa.string())), chunk)
    with pytest.raises(GGNError, match="not of the pair its path names") as exc:
        read_chunks(run)
    assert str(chunk) in str(exc.value) and value in str(exc.value)
    code, _, err = cli(capsys, "report", str(run))
    one_line(code, err, str(chunk), "edited or moved")
