"""Named object sets: manifests (``bench40``, ``proc40``) and rule-based training sets.

Training sets are disjoint from the test sets by construction: ``cmap-train`` is the training
half of the CMapDataset split, ``gso-train`` every GSO object not in ``bench40``, and
``proc-train`` uses its own seeded parameters, never those of ``proc40``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ggn_bench.errors import ObjectError
from ggn_bench.objects import procedural
from ggn_bench.objects.config import ObjectDirs
from ggn_bench.objects.manifests import Manifest, manifests
from ggn_bench.objects.sources import MissingDataError, is_mesh_path, mesh_path_name, resolvers

PROC_TRAIN_DEFAULT = 100
CMAP_SPLIT_FILE = "split_train_validate_objects.json"


@dataclass(frozen=True)
class ObjectSet:
    """A named list of objects; ``names(data, count)`` may read the data directories."""

    name: str
    description: str
    names: Callable[[ObjectDirs | None, int | None], list[str]]
    needs: tuple[str, ...] = ()  # datasets the listing itself reads


def _manifest_set(manifest: Manifest) -> ObjectSet:
    def names(data: ObjectDirs | None, count: int | None) -> list[str]:
        return manifest.names[:count] if count else manifest.names

    return ObjectSet(manifest.name, manifest.description, names)


def gso_names(root: Path) -> list[str]:
    """Every GSO object in a folder: ``<Name>/meshes/model.obj`` folders and ``<Name>.zip`` archives."""
    found = {p.parent.parent.name for p in root.glob("*/meshes/model.obj")} | {
        p.stem for p in root.glob("*.zip")
    }
    return [f"gso/{n}" for n in sorted(found)]


def _gso_train(data: ObjectDirs | None, count: int | None) -> list[str]:
    root = (data or ObjectDirs.discover()).gso
    if root is None:
        raise MissingDataError("gso-train", "gso", "no GSO directory is set")
    test = set(manifests()["bench40"].names)
    return [n for n in gso_names(root) if n not in test][:count]


def _cmap_train(data: ObjectDirs | None, count: int | None) -> list[str]:
    root = (data or ObjectDirs.discover()).cmap
    if root is None:
        raise MissingDataError("cmap-train", "cmap", "no CMapDataset directory is set")
    split = root / CMAP_SPLIT_FILE
    try:
        train = json.loads(split.read_text())["train"]
    except (OSError, ValueError, KeyError) as exc:
        raise ObjectError(f"{split}: cannot read the CMapDataset train split ({exc})") from exc
    present = [
        i for i in train if (root / i.replace("+", "/", 1) / f"{i.partition('+')[2]}.stl").is_file()
    ]
    return [f"cmap/{i}" for i in present][:count]


def _proc_train(data: ObjectDirs | None, count: int | None) -> list[str]:
    families = procedural.train_family_order()
    n = PROC_TRAIN_DEFAULT if count is None else count
    return [f"proc-train/{families[i % len(families)]}_{i // len(families):03d}" for i in range(n)]


RULE_SETS: dict[str, ObjectSet] = {
    s.name: s
    for s in (
        ObjectSet(
            "cmap-train",
            "CMapDataset training objects of the GenDexGrasp split, where present",
            _cmap_train,
            ("cmap",),
        ),
        ObjectSet(
            "gso-train",
            "every GSO object in the GSO directory that is not in bench40",
            _gso_train,
            ("gso",),
        ),
        ObjectSet(
            "proc-train",
            f"procedural shapes with training parameters (proc-train:N for N, default "
            f"{PROC_TRAIN_DEFAULT})",
            _proc_train,
        ),
    )
}


def object_sets() -> dict[str, ObjectSet]:
    """Every known set: shipped manifests first, then the rule-based training sets."""
    return {**{m.name: _manifest_set(m) for m in manifests().values()}, **RULE_SETS}


def _parse_count(item: str, text: str) -> int:
    if not text.isdigit() or int(text) == 0:
        raise ObjectError(f"'{item}': the count after ':' must be a positive integer")
    return int(text)


def resolve_object_set(spec: str, data: ObjectDirs | None = None) -> list[str]:
    """Object names of a set, an object name, a mesh path, or a comma list of those (de-duplicated)."""
    names: list[str] = []
    sets = object_sets()
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        set_name, colon, count = item.partition(":")
        if is_mesh_path(item):
            path = Path(mesh_path_name(item))
            if not path.is_file():
                raise ObjectError(f"{path}: no such mesh file")
            names.append(str(path))
        elif set_name in sets:
            names += sets[set_name].names(data, _parse_count(item, count) if colon else None)
        elif item.partition("/")[0] in resolvers() and item.partition("/")[2]:
            names.append(item)
        else:
            raise ObjectError(
                f"unknown object or set '{item}' (sets: {', '.join(sets)}; objects look like "
                f"proc40/<shape>, gso/<Name>, cmap/<dataset>+<name> or a mesh file path)"
            )
    return list(dict.fromkeys(names))
