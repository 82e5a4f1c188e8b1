"""ResultsStore: one Parquet row per trial under ``results/<run_id>/``, append-only, resumable.

A run is identified by everything that changes what a trial means (method, its version and
options, protocol, seed, grasps per pair), not by which hands and objects were asked for, so
``run --hand allegro`` and a later ``run --hand shadow`` fill the same run. Trials are written
per (hand, object) chunk, atomically (temporary file + rename): a killed run loses at most
the chunks in flight, and a rerun skips every chunk already on disk, so no row is duplicated.

Layout::

    results/<run_id>/meta.json                       RunMeta (written once, checked on reopen)
    results/<run_id>/chunks/<hand>/<object>.parquet  one chunk = all trials of a (hand, object)
    results/<run_id>/metrics/<hand>/<object>.parquet grasp metrics added later (``ggn-bench metrics``)

The grasp-quality metrics (``METRIC_COLUMNS``, docs/metrics.md) are columns of every row of a
new run. A run made before them gets them from ``ggn-bench metrics``, which writes a *metrics
sidecar* per chunk beside the chunks (never touching a chunk); reading a run fills a row's
missing metrics from its sidecar, matched by grasp index.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write, lock_folder, stale_temporaries

SCHEMA_VERSION = 1
DEFAULT_PRESET = "fast"  # the object processing preset of ``run`` when none is given
# A storage fact, not a choice (the backends and the default are sim/backends.py's): every run
# and row made before the simulator was recorded ran in SAPIEN, reads back as it, and a run on it
# keeps the identity it had then
UNRECORDED_SIM_BACKEND = "sapien"

# One row per trial. Columns a report may rely on.
TRIAL_SCHEMA = pa.schema(
    [
        ("run_id", pa.string()),
        ("method", pa.string()),
        ("hand", pa.string()),
        ("hand_hash", pa.string()),
        ("object", pa.string()),
        ("object_hash", pa.string()),
        ("protocol_hash", pa.string()),
        ("seed", pa.int64()),
        ("grasp_index", pa.int64()),
        ("palm_pose", pa.list_(pa.float64())),  # 7: xyz + wxyz, palm frame in the object frame
        ("q", pa.list_(pa.float64())),  # actuated joints, radians, hand order
        ("seconds_per_grasp", pa.float64()),  # generation wall time / n, measured by the runner
        ("success", pa.bool_()),  # protocol success (final displacement <= threshold)
        ("final_displacement_m", pa.float64()),
        ("squeeze_displacement_m", pa.float64()),
        ("penetration_mm", pa.float64()),  # max depth of hand surface points in the object, at the given grasp
        ("contact_links", pa.int64()),  # hand links touching the object after the squeeze
        ("sim_seconds", pa.float64()),
        ("failure", pa.string()),  # null when the trial ran; else why it could not (generator error, NaN, ...)
        ("sim_backend", pa.string()),  # sim.backends.SIM_BACKENDS; chunks written before it read as "sapien"
        # the exact early exit ended the trial after this many simulator steps (null: every step ran)
        ("stopped_at_step", pa.int64()),
        # grasp-quality metrics of the grasp as generated (docs/metrics.md); null in chunks made
        # before them, where a metrics sidecar may hold them (see the module docstring)
        ("q1", pa.float64()),  # Ferrari-Canny epsilon of the contact wrenches, dimensionless
        ("dfc", pa.float64()),  # DFC energy: norm of the summed unit normal wrenches
        ("qp_residual", pa.float64()),  # least net wrench of forces in the cones, per unit normal force
        ("contact_count", pa.int64()),  # hand links within 2 mm of the object's surface
        ("contact_distance_mm", pa.float64()),  # mean over fingers of the closest distance, capped at 10 mm
        ("self_penetration_mm", pa.float64()),  # deepest hand link inside another
        ("metrics_version", pa.int64()),  # definitions they were computed with (null: no metrics)
    ]
)
METRIC_COLUMNS = ("q1", "dfc", "qp_residual", "contact_count", "contact_distance_mm", "self_penetration_mm",
                  "metrics_version")
# a metrics sidecar: the metric columns of a chunk's rows, by grasp index
METRICS_SCHEMA = pa.schema([TRIAL_SCHEMA.field("grasp_index"), *(TRIAL_SCHEMA.field(c) for c in METRIC_COLUMNS)])


@dataclass(frozen=True)
class RunMeta:
    """What a run is; hashed into its id. Provenance fields are recorded but not hashed."""

    method: str
    method_version: str
    options: dict[str, Any]
    protocol: dict[str, Any]
    protocol_hash: str
    seed: int
    grasps: int
    # provenance
    created: str = ""
    packages: dict[str, str] = field(default_factory=dict)
    git_commit: str = ""
    machine: dict[str, Any] = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION
    # what the hands and objects were built from; part of the identity when not the default,
    # so a run never mixes chunks of two presets or two hand sources (runs made before these
    # were recorded read back as the defaults, and keep their ids)
    object_preset: str = DEFAULT_PRESET
    object_scale: float | None = None  # --scale of mesh-file objects
    hand_source: str | None = None  # the --hand-source folder as given
    hand_source_digest: str | None = None  # content hash of its URDFs (see hand_source_digest)
    # every option's value as the method ran it: --opt values over the factory's defaults
    # (provenance, not hashed; empty for runs made before it was recorded)
    resolved_options: dict[str, Any] = field(default_factory=dict)
    # the simulator (sim.backends.SIM_BACKENDS): part of the identity when not SAPIEN, so a run
    # made before it was recorded keeps its id and reads as SAPIEN
    sim_backend: str = UNRECORDED_SIM_BACKEND

    def identity(self) -> dict[str, Any]:
        ident = {
            "method": self.method, "method_version": self.method_version,
            "options": self.options, "protocol_hash": self.protocol_hash,
            "seed": self.seed, "grasps": self.grasps, "schema_version": self.schema_version,
        }
        if self.object_preset != DEFAULT_PRESET:
            ident["object_preset"] = self.object_preset
        if self.object_scale is not None:
            ident["object_scale"] = self.object_scale
        if self.sim_backend != UNRECORDED_SIM_BACKEND:
            ident["sim_backend"] = self.sim_backend
        if self.hand_source_digest is not None:
            ident["hand_source"] = self.hand_source_digest
        return ident

    @property
    def run_id(self) -> str:
        digest = hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()[:8]
        return f"{slug(self.method)}-s{self.seed}-n{self.grasps}-{digest}"


def slug(text: str) -> str:
    """A file-name-safe version of a hand or object name (object names may contain '/')."""
    return re.sub(r"[^A-Za-z0-9_.+-]+", "~", text)


class Run:
    """An open run folder. A writer holds its lock (see :func:`open_run`) until :meth:`close`."""

    def __init__(self, path: Path, meta: RunMeta) -> None:
        self.path = Path(path)
        self.meta = meta
        self._lock_fd: int | None = None
        self.removed_temporaries: list[Path] = []  # left by a writer killed mid-write

    # ---- the writer's lock -------------------------------------------------------------------
    def lock(self) -> None:
        """Take the run's writer lock (:func:`~ggn_bench.fileio.lock_folder`), or fail naming the
        process that holds it. Holding it, stale temporaries are removed."""
        self._lock_fd = lock_folder(self.path, "another ggn-bench run (pid {pid}) is writing to this run; "
                                               "wait for it to finish (or stop it), then rerun to resume")
        for tmp in stale_temporaries(self.path):
            tmp.unlink(missing_ok=True)
            self.removed_temporaries.append(tmp)

    def close(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # releases the flock
            self._lock_fd = None

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def set_aside_damaged(self, hand: str, obj: str) -> Path | None:
        """If the (hand, object) chunk exists but cannot be read, rename it aside and return
        the new name (the pair is then redone; the damaged bytes are kept for inspection)."""
        path = self.chunk_path(hand, obj)
        if not path.is_file():
            return None
        try:
            pq.read_metadata(path)
            return None
        except Exception:  # pyarrow raises several types for damaged files
            aside = path.with_name(f"{path.name}.damaged")
            k = 1
            while aside.exists():
                k += 1
                aside = path.with_name(f"{path.name}.damaged{k}")
            os.replace(path, aside)
            return aside

    @property
    def run_id(self) -> str:
        return self.path.name

    def chunk_path(self, hand: str, obj: str) -> Path:
        return self.path / "chunks" / slug(hand) / f"{slug(obj)}.parquet"

    def has_chunk(self, hand: str, obj: str) -> bool:
        return self.chunk_path(hand, obj).is_file()

    def write_chunk(self, hand: str, obj: str, rows: pd.DataFrame) -> Path:
        """Write all trials of one (hand, object) atomically; refuses to overwrite."""
        path = self.chunk_path(hand, obj)
        if path.exists():
            raise GGNError(f"{path}: chunk already written; results are append-only")
        table = pa.Table.from_pandas(rows[TRIAL_SCHEMA.names], schema=TRIAL_SCHEMA, preserve_index=False)
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink, compression="zstd")
        atomic_write(path, sink.getvalue().to_pybytes())
        return path

    def metrics_path(self, hand: str, obj: str) -> Path:
        """The metrics sidecar of a (hand, object) chunk."""
        return sidecar_path(self.chunk_path(hand, obj))

    def write_metrics(self, hand: str, obj: str, rows: pd.DataFrame) -> Path:
        """Write (or replace) the metrics sidecar of one chunk atomically: the chunk is untouched,
        and a killed writer leaves the old sidecar or none, never half of one."""
        table = pa.Table.from_pandas(rows[METRICS_SCHEMA.names], schema=METRICS_SCHEMA, preserve_index=False)
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink, compression="zstd")
        path = self.metrics_path(hand, obj)
        atomic_write(path, sink.getvalue().to_pybytes())
        return path

    def read(self) -> pd.DataFrame:
        return read_chunks(self.path, self.meta.protocol_hash)


def open_run(root: Path, meta: RunMeta, lock: bool = False) -> Run:
    """Create ``root/<run_id>`` or reopen it (checking that it is the same run).

    ``lock=True`` (a writer) takes the run's lock first: two processes never write one run."""
    path = Path(root) / meta.run_id
    meta_file = path / "meta.json"
    run = Run(path, meta)
    if lock:
        run.lock()
    try:
        if meta_file.is_file():
            old = load_meta(path)
            if old.identity() != meta.identity():
                raise GGNError(f"{meta_file}: exists with a different configuration")
            run.meta = old
            return run
        atomic_write(meta_file, json.dumps(dataclasses.asdict(meta), indent=2, sort_keys=True).encode())
    except BaseException:
        run.close()
        raise
    return run


def hand_source_digest(folder: Path) -> str:
    """A content hash of the URDFs (and spec files) under a ``--hand-source`` folder: the same
    reference hands at another path give the same run, edited ones another."""
    h = hashlib.sha256()
    folder = Path(folder)
    for f in sorted(p for p in folder.rglob("*") if p.suffix in (".urdf", ".yaml") and p.is_file()):
        h.update(str(f.relative_to(folder)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:12]


# meta.json field -> the JSON types it may hold (a field not listed here is refused by RunMeta)
_META_TYPES: dict[str, tuple[type, ...]] = {
    **dict.fromkeys(("options", "protocol", "packages", "machine", "resolved_options"), (dict,)),
    **dict.fromkeys(("method", "method_version", "protocol_hash", "created", "git_commit",
                     "object_preset", "sim_backend"), (str,)),
    **dict.fromkeys(("seed", "grasps", "schema_version"), (int,)),
    **dict.fromkeys(("hand_source", "hand_source_digest"), (str, type(None))),
    "object_scale": (float, int, type(None)),
}
_JSON_NAMES = {dict: "an object", str: "a string", int: "an integer", float: "a number", type(None): "null"}


def load_meta(run_dir: Path) -> RunMeta:
    """A run's ``meta.json``; a foreign or damaged one is an error naming the file (and field)."""
    meta_file = Path(run_dir) / "meta.json"
    try:
        data = meta_file.read_bytes()
    except FileNotFoundError:
        raise GGNError(f"{run_dir}: not a results run (no meta.json)") from None
    return meta_from_json(data, meta_file)


def meta_from_json(data: bytes, source: Path | str) -> RunMeta:
    """The RunMeta in ``data`` (a meta.json's bytes); a damaged one is an error naming ``source``."""
    try:
        d = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise GGNError(f"{source}: unreadable run metadata (not UTF-8 text, byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise GGNError(f"{source}: unreadable run metadata ({exc})") from None
    if not isinstance(d, dict):
        raise GGNError(f"{source}: unreadable run metadata (a JSON object is expected, got {type(d).__name__})")
    _check_meta_types(source, d)
    try:
        return RunMeta(**d)
    except TypeError as exc:
        raise GGNError(f"{source}: unreadable run metadata ({exc})") from None


def _check_meta_types(meta_file: Path | str, d: dict[str, Any]) -> None:
    """Refuse a field of the wrong JSON type (``options`` a list, ``seed`` a string): it would
    fail later, far from the file, or silently change what the run means."""
    for key, types in _META_TYPES.items():
        value = d.get(key)
        if key in d and (not isinstance(value, types) or isinstance(value, bool)):  # JSON true is no number
            want = " or ".join(_JSON_NAMES[t] for t in types if not (t is int and float in types))
            raise GGNError(f"{meta_file}: field '{key}' must be {want}, got {type(value).__name__} {value!r:.40}")


def read_chunks(run_dir: Path, protocol_hash: str | None = None) -> pd.DataFrame:
    """All trial rows of a run; a damaged chunk is an error naming the file.

    Every row says which protocol judged it; a chunk whose rows name another protocol than the
    run's (``protocol_hash``, by default read from its meta.json) is an error naming the chunk,
    so rows of two protocols never pass as one run. Rows without grasp metrics take them from
    the chunk's metrics sidecar, where ``ggn-bench metrics`` wrote one."""
    if protocol_hash is None and (Path(run_dir) / "meta.json").is_file():
        protocol_hash = load_meta(run_dir).protocol_hash
    frames = []
    for f in chunk_files(run_dir):
        frames.append(read_chunk(f))
        _check_pair(f, frames[-1])
        if protocol_hash is not None:
            _check_protocol(f, frames[-1], protocol_hash)
        frames[-1] = with_sidecar_metrics(f, frames[-1])
    if not frames:
        return TRIAL_SCHEMA.empty_table().to_pandas()
    df = pd.concat(frames, ignore_index=True)
    df["sim_backend"] = df["sim_backend"].fillna(UNRECORDED_SIM_BACKEND)  # chunks from before it was recorded
    return df


def chunk_files(run_dir: Path) -> list[Path]:
    """The run's chunk files, sorted (hand folder, then object)."""
    return sorted((Path(run_dir) / "chunks").glob("*/*.parquet"))


def read_chunk(chunk: Path) -> pd.DataFrame:
    """One chunk's rows as stored (no sidecar); a damaged chunk is an error naming the file."""
    try:
        return pq.read_table(chunk, schema=TRIAL_SCHEMA).to_pandas()
    except Exception as exc:  # pyarrow raises several types for damaged files
        raise GGNError(f"{chunk}: unreadable results chunk ({exc}); delete it and rerun to redo it") from None


def sidecar_path(chunk: Path) -> Path:
    """``<run>/metrics/<hand>/<object>.parquet`` of ``<run>/chunks/<hand>/<object>.parquet``."""
    chunk = Path(chunk)
    return chunk.parents[2] / "metrics" / chunk.parent.name / chunk.name


def read_sidecar(chunk: Path) -> pd.DataFrame | None:
    """The metrics sidecar of a chunk (None when there is none); a damaged one is an error
    naming it, since the run's metrics would silently go missing."""
    path = sidecar_path(chunk)
    if not path.is_file():
        return None
    try:
        return pq.read_table(path, schema=METRICS_SCHEMA).to_pandas()
    except Exception as exc:  # pyarrow raises several types for damaged files
        raise GGNError(f"{path}: unreadable metrics sidecar ({exc}); delete it and run `ggn-bench metrics` "
                       f"on the run to redo it") from None


def with_sidecar_metrics(chunk: Path, rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` of ``chunk`` with the metrics its sidecar holds for rows that have none."""
    side = read_sidecar(chunk)
    if side is None:
        return rows
    if sorted(side["grasp_index"]) != sorted(rows["grasp_index"]):
        raise GGNError(f"{sidecar_path(chunk)}: its grasp indices do not match {chunk}; delete it and run "
                       f"`ggn-bench metrics` on the run to redo it")
    need = rows["metrics_version"].isna().to_numpy()
    if not need.any():
        return rows
    filled = side.set_index("grasp_index").loc[rows["grasp_index"]]
    out = rows.copy()
    for col in METRIC_COLUMNS:
        out[col] = out[col].where(~need, filled[col].to_numpy())
    return out


def _check_pair(chunk: Path, rows: pd.DataFrame) -> None:
    """A chunk holds the trials of the (hand, object) its path names, and only those: rows
    edited or copied into another chunk would otherwise count under the wrong pair."""
    names = {(slug(str(h)), slug(str(o))) for h, o in zip(rows["hand"], rows["object"])}
    if names - {(chunk.parent.name, chunk.stem)}:
        found = ", ".join(f"{h}/{o}" for h, o in sorted(
            {(str(h), str(o)) for h, o in zip(rows["hand"], rows["object"])}))
        raise GGNError(f"{chunk}: its rows are trials of {found}, not of the pair its path names "
                       f"({chunk.parent.name}/{chunk.stem}); the chunk was edited or moved: delete it and rerun")


def _check_protocol(chunk: Path, rows: pd.DataFrame, protocol_hash: str) -> None:
    other = sorted(set(rows["protocol_hash"].dropna().astype(str)) - {protocol_hash})
    if other:
        raise GGNError(f"{chunk}: rows of protocol {', '.join(other)} in a run of protocol {protocol_hash} "
                       f"(meta.json); a run holds trials of one protocol: move the chunk to its own run")


def find_runs(paths: Sequence[Path], skip: Sequence[Path] = ()) -> list[Path]:
    """The run folders under ``paths`` at any depth, in argument order and then sorted, each
    once; runs under a folder of ``skip`` are left out.

    A run folder is recognised by its ``meta.json``, and the search stops there (a run's
    ``chunks/`` are never walked). Hidden folders below the given ones (``.cache``) are skipped;
    a hidden folder given by name (``.ci-results``) is read. A path that does not exist is an
    error naming it; a folder without runs adds none (the caller decides whether that is one)."""
    found: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise GGNError(f"{p}: no such results folder")
        found += _runs_under(p)
    skipped = [Path(s).resolve() for s in skip]
    unique: dict[Path, Path] = {}
    for run in found:
        if not any(run.resolve().is_relative_to(s) for s in skipped):
            unique.setdefault(run.resolve(), run)
    return list(unique.values())


def _runs_under(root: Path) -> list[Path]:
    if (root / "meta.json").is_file():
        return [root]
    runs = []
    for folder, dirs, files in os.walk(root):
        if "meta.json" in files and Path(folder) != root:
            runs.append(Path(folder))
            dirs[:] = []  # a run's chunks hold no runs
            continue
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
    return sorted(runs)


def find_run(path: Path) -> Path:
    """The one run folder at ``path`` (a run itself, or a folder holding exactly one run)."""
    runs = find_runs([path])
    if len(runs) != 1:
        raise GGNError(f"{path}: give one run folder (it holds {len(runs)} runs)")
    return runs[0]


def load_results(paths: list[Path]) -> tuple[pd.DataFrame, dict[str, RunMeta]]:
    """Rows and metadata of every run under ``paths`` (what ``report`` and ``check`` read)."""
    runs = find_runs(paths)
    metas = {r.name: load_meta(r) for r in runs}
    frames = [read_chunks(r, metas[r.name].protocol_hash) for r in runs]
    df = pd.concat(frames, ignore_index=True) if frames else TRIAL_SCHEMA.empty_table().to_pandas()
    return df, metas
