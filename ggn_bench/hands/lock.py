"""Locked fingers: ``<hand>_lock_f<k>``, a finger whose joints are welded at the open hand.

Every movable joint of the finger's subtree (its root joint included) becomes a fixed joint at
the open value: the spec's ``open_q`` for that joint, else 0, clipped into its limits, as
:attr:`HandModel.open_q <ggn_bench.hands.model.HandModel.open_q>` has it (a mimic joint at its
leader's value times the multiplier plus the offset). The fixed joint's origin carries the
locked motion (the rotation about the axis, or the slide along it), so forward kinematics is
the base hand's with that finger at its lock values, and a simulator sees no DOF there. The
actuated dimension shrinks; the finger stays in the spec (links, tip, contact candidates), its
joints leave ``open_q``, ``abduction_joints`` and the squeeze overrides, and ``locked_q``
records the values. A mimic coupling across the finger's boundary cannot be kept and is refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from lxml import etree

from ggn_bench.errors import HandError
from ggn_bench.geometry import rpy_to_matrix
from ggn_bench.hands.derive import Target, fmt, pruned, rounded
from ggn_bench.hands.spec import HandSpec
from ggn_bench.hands.urdf import MOVABLE, URDFTree, read_urdf_tree, subtree_links

_MOTION_TAGS = ("axis", "limit", "mimic", "dynamics", "safety_controller", "calibration")


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """3x3 rotation -> URDF roll-pitch-yaw (the inverse of :func:`~ggn_bench.geometry.rpy_to_matrix`)."""
    cp = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cp)
    if cp > 1e-9:
        return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])
    return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0  # gimbal lock: yaw folded into roll


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def _vector(el: etree._Element | None, attr: str, default: str) -> np.ndarray:
    raw = el.get(attr, default) if el is not None else default
    return np.array([float(v) for v in raw.split()], dtype=float)


def lock_values(tree: URDFTree, spec: HandSpec, joints: Sequence[str]) -> dict[str, float]:
    """Each joint's value at the open hand (spec value or 0, clipped; mimics follow leaders)."""
    values: dict[str, float] = {}

    def value(name: str, depth: int = 0) -> float:
        if name in values:
            return values[name]
        el = tree.joints[name]
        mimic = el.find("mimic")
        if mimic is not None and depth <= len(tree.joints):
            mult, off = float(mimic.get("multiplier", 1.0)), float(mimic.get("offset", 0.0))
            v = mult * value(mimic.get("joint"), depth + 1) + off
        else:
            lo, hi = (-math.pi, math.pi) if el.get("type") == "continuous" else (
                float(el.find("limit").get("lower")), float(el.find("limit").get("upper")))
            v = float(np.clip(spec.open_q.get(name, 0.0), lo, hi))
        values[name] = v
        return v

    return {j: value(j) for j in joints}


def _check_mimics(tree: URDFTree, hand: str, locked: set[str]) -> None:
    """A mimic pair must be locked together or not at all."""
    for joint, el in tree.joints.items():
        mimic = el.find("mimic")
        if mimic is None or el.get("type") not in MOVABLE:
            continue
        leader = mimic.get("joint")
        if (joint in locked) != (leader in locked):
            inside, outside = (joint, leader) if joint in locked else (leader, joint)
            raise HandError(f"hand '{hand}': joint '{joint}' mimics '{leader}', and only '{inside}' is in "
                            f"the fingers to lock ('{outside}' is not): a lock variant cannot keep that coupling")


def lock_fingers(parent: HandSpec, fingers: Sequence[str], target: Target) -> HandSpec:
    """Write the hand with every movable joint of ``fingers`` fixed at its open value."""
    tree = read_urdf_tree(parent.urdf)
    chosen = [parent.finger(f) for f in fingers]
    locked: list[str] = []
    for f in chosen:
        if f.root_joint not in tree.joints:
            raise HandError(f"{parent.spec_path}: finger {f.id} root joint '{f.root_joint}' not in {parent.urdf}")
        links = subtree_links(tree, tree.joints[f.root_joint].find("child").get("link"))
        mine = [j for j, el in tree.joints.items()
                if el.find("child").get("link") in links and el.get("type") in MOVABLE]
        if not mine:
            raise HandError(f"hand '{target.name}': finger {f.id} ({f.name}) has no movable joint to lock")
        locked += mine
    _check_mimics(tree, target.name, set(locked))
    values = lock_values(tree, parent, locked)
    for name, v in values.items():
        el = tree.joints[name]
        origin = el.find("origin")
        xyz, rpy = _vector(origin, "xyz", "0 0 0"), _vector(origin, "rpy", "0 0 0")
        axis = _vector(el.find("axis"), "xyz", "1 0 0")
        R = rpy_to_matrix(rpy)
        if el.get("type") == "prismatic":
            xyz = xyz + R @ (axis / np.linalg.norm(axis) * v)
        else:
            R = R @ _axis_rotation(axis, v)
        if origin is None:
            origin = etree.SubElement(el, "origin")
        origin.set("xyz", fmt(xyz))
        origin.set("rpy", fmt(matrix_to_rpy(R)))
        el.set("type", "fixed")
        for tag in _MOTION_TAGS:
            for child in el.findall(tag):
                el.remove(child)
    robot = tree.xml.getroot()
    for tr in robot.findall("transmission"):
        if {j.get("name") for j in tr.findall("joint")} & set(locked):
            robot.remove(tr)
    label = ", ".join(f"{f.id} ({f.name})" for f in chosen)
    what = f"with finger {label} locked at the open hand ({len(locked)} joints fixed)"
    target.write_urdf(tree, what)
    gone = set(locked)
    prune = pruned(parent, set(), gone)
    variant = parent.replace(
        **target.variant_fields(),
        description=f"{parent.description} {what}",
        abduction_joints=prune["abduction_joints"],
        squeeze_link_dir_overrides=prune["squeeze_link_dir_overrides"],
        open_q=prune["open_q"],
        locked_q={**parent.locked_q, **{j: rounded(v) for j, v in values.items()}},
    )
    return target.write_spec(variant)
