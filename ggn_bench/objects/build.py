"""Building objects into the cache: one at a time, or a whole set in a process pool.

Every object of a set is resolved before any work starts, so a set whose data is missing fails
at once with the full list instead of after an hour of CoACD.
"""

from __future__ import annotations

import os
import platform
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from importlib.metadata import version
from multiprocessing import get_context
from pathlib import Path
from typing import Literal

import numpy as np

from ggn_bench.errors import GGNError, ObjectError
from ggn_bench.objects import cache, process
from ggn_bench.objects.config import ObjectDirs, config_path
from ggn_bench.objects.process import PipelineParams, ProcessedObject
from ggn_bench.objects.sources import DATASETS, MissingDataError, ObjectSource, resolve_source


@dataclass(frozen=True)
class BuildResult:
    """What happened to one object of a build."""

    name: str
    status: Literal["built", "cached", "failed"]
    seconds: float
    asset_hash: str | None = None
    cache_path: Path | None = None
    parts: int | None = None
    error: str | None = None


def _meta(
    source: ObjectSource, source_sha: str, key: str, params: PipelineParams, obj: ProcessedObject
) -> dict:
    mesh = obj.mesh
    return {
        "name": source.name,
        "asset_hash": key,
        "source": {"kind": source.kind, "location": source.location, "sha256": source_sha},
        "params": params.to_dict(),
        "mesh": {
            "vertices": len(mesh.vertices),
            "faces": len(mesh.faces),
            "watertight": bool(mesh.is_watertight),
            "extents_m": (np.round(mesh.extents, 9) + 0.0).tolist(),
            "offset_m": (np.round(obj.offset, 9) + 0.0).tolist(),  # + 0.0: no -0.0
            "volume_m3": round(float(mesh.volume), 12) if mesh.is_watertight else None,
        },
        "coacd": {"parts": len(obj.parts)},
        "mass": {
            "from": "convex_parts",
            "volume_m3": obj.mass.volume,
            "center_of_mass_m": obj.mass.center_of_mass.tolist(),
            "inertia_per_density": obj.mass.inertia_per_density.tolist(),
        },
        "versions": {p: version(p) for p in ("coacd", "trimesh", "numpy")},
    }


def _write(folder: Path, obj: ProcessedObject, meta: dict) -> None:
    cache.write_npz(
        folder / "mesh.npz",
        vertices=np.asarray(obj.mesh.vertices),
        faces=np.asarray(obj.mesh.faces),
    )
    cache.write_npz(
        folder / "parts.npz",
        vertices=np.concatenate([p.vertices for p in obj.parts]),
        faces=np.concatenate([p.faces for p in obj.parts]),
        vertex_counts=np.array([len(p.vertices) for p in obj.parts]),
        face_counts=np.array([len(p.faces) for p in obj.parts]),
    )
    pts = obj.points
    cache.write_npz(
        folder / "points.npz", points=pts.points, normals=pts.normals, curvature=pts.curvature
    )
    cache.write_json(folder / "meta.json", meta)


def check_scale(sources: Sequence[ObjectSource], params: PipelineParams) -> None:
    """A scale states the units of a user's mesh file; registered objects are in metres already.

    Scaling them (e.g. every object of ``--objects proc40,my_part.stl --scale 0.001``) would
    silently make sub-millimetre objects, so it is an error naming them.
    """
    if params.validate.scale is None:
        return
    wrong = [s.name for s in sources if s.kind != "file"]
    if wrong:
        shown = ", ".join(wrong[:5]) + (f" and {len(wrong) - 5} more" if len(wrong) > 5 else "")
        raise ObjectError(
            f"{shown}: --scale {params.validate.scale:g} applies to mesh files given by path only "
            f"(proc, GSO and CMapDataset objects are in metres already); leave --scale out for "
            f"these, or run the mesh files separately with --scale"
        )


def _built_scales(source_sha: str) -> list[tuple[float, str]]:
    """(scale, entry key) of the cache entries built from these source bytes with a --scale."""
    found = {}
    for meta in cache.entries_with_source(source_sha):
        scale = meta.get("params", {}).get("validate", {}).get("scale")
        if scale is not None:
            found.setdefault(float(scale), str(meta.get("asset_hash", "?")))
    return sorted(found.items())


def extent_message(exc: process.ExtentError, source: ObjectSource, source_sha: str) -> str:
    """The size error with the exact way to fix it for this source (one line).

    A mesh file built before with ``objects build --scale S`` is not picked up silently by an
    unscaled load: the scale is part of the object (its cache key and asset hash), so the message
    names that scale and tells the user to pass it again.
    """
    if source.kind != "file":
        return (
            f"{exc.problem}: not a hand-sized object ({source.kind} objects are in metres; "
            f"--scale is for mesh files given by path)"
        )
    path = shlex.quote(str(getattr(source, "path", source.location)))
    built = _built_scales(source_sha)
    if built:
        scale, key = built[0]
        also = (
            f" (also built with --scale {', '.join(f'{s:g}' for s, _ in built[1:])})"
            if len(built) > 1
            else ""
        )
        return (
            f"{exc.problem}; this file was built before with --scale {scale:g} (cache entry {key}"
            f"){also} and the scale is part of the object, so pass the same scale again: "
            f"`ggn-bench run ... --objects {path} --scale {scale:g}` "
            f"(Python: load_object(..., scale={scale:g}))"
        )
    if exc.suggested:
        scale, unit = exc.suggested
        return (
            f"{exc.problem}; if the file is in {unit}, state the units with --scale {scale:g}: "
            f"`ggn-bench run ... --objects {path} --scale {scale:g}`, or build it first with "
            f"`ggn-bench objects build --set {path} --scale {scale:g}` and run with the same "
            f"--scale (Python: load_object(..., scale={scale:g}))"
        )
    return (
        f"{exc.problem}; if the file is not in metres, state its units with --scale S (the factor "
        f"to metres): `ggn-bench run ... --objects {path} --scale S` or "
        f"`ggn-bench objects build --set {path} --scale S` (Python: load_object(..., scale=S))"
    )


def ensure_built(source: ObjectSource, params: PipelineParams) -> BuildResult:
    """Process one object into the cache unless an entry for its key exists already."""
    start = time.perf_counter()
    check_scale([source], params)
    data = source.read_bytes()
    source_sha = cache.source_digest(data)
    key = cache.asset_key(source_sha, params.to_dict())
    path = cache.entry_path(key)
    if cache.is_complete(path):
        return BuildResult(source.name, "cached", time.perf_counter() - start, key, path)
    try:
        with cache.new_entry(key) as tmp:
            if tmp is None:  # another process finished it while we waited for the lock
                return BuildResult(source.name, "cached", time.perf_counter() - start, key, path)
            obj = process.run(source.parse(data), source.location, params)
            _write(tmp, obj, _meta(source, source_sha, key, params, obj))
            seconds = time.perf_counter() - start
            cache.write_json(
                tmp / "build.json",
                {
                    "seconds": round(seconds, 3),
                    "created": time.time(),
                    "host": platform.node(),
                    "python": sys.version.split()[0],
                },
            )
    except process.ExtentError as exc:
        raise ObjectError(extent_message(exc, source, source_sha)) from exc
    return BuildResult(source.name, "built", seconds, key, path, len(obj.parts))


def missing_data_error(label: str, missing: Sequence[MissingDataError], total: int) -> ObjectError:
    """One line: which objects are missing, where their datasets come from, and the fallback."""
    parts = []
    for dataset, ds in DATASETS.items():
        errs = [e for e in missing if e.dataset == dataset]
        if errs:
            reason = errs[0].reason if "is set" in errs[0].reason else "not in the given directory"
            parts.append(
                f"{len(errs)} from {ds.title} ({reason}: {', '.join(e.name for e in errs)}); get it from "
                f"{ds.url} and pass {ds.option}, set {ds.env} or objects.{ds.config_key} in {config_path()}"
            )
    return ObjectError(
        f"{label}: {len(missing)} of {total} objects are not available: {'; '.join(parts)}; "
        f"or use the embedded set instead: --objects proc40"
    )


def resolve_sources(
    names: Sequence[str | ObjectSource], data: ObjectDirs | None, label: str
) -> list[ObjectSource]:
    """Sources of all names, or one error that lists every missing object."""
    sources, missing = [], []
    for name in names:
        try:
            sources.append(name if isinstance(name, ObjectSource) else resolve_source(name, data))
        except MissingDataError as exc:
            missing.append(exc)
    if missing:
        raise missing_data_error(label, missing, len(names))
    return sources


def _init_worker() -> None:
    """One thread per worker process: the pool, not the libraries, uses the cores."""
    os.environ["OMP_NUM_THREADS"] = "1"
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def _build_one(source: ObjectSource, params: PipelineParams) -> BuildResult:
    start = time.perf_counter()
    try:
        return ensure_built(source, params)
    except GGNError as exc:
        return BuildResult(source.name, "failed", time.perf_counter() - start, error=str(exc))
    except Exception as exc:  # a library crash on one object must not lose the rest of the set
        return BuildResult(
            source.name, "failed", time.perf_counter() - start, error=f"{type(exc).__name__}: {exc}"
        )


def build_objects(
    names: Sequence[str | ObjectSource],
    params: PipelineParams,
    *,
    workers: int = 1,
    data: ObjectDirs | None = None,
    label: str = "objects",
    on_result: Callable[[BuildResult], None] | None = None,
) -> list[BuildResult]:
    """Build every object (names or resolved sources); results in input order, failures not raised."""
    sources = resolve_sources(names, data, label)
    check_scale(sources, params)  # before any work, naming every object it does not apply to
    results: dict[str, BuildResult] = {}

    def record(result: BuildResult) -> None:
        results[result.name] = result
        if on_result is not None:
            on_result(result)

    if workers <= 1 or len(sources) <= 1:
        for source in sources:
            record(_build_one(source, params))
    else:
        ctx = get_context("spawn")  # fork after OpenMP started in the parent can hang
        with ProcessPoolExecutor(
            min(workers, len(sources)), mp_context=ctx, initializer=_init_worker
        ) as pool:
            futures = [pool.submit(_build_one, s, params) for s in sources]
            for future in as_completed(futures):
                record(future.result())
    return [results[s.name] for s in sources]
