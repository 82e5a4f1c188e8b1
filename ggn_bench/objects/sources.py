"""Object sources: turn an object name into the bytes of its mesh and a way to parse them.

A source's ``read_bytes()`` is exactly what the cache key hashes and ``parse()`` reads, so a
GSO object gives the same hash whether it comes from an unpacked folder or its zip archive.
Name prefixes map to resolvers in ``RESOLVERS``; procedural manifests add their own prefix.

Names: ``proc40/<shape>``, ``proc-train/<family>_<k>``, ``gso/<Name>``, ``cmap/<dataset>+<name>``
(the CMapDataset id, e.g. ``cmap/contactdb+apple``), or a path to an obj/stl/ply/glb file.
"""

from __future__ import annotations

import io
import re
import zipfile
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from ggn_bench.errors import ObjectError
from ggn_bench.objects import procedural
from ggn_bench.objects.config import CMAP_ENV, GSO_ENV, ObjectDirs
from ggn_bench.objects.manifests import manifests

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb")


@dataclass(frozen=True)
class Dataset:
    """A third-party dataset the benchmark reads but never ships."""

    title: str
    option: str
    env: str
    config_key: str
    url: str


DATASETS: dict[str, Dataset] = {
    "gso": Dataset(
        "Google Scanned Objects",
        "--gso-dir",
        GSO_ENV,
        "gso_dir",
        "https://app.gazebosim.org/GoogleResearch/fuel/collections/Scanned%20Objects%20by%20Google%20Research",
    ),
    "cmap": Dataset(
        "CMapDataset (ContactDB + YCB)",
        "--cmap-dir",
        CMAP_ENV,
        "cmap_dir",
        "https://github.com/tengyu-liu/GenDexGrasp (also in DRO-Grasp's data/data_urdf/object)",
    ),
}


class MissingDataError(ObjectError):
    """An object of a third-party dataset that is not configured or not in the given folder."""

    def __init__(self, name: str, dataset: str, reason: str) -> None:
        ds = DATASETS[dataset]
        super().__init__(
            f"{name}: {reason}; get {ds.title} from {ds.url} and pass {ds.option} or set {ds.env}"
        )
        self.name, self.dataset, self.reason = name, dataset, reason


def parse_mesh(data: bytes, file_type: str, where: str) -> trimesh.Trimesh:
    """Read mesh bytes as geometry only (materials and textures are not needed downstream)."""
    try:
        mesh = trimesh.load(
            io.BytesIO(data), file_type=file_type, force="mesh", process=False, skip_materials=True
        )
    except Exception as exc:  # trimesh raises many types for malformed files
        raise ObjectError(
            f"{where}: cannot read as a {file_type} mesh ({type(exc).__name__}: {exc})"
        ) from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ObjectError(
            f"{where}: contains no triangles (empty, or not a valid {file_type} file)"
        )
    return mesh


class ObjectSource(ABC):
    """Where one object's mesh comes from."""

    name: str
    kind: str

    @property
    @abstractmethod
    def location(self) -> str:
        """Human-readable origin, recorded in the cache metadata."""

    @abstractmethod
    def read_bytes(self) -> bytes:
        """The source bytes that identify this object's geometry."""

    @abstractmethod
    def parse(self, data: bytes) -> trimesh.Trimesh:
        """The raw mesh (units as stored, nothing cleaned) from ``read_bytes()``'s result."""

    def load(self) -> trimesh.Trimesh:
        return self.parse(self.read_bytes())


@dataclass(frozen=True)
class FileSource(ObjectSource):
    name: str
    path: Path
    kind: str = "file"

    @property
    def location(self) -> str:
        return str(self.path)

    def read_bytes(self) -> bytes:
        try:
            return self.path.read_bytes()
        except OSError as exc:
            raise ObjectError(f"{self.path}: cannot read ({exc.strerror})") from exc

    def parse(self, data: bytes) -> trimesh.Trimesh:
        return parse_mesh(data, self.path.suffix.lstrip(".").lower(), str(self.path))


@dataclass(frozen=True)
class ZipSource(ObjectSource):
    name: str
    archive: Path
    member: str
    kind: str = "gso"

    @property
    def location(self) -> str:
        return f"{self.archive}!{self.member}"

    def read_bytes(self) -> bytes:
        try:
            with zipfile.ZipFile(self.archive) as zf:
                return zf.read(self.member)
        except (OSError, zipfile.BadZipFile, KeyError) as exc:
            raise ObjectError(f"{self.location}: cannot read ({exc})") from exc

    def parse(self, data: bytes) -> trimesh.Trimesh:
        return parse_mesh(data, Path(self.member).suffix.lstrip(".").lower(), self.location)


@dataclass(frozen=True)
class ProceduralSource(ObjectSource):
    name: str
    family: str
    params: dict[str, Any] = field(hash=False)
    kind: str = "procedural"

    @property
    def location(self) -> str:
        args = ", ".join(f"{k}={v}" for k, v in self.params.items())
        return f"procedural:{self.family}({args})"

    def read_bytes(self) -> bytes:
        return procedural.mesh_bytes(procedural.generate(self.family, self.params))

    def parse(self, data: bytes) -> trimesh.Trimesh:
        header, _, body = data.partition(b"\n")
        nv, nf = (int(x) for x in header.split()[1:])
        verts = np.frombuffer(body[: nv * 24], dtype="<f8").reshape(nv, 3)
        faces = np.frombuffer(body[nv * 24 :], dtype="<i8").reshape(nf, 3)
        return trimesh.Trimesh(verts.copy(), faces.copy(), process=False)


# --- resolvers ---------------------------------------------------------------------------

Resolver = Callable[[str, str, ObjectDirs | None], ObjectSource]
"""(full name, name without the prefix, data directories) -> source."""


def _gso_dir(data: ObjectDirs | None) -> Path | None:
    return (data or ObjectDirs.discover()).gso


def _cmap_dir(data: ObjectDirs | None) -> Path | None:
    return (data or ObjectDirs.discover()).cmap


def gso_model_member(archive: Path) -> str | None:
    """The ``meshes/model.obj`` entry of a GSO archive (at its root or under one folder)."""
    try:
        with zipfile.ZipFile(archive) as zf:
            found = [
                n
                for n in zf.namelist()
                if n == "meshes/model.obj" or n.endswith("/meshes/model.obj")
            ]
    except (OSError, zipfile.BadZipFile) as exc:
        raise ObjectError(f"{archive}: not a readable zip archive ({exc})") from exc
    return min(found, key=len) if found else None


def _resolve_gso(name: str, rest: str, data: ObjectDirs | None) -> ObjectSource:
    root = _gso_dir(data)
    if root is None:
        raise MissingDataError(name, "gso", "no GSO directory is set")
    model = root / rest / "meshes" / "model.obj"
    if model.is_file():
        return FileSource(name, model, kind="gso")
    archive = root / f"{rest}.zip"
    if archive.is_file():
        member = gso_model_member(archive)
        if member is None:
            raise ObjectError(f"{archive}: has no meshes/model.obj (not a GSO archive?)")
        return ZipSource(name, archive, member)
    raise MissingDataError(
        name, "gso", f"neither {rest}/meshes/model.obj nor {rest}.zip is in {root}"
    )


def _resolve_cmap(name: str, rest: str, data: ObjectDirs | None) -> ObjectSource:
    dataset, plus, obj = rest.partition("+")
    if not plus or not dataset or not obj:
        raise ObjectError(
            f"{name}: CMapDataset names look like cmap/<dataset>+<name>, e.g. cmap/contactdb+apple"
        )
    root = _cmap_dir(data)
    if root is None:
        raise MissingDataError(name, "cmap", "no CMapDataset directory is set")
    path = root / dataset / obj / f"{obj}.stl"
    if not path.is_file():
        raise MissingDataError(name, "cmap", f"{dataset}/{obj}/{obj}.stl is not in {root}")
    return FileSource(name, path, kind="cmap")


_TRAIN_NAME = re.compile(r"^(?P<family>[a-z_]+)_(?P<index>\d+)$")


def _resolve_proc_train(name: str, rest: str, data: ObjectDirs | None) -> ObjectSource:
    match = _TRAIN_NAME.match(rest)
    if match is None or match["family"] not in procedural.FAMILIES:
        raise ObjectError(
            f"{name}: proc-train names look like proc-train/<family>_<k> with a family "
            f"in {', '.join(procedural.train_family_order())}"
        )
    family, index = match["family"], int(match["index"])
    return ProceduralSource(name, family, procedural.train_params(family, index))


def _resolve_manifest_shape(name: str, rest: str, data: ObjectDirs | None) -> ObjectSource:
    manifest = manifests()[name.partition("/")[0]]
    spec = manifest.procedural.get(rest)
    if spec is None:
        raise ObjectError(
            f"{name}: no shape '{rest}' in {manifest.path} (shapes: {', '.join(manifest.procedural)})"
        )
    params = {k: v for k, v in spec.items() if k != "family"}
    return ProceduralSource(name, spec["family"], params)


RESOLVERS: dict[str, Resolver] = {
    "gso": _resolve_gso,
    "cmap": _resolve_cmap,
    "proc-train": _resolve_proc_train,
}


def resolvers() -> dict[str, Resolver]:
    """Built-in resolvers plus one per procedural manifest (``proc40``)."""
    found = {m.name: _resolve_manifest_shape for m in manifests().values() if m.procedural}
    return {**found, **RESOLVERS}


def is_mesh_path(name: str) -> bool:
    """Whether a name is a user's mesh file rather than a registered object."""
    return name.lower().endswith(MESH_SUFFIXES)


def mesh_path_name(name: str) -> str:
    """The stable object name of a mesh file: its absolute path."""
    return str(Path(name).expanduser().resolve())


def resolve_source(name: str, data: ObjectDirs | None = None) -> ObjectSource:
    """The source of one object name (see the module docstring for the name forms)."""
    if is_mesh_path(name):
        path = Path(mesh_path_name(name))
        if not path.is_file():
            raise ObjectError(f"{path}: no such mesh file")
        return FileSource(str(path), path)
    prefix, slash, rest = name.partition("/")
    resolver = resolvers().get(prefix)
    if resolver is None or not slash or not rest:
        raise ObjectError(
            f"unknown object '{name}': names look like proc40/<shape>, proc-train/<family>_<k>, "
            f"gso/<Name>, cmap/<dataset>+<name> or a path to an {'/'.join(s[1:] for s in MESH_SUFFIXES)} file"
        )
    return resolver(name, rest, data)
