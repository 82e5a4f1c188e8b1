"""HandSpec: everything hand-specific, in one file per hand.

A spec sits next to its URDF as ``spec.yaml``. It says what the URDF cannot: where the palm is,
which joint starts each finger, which joints the squeeze controller must leave alone, which way
each link points, what "open" means, and where contacts may be made. Downstream code (the
simulator, generators, GraspGraphNet) reads hand facts only from here and from the URDF.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ggn_bench.errors import HandError
from ggn_bench.fileio import atomic_write
from ggn_bench.geometry import make_transform, rpy_to_matrix

SPEC_FILENAME = "spec.yaml"


@dataclass(frozen=True)
class FingerSpec:
    """One finger: the subtree hanging off ``root_joint``; F-ids are 1-based in spec order."""

    id: str  # "F1", "F2", ...
    name: str  # human name: "index", "thumb", ...
    root_joint: str
    tip_link: str
    tip_point: tuple[float, float, float] = (0.0, 0.0, 0.0)  # fingertip, in tip_link's frame


@dataclass(frozen=True)
class ReferenceSpec:
    """Where the literature's model of this hand lives inside a ``--hand-source`` folder."""

    urdf: str  # relative to the hand-source folder
    root_link: str | None = None  # prune everything above this link (e.g. Shadow's forearm)


@dataclass(frozen=True)
class HandSpec:
    """A hand: its URDF plus the facts a grasp benchmark needs that URDFs do not carry."""

    name: str
    urdf: Path
    description: str = ""
    source: str = ""
    root_link: str | None = None
    # Canonical palm frame (origin at the palm centre, +z the palm normal towards a held
    # object, +x towards the middle finger) as a pose in the root-link frame.
    palm_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    palm_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fingers: tuple[FingerSpec, ...] = ()
    abduction_joints: tuple[str, ...] = ()
    # Squeeze controller: direction of each joint's child link in that link's frame.
    squeeze_link_dir: tuple[float, float, float] = (0.0, 0.0, 1.0)
    squeeze_link_dir_overrides: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    excluded_links: tuple[str, ...] = ()
    open_q: dict[str, float] = field(default_factory=dict)  # unspecified: 0 clipped to limits
    contact_candidates: dict[str, tuple[tuple[float, float, float], ...]] = field(
        default_factory=dict
    )
    ablations: tuple[str, ...] = ()  # finger ids with a registered ``<name>_wo_f<k>`` variant
    reference: ReferenceSpec | None = None
    base_hand: str | None = None  # set on generated variants
    removed_fingers: tuple[str, ...] = ()
    base_hash: str | None = None  # content hash of the base hand a variant was made from
    spec_path: Path | None = None

    # ---- derived -------------------------------------------------------------------------
    @property
    def palm_transform(self) -> np.ndarray:
        """4x4 pose of the canonical palm frame in the root-link frame."""
        return make_transform(self.palm_xyz, rpy_to_matrix(self.palm_rpy))

    def finger(self, finger_id: str) -> FingerSpec:
        for f in self.fingers:
            if f.id.lower() == finger_id.lower() or f.name.lower() == finger_id.lower():
                return f
        known = ", ".join(f"{f.id} ({f.name})" for f in self.fingers)
        raise HandError(f"hand '{self.name}' has no finger '{finger_id}'; fingers: {known}")

    def link_dir(self, joint: str) -> np.ndarray:
        return np.asarray(self.squeeze_link_dir_overrides.get(joint, self.squeeze_link_dir), float)

    def content_hash(self) -> str:
        """Hash of the spec's content and its URDF's bytes: changes when the hand changes.

        Kept per instance while the URDF's size and mtime stay the same: generators look it up on
        every call, and dumping the spec costs milliseconds (a tenth of a batch-1 generation)."""
        st = Path(self.urdf).stat()
        stamp = (st.st_mtime_ns, st.st_size)
        cached = self.__dict__.get("_content_hash")
        if cached is not None and cached[0] == stamp:
            return cached[1]
        h = hashlib.sha256(yaml.safe_dump(self.to_dict(relative_to=None), sort_keys=True).encode())
        h.update(Path(self.urdf).read_bytes())
        digest = h.hexdigest()[:16]
        object.__setattr__(self, "_content_hash", (stamp, digest))  # frozen: a cache, not a field
        return digest

    # ---- (de)serialisation ---------------------------------------------------------------
    def to_dict(self, relative_to: Path | None = None) -> dict[str, Any]:
        urdf = Path(self.urdf)
        if relative_to is not None:
            try:
                urdf = urdf.resolve().relative_to(relative_to.resolve())
            except ValueError:
                urdf = urdf.resolve()
        else:
            urdf = Path(urdf.name)
        d: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "urdf": urdf.as_posix(),
            "root_link": self.root_link,
            "palm_frame": {"xyz": list(self.palm_xyz), "rpy": list(self.palm_rpy)},
            "fingers": [
                {"id": f.id, "name": f.name, "root_joint": f.root_joint, "tip_link": f.tip_link,
                 "tip_point": list(f.tip_point)}
                for f in self.fingers
            ],
            "abduction_joints": list(self.abduction_joints),
            "squeeze_link_dir": {
                "default": list(self.squeeze_link_dir),
                "overrides": {k: list(v) for k, v in self.squeeze_link_dir_overrides.items()},
            },
            "excluded_links": list(self.excluded_links),
            "open_q": dict(self.open_q),
            "contact_candidates": {k: [list(p) for p in v] for k, v in self.contact_candidates.items()},
            "ablations": list(self.ablations),
        }
        if self.reference is not None:
            d["reference"] = {"urdf": self.reference.urdf, "root_link": self.reference.root_link}
        if self.base_hand is not None:
            d["base_hand"] = self.base_hand
            d["removed_fingers"] = list(self.removed_fingers)
            d["base_hash"] = self.base_hash
        return d

    def dump(self, path: Path) -> None:
        """Write as YAML (stable key order, so the same spec gives the same bytes)."""
        text = yaml.safe_dump(self.to_dict(relative_to=path.parent), sort_keys=False, width=100)
        atomic_write(path, text.encode())

    def replace(self, **changes: Any) -> HandSpec:
        return dataclasses.replace(self, **changes)


def _vec3(value: Any, where: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise HandError(f"{where}: expected 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def spec_from_dict(d: dict[str, Any], base_dir: Path, where: str = "<spec>") -> HandSpec:
    """Build a HandSpec from parsed YAML; paths are relative to ``base_dir``."""
    try:
        name = str(d["name"])
        urdf = (base_dir / str(d["urdf"])).resolve()
    except KeyError as exc:
        raise HandError(f"{where}: missing required key {exc.args[0]!r}") from None
    palm = d.get("palm_frame") or {}
    fingers = []
    for i, f in enumerate(d.get("fingers") or []):
        try:
            fingers.append(
                FingerSpec(
                    id=str(f.get("id", f"F{i + 1}")),
                    name=str(f.get("name", f"finger{i + 1}")),
                    root_joint=str(f["root_joint"]),
                    tip_link=str(f["tip_link"]),
                    tip_point=_vec3(f.get("tip_point", [0, 0, 0]), f"{where}: fingers[{i}].tip_point"),
                )
            )
        except KeyError as exc:
            raise HandError(f"{where}: fingers[{i}] lacks {exc.args[0]!r}") from None
    dirs = d.get("squeeze_link_dir") or {}
    ref = d.get("reference")
    return HandSpec(
        name=name,
        urdf=urdf,
        description=str(d.get("description", "")),
        source=str(d.get("source", "")),
        root_link=d.get("root_link"),
        palm_xyz=_vec3(palm.get("xyz", [0, 0, 0]), f"{where}: palm_frame.xyz"),
        palm_rpy=_vec3(palm.get("rpy", [0, 0, 0]), f"{where}: palm_frame.rpy"),
        fingers=tuple(fingers),
        abduction_joints=tuple(str(j) for j in d.get("abduction_joints") or ()),
        squeeze_link_dir=_vec3(dirs.get("default", [0, 0, 1]), f"{where}: squeeze_link_dir.default"),
        squeeze_link_dir_overrides={
            str(k): _vec3(v, f"{where}: squeeze_link_dir.overrides.{k}")
            for k, v in (dirs.get("overrides") or {}).items()
        },
        excluded_links=tuple(str(x) for x in d.get("excluded_links") or ()),
        open_q={str(k): float(v) for k, v in (d.get("open_q") or {}).items()},
        contact_candidates={
            str(k): tuple(_vec3(p, f"{where}: contact_candidates.{k}") for p in v)
            for k, v in (d.get("contact_candidates") or {}).items()
        },
        ablations=tuple(str(x) for x in d.get("ablations") or ()),
        reference=ReferenceSpec(str(ref["urdf"]), ref.get("root_link")) if ref else None,
        base_hand=d.get("base_hand"),
        removed_fingers=tuple(d.get("removed_fingers") or ()),
        base_hash=d.get("base_hash"),
        spec_path=None,
    )


def load_spec(path: Path) -> HandSpec:
    """Read a ``spec.yaml``; errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise HandError(f"{path}: hand spec file not found")
    try:
        d = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        raise HandError(f"{path}{line}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(d, dict):
        raise HandError(f"{path}: a hand spec must be a YAML mapping")
    return spec_from_dict(d, path.parent, where=str(path)).replace(spec_path=path.resolve())
