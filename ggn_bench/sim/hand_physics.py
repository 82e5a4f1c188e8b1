"""How a hand's URDF becomes simulated links: the loading policies of the protocol.

The literature's URDFs carry values a simulator cannot use as written: the reference Allegro
gives every joint ``effort="0"`` (PhysX takes a 0 force limit literally: the drives do
nothing), and the reference Shadow has link inertias that are not physical (SAPIEN asserts
"invalid moment of inertia" and the run used to end). The protocol says what to do instead
(``Protocol.zero_effort_nm``, ``invalid_inertia``, ``link_density``); this module applies it
to a physics-only copy of the URDF, so the same hand always simulates the same way and the
choice is hashed into every row with the protocol.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from ggn_bench import paths
from ggn_bench.errors import HandError
from ggn_bench.fileio import atomic_write
from ggn_bench.hands.model import HandModel
from ggn_bench.hands.urdf import URDFTree, read_urdf_tree, rewrite_urdf
from ggn_bench.sim.protocol import INERTIA_POLICIES, ROOT_MODES, Protocol

# a link with no collision shape and no usable inertial still needs a mass (PhysX refuses 0)
PLACEHOLDER_MASS = 0.01  # kg
PLACEHOLDER_INERTIA = 1e-6  # kg m^2
TRIANGLE_TOLERANCE = 1e-9  # relative, on I1 + I2 >= I3
UNLIMITED = 1e6  # N or N m: never reached by a hand (SAPIEN's default FLT_MAX)
LEGACY_MISSING_EFFORT = 10.0  # N m: a missing effort before zero_effort_nm existed (None keeps it)


@dataclass(frozen=True)
class InertiaProblem:
    link: str
    why: str


def inertia_problem(inertial: etree._Element | None) -> str | None:
    """Why an ``<inertial>`` cannot be simulated, or None when it can (or is absent)."""
    if inertial is None:
        return None
    mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
    mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
    if not (math.isfinite(mass) and mass > 0):
        return f"mass {mass:g} kg"
    if inertia_el is None:
        return "no <inertia>"
    g = {k: float(inertia_el.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    m = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
    if not np.isfinite(m).all():
        return "non-finite inertia"
    eig = np.sort(np.linalg.eigvalsh(m))
    if eig[0] <= 0:
        return f"inertia not positive definite (principal moments {', '.join(f'{e:.3g}' for e in eig)})"
    if eig[0] + eig[1] < eig[2] * (1 - TRIANGLE_TOLERANCE):
        return (f"principal moments {', '.join(f'{e:.3g}' for e in eig)} violate the triangle inequality "
                f"(no rigid body has them)")
    return None


def inertia_problems(urdf: Path | URDFTree) -> list[InertiaProblem]:
    """Every link of ``urdf`` (a file, or a hand's tree as parsed at load) whose inertial is not
    physical."""
    tree = urdf if isinstance(urdf, URDFTree) else read_urdf_tree(urdf, check_meshes=False)
    out = []
    for link in tree.xml.getroot().findall("link"):
        why = inertia_problem(link.find("inertial"))
        if why:
            out.append(InertiaProblem(link.get("name"), why))
    return out


def _apply_inertia_policy(xml: etree._Element, policy: str, hand: HandModel) -> None:
    if policy not in INERTIA_POLICIES:
        raise HandError(f"protocol invalid_inertia='{policy}': choose one of {', '.join(INERTIA_POLICIES)}")
    if policy == "urdf":
        return
    for link in xml.findall("link"):
        inertial = link.find("inertial")
        why = inertia_problem(inertial)
        if not why:
            continue
        if policy == "error":
            raise HandError(f"{hand.urdf_path}: hand '{hand.name}', link '{link.get('name')}': {why} "
                            f"(the protocol's invalid_inertia='error'; 'geometry' computes it from the link's shapes)")
        link.remove(inertial)  # the loader then computes mass and inertia from the collision shapes
        if link.find("collision") is None:
            placeholder = etree.SubElement(link, "inertial")
            etree.SubElement(placeholder, "mass", value=f"{PLACEHOLDER_MASS:g}")
            etree.SubElement(placeholder, "inertia", ixx=f"{PLACEHOLDER_INERTIA:g}", iyy=f"{PLACEHOLDER_INERTIA:g}",
                             izz=f"{PLACEHOLDER_INERTIA:g}", ixy="0", ixz="0", iyz="0")


# DRO-Grasp's virtual joints: world -> x -> y -> z (prismatic) -> X -> Y -> Z (revolute,
# intrinsic: each about the axis of the frame the previous one turned) -> the hand's root
VIRTUAL_JOINTS = (("virtual_x", "prismatic", "1 0 0"), ("virtual_y", "prismatic", "0 1 0"),
                  ("virtual_z", "prismatic", "0 0 1"), ("virtual_rx", "revolute", "1 0 0"),
                  ("virtual_ry", "revolute", "0 1 0"), ("virtual_rz", "revolute", "0 0 1"))
VIRTUAL_RANGE = {"prismatic": (-2.0, 2.0), "revolute": (-3.3, 3.3)}  # m, rad: any grasp pose


def _add_virtual_joints(xml: etree._Element, root_link: str) -> None:
    """Hang ``root_link`` from a new fixed link ``virtual_world`` by the six virtual joints."""
    names = ["virtual_world"] + [f"{name}_link" for name, _, _ in VIRTUAL_JOINTS[:-1]] + [root_link]
    for name in names[:-1]:
        link = etree.Element("link", name=name)
        inertial = etree.SubElement(link, "inertial")
        etree.SubElement(inertial, "mass", value=f"{PLACEHOLDER_MASS:g}")
        etree.SubElement(inertial, "inertia", ixx=f"{PLACEHOLDER_INERTIA:g}", iyy=f"{PLACEHOLDER_INERTIA:g}",
                         izz=f"{PLACEHOLDER_INERTIA:g}", ixy="0", ixz="0", iyz="0")
        xml.insert(0, link)
    for (name, kind, axis), parent, child in zip(VIRTUAL_JOINTS, names[:-1], names[1:], strict=True):
        joint = etree.SubElement(xml, "joint", name=name, type=kind)
        etree.SubElement(joint, "parent", link=parent)
        etree.SubElement(joint, "child", link=child)
        etree.SubElement(joint, "axis", xyz=axis)
        lo, hi = VIRTUAL_RANGE[kind]
        etree.SubElement(joint, "limit", lower=f"{lo:g}", upper=f"{hi:g}", effort="0", velocity="0")


def physics_urdf(hand: HandModel, protocol: Protocol | None = None) -> Path:
    """A copy of the hand's URDF without visuals, with the protocol's inertia policy applied
    (and the virtual joints of ``root="virtual_joints"``), cached by the content of all."""
    protocol = protocol or Protocol()
    if protocol.root not in ROOT_MODES:
        raise HandError(f"protocol root='{protocol.root}': choose one of {', '.join(ROOT_MODES)}")
    key = f"|{protocol.invalid_inertia}|{protocol.root}"
    digest = hashlib.sha256(Path(hand.urdf_path).read_bytes() + key.encode()).hexdigest()[:16]
    dst = paths.cache_dir() / "sim-urdf" / f"{hand.name}-{digest}" / f"{hand.name}.urdf"
    if not dst.is_file():
        tree = read_urdf_tree(hand.urdf_path)
        _apply_inertia_policy(tree.xml.getroot(), protocol.invalid_inertia, hand)
        data = rewrite_urdf(tree, dst, root_link=hand.root_link, strip_visuals=True)
        if protocol.root == "virtual_joints":  # same folder, so mesh paths stay valid
            xml = etree.fromstring(data)
            _add_virtual_joints(xml, hand.root_link)
            atomic_write(dst, etree.tostring(xml, pretty_print=True, xml_declaration=True, encoding="utf-8"))
    return dst


def virtual_joint_values(root_T: np.ndarray) -> dict[str, float]:
    """Positions of the six virtual joints that put the hand's root at ``root_T`` (4x4)."""
    from scipy.spatial.transform import Rotation

    angles = Rotation.from_matrix(np.asarray(root_T)[:3, :3]).as_euler("XYZ")  # intrinsic X, Y, Z
    values = [*np.asarray(root_T)[:3, 3], *angles]
    return {name: float(v) for (name, _, _), v in zip(VIRTUAL_JOINTS, values, strict=True)}


def drive_force_limits(hand: HandModel, protocol: Protocol) -> dict[str, float]:
    """Force limit (N m, or N for prismatic joints) of each joint's drive, by the protocol:
    ``drive_force_limit`` for all when set, else the URDF effort, with ``zero_effort_nm`` for
    an effort that is 0 or missing."""
    tree = hand.urdf_tree  # parsed once with the hand, not again per evaluator
    out = {name: UNLIMITED for name, _, _ in VIRTUAL_JOINTS} if protocol.root == "virtual_joints" else {}
    for name, el in tree.joints.items():
        if protocol.drive_force_limit is not None:
            out[name] = float(protocol.drive_force_limit)
            continue
        lim = el.find("limit")
        written = lim.get("effort") if lim is not None else None
        effort = float(written) if written is not None else 0.0
        if effort <= 0 and protocol.zero_effort_nm is not None:
            effort = float(protocol.zero_effort_nm)
        elif written is None:
            effort = LEGACY_MISSING_EFFORT
        out[name] = effort
    return out
