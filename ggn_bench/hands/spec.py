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

from ggn_bench.errors import HandError, URDFError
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
    base_hash: str | None = None  # content hash of the hand a variant was made from (its parent)
    derived_from: str | None = None  # that parent, where it is itself a variant (composed names)
    locked_q: dict[str, float] = field(default_factory=dict)  # joints a lock variant made fixed, at these values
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
        if not Path(self.urdf).is_file():
            raise URDFError(self.urdf, f"URDF file not found (the URDF of {self.spec_path or f'hand {self.name!r}'})")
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
            if self.derived_from is not None:  # written only when set: older variants keep their bytes
                d["derived_from"] = self.derived_from
            if self.locked_q:
                d["locked_q"] = dict(self.locked_q)
        return d

    def dump(self, path: Path) -> None:
        """Write as YAML (stable key order, so the same spec gives the same bytes)."""
        text = yaml.safe_dump(self.to_dict(relative_to=path.parent), sort_keys=False, width=100)
        atomic_write(path, text.encode())

    def replace(self, **changes: Any) -> HandSpec:
        return dataclasses.replace(self, **changes)


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _fail(where: str, key: str, expected: str, value: Any) -> HandError:
    return HandError(f"{where}: field '{key}': expected {expected}, got {_show(value)}")


def _is_number(value: Any) -> bool:
    """A YAML number, or a string YAML left unparsed (PyYAML reads ``1e-3`` as a string)."""
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return True
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return False
        return True
    return False


def _number(value: Any, where: str, key: str) -> float:
    if not _is_number(value) or not np.isfinite(float(value)):
        raise _fail(where, key, "a finite number", value)
    return float(value)


def _vec3(value: Any, where: str, key: str) -> tuple[float, float, float]:
    if (not isinstance(value, (list, tuple)) or len(value) != 3
            or not all(_is_number(v) and np.isfinite(float(v)) for v in value)):
        raise _fail(where, key, "a list of 3 finite numbers", value)
    return (float(value[0]), float(value[1]), float(value[2]))


def _name(value: Any, where: str, key: str) -> str:
    """A joint, link, finger or hand name: a non-empty string (a bare YAML number such as a
    LEAP joint ``1`` is taken as its text)."""
    if isinstance(value, bool) or not isinstance(value, (str, int, float)) or str(value) == "":
        raise _fail(where, key, "a name (a non-empty string)", value)
    return str(value)


def _optional_name(value: Any, where: str, key: str) -> str | None:
    return None if value is None else _name(value, where, key)


def _text(value: Any, where: str, key: str) -> str:
    if value is None:
        return ""
    if isinstance(value, (dict, list)):
        raise _fail(where, key, "a string", value)
    return str(value)


def _mapping(d: dict[str, Any], key: str, where: str, label: str | None = None) -> dict[Any, Any]:
    """``d[key]`` as a mapping; absent or empty (``key:``) is an empty mapping. ``label`` is
    the field's full name in messages (default ``key``)."""
    value = d.get(key)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise _fail(where, label or key, "a mapping", value)
    return value


def _sequence(d: dict[str, Any], key: str, where: str) -> list[Any]:
    """``d[key]`` as a list; absent or empty (``key:``) is an empty list."""
    value = d.get(key)
    if value is None:
        return []
    if not isinstance(value, (list, tuple)):
        raise _fail(where, key, "a list", value)
    return list(value)


def _names(d: dict[str, Any], key: str, where: str) -> tuple[str, ...]:
    return tuple(_name(v, where, f"{key}[{i}]") for i, v in enumerate(_sequence(d, key, where)))


def _fingers(d: dict[str, Any], where: str) -> tuple[FingerSpec, ...]:
    fingers = []
    for i, f in enumerate(_sequence(d, "fingers", where)):
        key = f"fingers[{i}]"
        if not isinstance(f, dict):
            raise _fail(where, key, "a mapping with root_joint and tip_link", f)
        for required in ("root_joint", "tip_link"):
            if f.get(required) is None:
                raise HandError(f"{where}: field '{key}' lacks '{required}'")
        fingers.append(
            FingerSpec(
                id=_name(f.get("id", f"F{i + 1}"), where, f"{key}.id"),
                name=_name(f.get("name", f"finger{i + 1}"), where, f"{key}.name"),
                root_joint=_name(f["root_joint"], where, f"{key}.root_joint"),
                tip_link=_name(f["tip_link"], where, f"{key}.tip_link"),
                tip_point=_vec3(f.get("tip_point", [0, 0, 0]), where, f"{key}.tip_point"),
            )
        )
    return tuple(fingers)


def check_spec_consistency(spec: HandSpec, where: str) -> None:
    """Checks that need only the spec: unique fingers, ablations naming real fingers.

    (Checks against the URDF are :class:`~ggn_bench.hands.model.HandModel`'s.)"""
    seen: dict[str, tuple[str, int]] = {}
    for i, f in enumerate(spec.fingers):
        for what, value in (("id", f.id), ("name", f.name)):
            key = value.lower()
            if key in seen and (seen[key][1] != i):
                other_what, j = seen[key]
                raise HandError(
                    f"{where}: fingers[{i}].{what} '{value}' is already fingers[{j}].{other_what}: "
                    "finger ids and names must be unique"
                )
            seen.setdefault(key, (what, i))
    roots: dict[str, int] = {}
    for i, f in enumerate(spec.fingers):
        if f.root_joint in roots:
            raise HandError(
                f"{where}: fingers[{i}] ({f.id}) and fingers[{roots[f.root_joint]}] "
                f"({spec.fingers[roots[f.root_joint]].id}) have the same root_joint '{f.root_joint}'"
            )
        roots[f.root_joint] = i
    ablated: dict[str, str] = {}
    for i, a in enumerate(spec.ablations):
        finger = next((f for f in spec.fingers if a.lower() in (f.id.lower(), f.name.lower())), None)
        if finger is None:
            known = ", ".join(f"{f.id} ({f.name})" for f in spec.fingers) or "none"
            raise HandError(f"{where}: field 'ablations[{i}]': unknown finger '{a}'; fingers: {known}")
        if finger.id in ablated:
            raise HandError(f"{where}: field 'ablations[{i}]': finger {finger.id} is listed twice")
        ablated[finger.id] = a
    if spec.ablations and len(spec.fingers) < 2:
        raise HandError(f"{where}: field 'ablations': a hand with one finger has no finger-removal variant")


def spec_from_dict(d: dict[str, Any], base_dir: Path, where: str = "<spec>") -> HandSpec:
    """Build a HandSpec from parsed YAML; paths are relative to ``base_dir``.

    Every field of the wrong type or shape is a one-line :class:`HandError` naming ``where``
    (the spec file) and the field."""
    for key in ("name", "urdf"):
        if d.get(key) is None:
            raise HandError(f"{where}: missing required key {key!r}")
    name = _name(d["name"], where, "name")
    urdf = (base_dir / _name(d["urdf"], where, "urdf")).resolve()
    palm = _mapping(d, "palm_frame", where)
    dirs = _mapping(d, "squeeze_link_dir", where)
    overrides = _mapping(dirs, "overrides", where, "squeeze_link_dir.overrides")
    contacts = {}
    for k, v in _mapping(d, "contact_candidates", where).items():
        key = f"contact_candidates.{k}"
        if not isinstance(v, (list, tuple)):
            raise _fail(where, key, "a list of points [x, y, z]", v)
        contacts[_name(k, where, key)] = tuple(_vec3(p, where, f"{key}[{i}]") for i, p in enumerate(v))
    ref = d.get("reference")
    if ref is not None:
        if not isinstance(ref, dict) or ref.get("urdf") is None:
            raise _fail(where, "reference", "a mapping with 'urdf' (and optionally 'root_link')", ref)
        reference = ReferenceSpec(_name(ref["urdf"], where, "reference.urdf"),
                                  _optional_name(ref.get("root_link"), where, "reference.root_link"))
    else:
        reference = None
    spec = HandSpec(
        name=name,
        urdf=urdf,
        description=_text(d.get("description"), where, "description"),
        source=_text(d.get("source"), where, "source"),
        root_link=_optional_name(d.get("root_link"), where, "root_link"),
        palm_xyz=_vec3(palm.get("xyz", [0, 0, 0]), where, "palm_frame.xyz"),
        palm_rpy=_vec3(palm.get("rpy", [0, 0, 0]), where, "palm_frame.rpy"),
        fingers=_fingers(d, where),
        abduction_joints=_names(d, "abduction_joints", where),
        squeeze_link_dir=_vec3(dirs.get("default", [0, 0, 1]), where, "squeeze_link_dir.default"),
        squeeze_link_dir_overrides={
            _name(k, where, f"squeeze_link_dir.overrides.{k}"): _vec3(v, where, f"squeeze_link_dir.overrides.{k}")
            for k, v in overrides.items()
        },
        excluded_links=_names(d, "excluded_links", where),
        open_q={_name(k, where, f"open_q.{k}"): _number(v, where, f"open_q.{k}")
                for k, v in _mapping(d, "open_q", where).items()},
        contact_candidates=contacts,
        ablations=_names(d, "ablations", where),
        reference=reference,
        base_hand=_optional_name(d.get("base_hand"), where, "base_hand"),
        removed_fingers=_names(d, "removed_fingers", where),
        base_hash=_optional_name(d.get("base_hash"), where, "base_hash"),
        derived_from=_optional_name(d.get("derived_from"), where, "derived_from"),
        locked_q={_name(k, where, f"locked_q.{k}"): _number(v, where, f"locked_q.{k}")
                  for k, v in _mapping(d, "locked_q", where).items()},
        spec_path=None,
    )
    check_spec_consistency(spec, where)
    return spec


def load_spec(path: Path) -> HandSpec:
    """Read a ``spec.yaml``; errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise HandError(f"{path}: hand spec file not found")
    try:
        d = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise HandError(f"{path}: not UTF-8 text (byte {exc.start}); save the spec as UTF-8") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        raise HandError(f"{path}{line}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(d, dict):
        raise HandError(f"{path}: a hand spec must be a YAML mapping")
    return spec_from_dict(d, path.parent, where=str(path)).replace(spec_path=path.resolve())
