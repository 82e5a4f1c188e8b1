"""Object-set manifests: the YAML files in the repository's ``objects/`` folder.

A manifest names its objects and says where they come from; it never holds meshes. Two kinds:
``objects:`` lists object names from any source (``bench40``); ``procedural:`` maps shape names
to a family and parameters (``proc40``), and those objects are named ``<set>/<shape>``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ggn_bench.errors import ObjectError
from ggn_bench.paths import objects_manifest_dir


@dataclass(frozen=True)
class Manifest:
    """One object set as written in ``objects/<name>.yaml``."""

    name: str
    description: str
    path: Path
    objects: tuple[str, ...] = ()
    procedural: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        if self.procedural:
            return [f"{self.name}/{shape}" for shape in self.procedural]
        return list(self.objects)


def read_manifest(path: Path) -> Manifest:
    """Parse one manifest file, with errors naming the file and the problem."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ObjectError(f"{path}: cannot read manifest ({exc})".replace("\n", " ")) from exc
    if not isinstance(data, dict) or data.get("name") != path.stem:
        raise ObjectError(f"{path}: manifest must be a mapping whose 'name' is '{path.stem}'")
    objects, procedural = data.get("objects") or [], data.get("procedural") or {}
    if bool(objects) == bool(procedural):
        raise ObjectError(
            f"{path}: give exactly one of 'objects' (a list) or 'procedural' (a mapping)"
        )
    if not isinstance(objects, list) or not all(isinstance(o, str) for o in objects):
        raise ObjectError(f"{path}: 'objects' must be a list of object names")
    for shape, spec in procedural.items():
        if not isinstance(spec, dict) or "family" not in spec:
            raise ObjectError(f"{path}: procedural shape '{shape}' needs a 'family'")
    return Manifest(
        data["name"], str(data.get("description", "")), path, tuple(objects), dict(procedural)
    )


@functools.cache
def manifests(directory: Path | None = None) -> dict[str, Manifest]:
    """All manifests shipped with the project, by set name."""
    directory = directory or objects_manifest_dir()
    return {p.stem: read_manifest(p) for p in sorted(directory.glob("*.yaml"))}


def read_checksums(name: str) -> dict[str, str]:
    """Expected source hashes of a manifest's objects (``objects/<name>.sha256``), if shipped."""
    path = objects_manifest_dir() / f"{name}.sha256"
    if not path.is_file():
        return {}
    pairs = (line.split() for line in path.read_text().splitlines() if line.strip())
    return {obj: digest for digest, obj in pairs}
