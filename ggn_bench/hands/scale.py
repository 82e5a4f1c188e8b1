"""Link-length scaling: ``<hand>_s<x>`` (the whole hand) and ``<hand>_f<k>l<x>`` (one finger).

Scaling a set of links by ``s`` multiplies every length that places or shapes them: the origins
of the joints below them, their visual, collision and inertial origins, box sizes, cylinder
and sphere dimensions and mesh scales; masses go with ``s**3`` and inertias with ``s**5``
(uniform density). Angles are no lengths: joint axes, rpy and joint limits stay (a prismatic
joint's travel too; none of the shipped hands has one). The whole hand scales about the root
link's origin, so every link frame's position is ``s`` times the base hand's at any ``q``; a
finger scales from its root joint's child, whose origin on the palm (the root joint's own
origin) stays, so that the finger is longer or shorter but attached where it was. The spec's
lengths (palm origin, fingertip points, contact candidates) scale with their links.
"""

from __future__ import annotations

import dataclasses
from decimal import Decimal

from lxml import etree

from ggn_bench.hands.derive import Target, fmt, rounded
from ggn_bench.hands.spec import HandSpec
from ggn_bench.hands.urdf import read_urdf_tree, subtree_links

_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_SIZES = (("box", "size"), ("cylinder", "radius"), ("cylinder", "length"), ("sphere", "radius"))


def _scale_attr(el: etree._Element | None, attr: str, s: float, default: str | None = None) -> None:
    if el is None:
        return
    raw = el.get(attr, default)
    if raw is not None:
        el.set(attr, fmt(s * float(v) for v in raw.split()))


def scale_link(link: etree._Element, s: float) -> None:
    """A link's geometry and inertial, in place."""
    for item in (*link.findall("visual"), *link.findall("collision")):
        _scale_attr(item.find("origin"), "xyz", s)
        for geometry in item.findall("geometry"):
            for tag, attr in _SIZES:
                for el in geometry.findall(tag):
                    _scale_attr(el, attr, s)
            for el in geometry.findall("mesh"):
                raw = el.get("scale", "1 1 1").split()
                el.set("scale", fmt(s * float(v) for v in (raw * 3 if len(raw) == 1 else raw)))
    for inertial in link.findall("inertial"):
        _scale_attr(inertial.find("origin"), "xyz", s)
        _scale_attr(inertial.find("mass"), "value", s ** 3)
        for el in inertial.findall("inertia"):
            for attr in _INERTIA:
                _scale_attr(el, attr, s ** 5)


def _scaled_points(points: tuple[tuple[float, float, float], ...], s: float):
    return tuple(tuple(rounded(s * c) for c in p) for p in points)


def scale_hand(parent: HandSpec, s: Decimal, target: Target, finger: str | None = None) -> HandSpec:
    """Write the hand (or one finger of it) scaled by ``s``; return the variant's spec."""
    f = parent.finger(finger) if finger else None
    tree = read_urdf_tree(parent.urdf)
    x = float(s)
    if f is None:
        links = set(tree.links)
        joints = set(tree.joints)
        what = f"scaled x{s} about the root-link origin"
    else:
        links = subtree_links(tree, tree.joints[f.root_joint].find("child").get("link"))
        joints = {j for j, el in tree.joints.items() if el.find("parent").get("link") in links}
        what = f"with finger {f.id} ({f.name}) scaled x{s} (its root joint '{f.root_joint}' stays where it was)"
    for name in links:
        scale_link(tree.links[name], x)
    for name in joints:
        _scale_attr(tree.joints[name].find("origin"), "xyz", x)
    target.write_urdf(tree, what)
    fingers = tuple(
        dataclasses.replace(g, tip_point=tuple(rounded(x * c) for c in g.tip_point)) if g.tip_link in links else g
        for g in parent.fingers
    )
    variant = parent.replace(
        **target.variant_fields(),
        description=f"{parent.description} {what}",
        palm_xyz=tuple(rounded(x * c) for c in parent.palm_xyz) if f is None else parent.palm_xyz,
        fingers=fingers,
        contact_candidates={k: _scaled_points(v, x) if k in links else v for k, v in parent.contact_candidates.items()},
    )
    return target.write_spec(variant)
