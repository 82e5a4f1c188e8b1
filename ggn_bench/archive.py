"""A results run as one file: pack a run to commit it, unpack it to resume or report it.

A run folder keeps one Parquet file per (hand, object) chunk so that a killed run loses nothing
(``store.py``); each holds about 20 trials and is mostly per-file overhead (about 24 KB). A
report that takes several sessions to compute must be committed between them, so the archive
keeps every trial of a run in one Parquet file (metrics sidecars merged into the rows, the run's
``meta.json`` in the file's metadata): about 0.3 KB per trial.

Unpacking writes the chunks back through the store, so an unpacked run is an ordinary run:
``ggn-bench run`` resumes it and ``report`` reads it. Packing into an archive that holds pairs the
run lacks is refused, so a pack never drops committed trials.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write
from ggn_bench.store import TRIAL_SCHEMA, load_meta, meta_from_json, open_run, read_chunks, slug

ARCHIVE_FORMAT = "ggn-bench-run-archive"
ARCHIVE_VERSION = "1"
SUFFIX = ".run.parquet"
_FORMAT_KEY, _VERSION_KEY, _META_KEY = b"ggn_bench.format", b"ggn_bench.format_version", b"ggn_bench.run_meta"
_PAIR = ["hand", "object"]


@dataclass(frozen=True)
class Packed:
    archive: Path
    run_id: str
    pairs: int
    trials: int
    bytes: int


@dataclass(frozen=True)
class Unpacked:
    run_dir: Path
    written: int  # pairs written from the archive
    kept: int  # pairs the run already held (left as they were)


def archive_path(folder: Path, run_id: str) -> Path:
    return Path(folder) / f"{run_id}{SUFFIX}"


def pack_run(run_dir: Path, dest: Path) -> Packed:
    """Write every trial of ``run_dir`` to the archive ``dest`` (atomically)."""
    meta = load_meta(run_dir)
    rows = read_chunks(run_dir, meta.protocol_hash)
    rows = rows.sort_values([*_PAIR, "grasp_index"], kind="stable", ignore_index=True)
    dest = Path(dest)
    if dest.exists():
        old_meta, old_rows = read_archive(dest)
        if old_meta.run_id != meta.run_id:
            raise GGNError(f"{dest}: holds run {old_meta.run_id}, not {meta.run_id}; pack to another file")
        missing = _pairs(old_rows) - _pairs(rows)
        if missing:
            raise GGNError(f"{dest}: holds {len(missing)} (hand, object) pairs that {run_dir} lacks "
                           f"(e.g. {'/'.join(sorted(missing)[0])}); unpack it into the run first "
                           f"(`ggn-bench unpack {dest} --to {Path(run_dir).parent}`), then pack")
    metadata = {_FORMAT_KEY: ARCHIVE_FORMAT.encode(), _VERSION_KEY: ARCHIVE_VERSION.encode(),
                _META_KEY: json.dumps(dataclasses.asdict(meta), sort_keys=True).encode()}
    table = pa.Table.from_pandas(rows[TRIAL_SCHEMA.names], schema=TRIAL_SCHEMA, preserve_index=False)
    sink = pa.BufferOutputStream()
    pq.write_table(table.replace_schema_metadata(metadata), sink, compression="zstd", compression_level=15)
    data = sink.getvalue().to_pybytes()
    atomic_write(dest, data)
    return Packed(dest, meta.run_id, len(_pairs(rows)), len(rows), len(data))


def read_archive(archive: Path):
    """(RunMeta, rows) of an archive; anything that is not one is an error naming the file."""
    archive = Path(archive)
    try:
        table = pq.read_table(archive)
    except FileNotFoundError:
        raise GGNError(f"{archive}: no such run archive") from None
    except Exception as exc:  # pyarrow raises several types for damaged files
        raise GGNError(f"{archive}: unreadable run archive ({exc})") from None
    metadata = table.schema.metadata or {}
    if metadata.get(_FORMAT_KEY) != ARCHIVE_FORMAT.encode():
        raise GGNError(f"{archive}: not a ggn-bench run archive (write one with `ggn-bench pack`)")
    if metadata.get(_VERSION_KEY) != ARCHIVE_VERSION.encode():
        raise GGNError(f"{archive}: run archive version {metadata.get(_VERSION_KEY, b'?').decode(errors='replace')}, "
                       f"this ggn-bench reads version {ARCHIVE_VERSION}")
    meta = meta_from_json(metadata.get(_META_KEY, b""), f"{archive} (its run metadata)")
    try:
        rows = table.select(TRIAL_SCHEMA.names).cast(TRIAL_SCHEMA).to_pandas()
    except (KeyError, ValueError, pa.ArrowInvalid, pa.ArrowNotImplementedError) as exc:
        raise GGNError(f"{archive}: its rows do not have the trial columns ({exc})") from None
    _check_rows(archive, rows, meta)
    return meta, rows


def _check_rows(archive: Path, rows: pd.DataFrame, meta) -> None:
    """Rows of another run, protocol or a pair without a usable file name would land in the wrong
    place (or outside the run's chunks) when unpacked."""
    for col, want in (("run_id", meta.run_id), ("protocol_hash", meta.protocol_hash)):
        other = sorted(set(rows[col].astype(str)) - {want})
        if other:
            raise GGNError(f"{archive}: rows of {col} {other[0]} in an archive of {col} {want}")
    for col in _PAIR:
        bad = [v for v in rows[col].unique() if v is None or slug(str(v)) in ("", ".", "..")]
        if bad:
            raise GGNError(f"{archive}: a row's {col} is {bad[0]!r}, which names no chunk")


def unpack_archive(archive: Path, root: Path) -> Unpacked:
    """Write the archive's run under ``root`` (``root/<run_id>``), adding the pairs it lacks."""
    meta, rows = read_archive(archive)
    written = kept = 0
    with open_run(Path(root), meta, lock=True) as run:
        for (hand, obj), chunk in rows.groupby(_PAIR, sort=True):
            if run.has_chunk(hand, obj):
                kept += 1
                continue
            run.write_chunk(hand, obj, chunk.reset_index(drop=True))
            written += 1
        return Unpacked(run.path, written, kept)


def _pairs(rows: pd.DataFrame) -> set[tuple[str, str]]:
    return set(zip(rows["hand"].astype(str), rows["object"].astype(str)))
