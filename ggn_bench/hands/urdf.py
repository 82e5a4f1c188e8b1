"""Reading, checking and rewriting URDF files.

yourdfpy parses; this module adds the checks a benchmark needs before trusting a file (each
failure is one line naming the file, the line where known, and the problem) and the tree
surgery used by finger ablation and by ``--hand-source`` pruning.
"""

from __future__ import annotations

import math
import os
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from ggn_bench.errors import URDFError
from ggn_bench.fileio import atomic_write

MOVABLE = ("revolute", "prismatic", "continuous")
SUPPORTED = (*MOVABLE, "fixed")


@dataclass(frozen=True)
class URDFTree:
    """The parsed XML and its kinematic tree, checked."""

    path: Path
    xml: etree._ElementTree
    root_link: str
    parent_joint: dict[str, str]  # child link -> joint name
    joints: dict[str, etree._Element]
    links: dict[str, etree._Element]


def resolve_mesh_path(filename: str, urdf_path: Path) -> Path:
    """Resolve a mesh reference (relative, ``file://`` or ``package://NAME/...``).

    ``package://NAME/rest`` is looked up as a folder called NAME among the URDF's ancestors
    (the usual ROS layout), then as ``rest`` next to the URDF.
    """
    base = Path(urdf_path).resolve().parent
    if filename.startswith("file://"):
        return Path(filename[len("file://"):])
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        for folder in (base, *base.parents):
            if folder.name == package and (folder / rest).exists():
                return folder / rest
            if (folder / package / rest).exists():
                return folder / package / rest
        return base / rest
    p = Path(filename)
    return p if p.is_absolute() else base / p


# Numeric attributes a kinematic model reads: (element path below <joint>/<link>, attribute,
# how many numbers; None = 1 or 3, as for a mesh scale).
_JOINT_NUMBERS = (
    ("origin", "xyz", 3), ("origin", "rpy", 3), ("axis", "xyz", 3),
    ("limit", "lower", 1), ("limit", "upper", 1), ("limit", "effort", 1), ("limit", "velocity", 1),
    ("mimic", "multiplier", 1), ("mimic", "offset", 1),
    ("dynamics", "damping", 1), ("dynamics", "friction", 1),
    ("safety_controller", "soft_lower_limit", 1), ("safety_controller", "soft_upper_limit", 1),
    ("safety_controller", "k_position", 1), ("safety_controller", "k_velocity", 1),
)
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_GEOMETRY_NUMBERS = (
    ("box", "size", 3), ("cylinder", "radius", 1), ("cylinder", "length", 1),
    ("sphere", "radius", 1), ("mesh", "scale", None),
)


def _numbers(path: Path, el: etree._Element, attr: str, owner: str, count: int | None) -> list[float] | None:
    """The attribute's whitespace-separated numbers (None if absent); anything that is not
    ``count`` finite numbers is a one-line error naming the owner, element and attribute."""
    raw = el.get(attr)
    if raw is None:
        return None
    where = f"{owner} <{el.tag} {attr}=\"{raw}\">"
    counts = (1, 3) if count is None else (count,)
    want = "a number" if counts == (1,) else f"{' or '.join(map(str, counts))} numbers"
    try:
        vals = [float(v) for v in raw.split()]
    except ValueError:
        raise URDFError(path, f"{where}: expected {want}", el.sourceline) from None
    if len(vals) not in counts:
        raise URDFError(path, f"{where}: expected {want}, got {len(vals)}", el.sourceline)
    if not all(math.isfinite(v) for v in vals):
        raise URDFError(path, f"{where}: expected finite values", el.sourceline)
    return vals


def _number(path: Path, el: etree._Element, attr: str, owner: str) -> float:
    vals = _numbers(path, el, attr, owner, 1)
    assert vals is not None
    return vals[0]


def _check_joint_numbers(path: Path, name: str, joint: etree._Element) -> None:
    for tag, attr, count in _JOINT_NUMBERS:
        for el in joint.findall(tag):
            _numbers(path, el, attr, f"joint '{name}'", count)


def _check_link_numbers(path: Path, name: str, link: etree._Element) -> None:
    owner = f"link '{name}'"
    for inertial in link.findall("inertial"):
        for el in inertial.findall("origin"):
            _numbers(path, el, "xyz", owner, 3)
            _numbers(path, el, "rpy", owner, 3)
        for el in inertial.findall("mass"):
            _numbers(path, el, "value", owner, 1)
        for el in inertial.findall("inertia"):
            for attr in _INERTIA:
                _numbers(path, el, attr, owner, 1)
    for item in (*link.findall("visual"), *link.findall("collision")):
        for el in item.findall("origin"):
            _numbers(path, el, "xyz", owner, 3)
            _numbers(path, el, "rpy", owner, 3)
        for geometry in item.findall("geometry"):
            for tag, attr, count in _GEOMETRY_NUMBERS:
                for el in geometry.findall(tag):
                    _numbers(path, el, attr, owner, count)


def _parse_xml(path: Path) -> etree._ElementTree:
    if not path.is_file():
        raise URDFError(path, "URDF file not found")
    parser = etree.XMLParser(remove_blank_text=True, remove_comments=False)
    try:
        xml = etree.parse(str(path), parser)
    except etree.XMLSyntaxError as exc:
        raise URDFError(path, f"malformed XML: {exc.msg}", line=exc.lineno) from None
    robot = xml.getroot()
    if robot.tag != "robot":
        raise URDFError(path, f"root element is <{robot.tag}>, expected <robot>", robot.sourceline)
    return xml


def _read_links(path: Path, robot: etree._Element) -> dict[str, etree._Element]:
    """Links by name: each named once, with well-formed numbers."""
    links: dict[str, etree._Element] = {}
    for el in robot.findall("link"):
        name = el.get("name")
        if not name:
            raise URDFError(path, "a <link> has no name", el.sourceline)
        if name in links:
            raise URDFError(path, f"duplicate link name '{name}'", el.sourceline)
        links[name] = el
    if not links:
        raise URDFError(path, "no <link> elements")
    for name, el in links.items():
        _check_link_numbers(path, name, el)
    return links


def _check_joint(path: Path, name: str, el: etree._Element, links: dict[str, etree._Element],
                 parent_joint: dict[str, str]) -> tuple[str, str]:
    """One joint's type, numbers, links, limits and axis; returns its (parent, child) links."""
    jtype = el.get("type")
    if jtype not in SUPPORTED:
        raise URDFError(path, f"joint '{name}' has unsupported type '{jtype}'", el.sourceline)
    _check_joint_numbers(path, name, el)
    parent_el, child_el = el.find("parent"), el.find("child")
    if parent_el is None or child_el is None:
        raise URDFError(path, f"joint '{name}' lacks <parent> or <child>", el.sourceline)
    parent, child = parent_el.get("link"), child_el.get("link")
    for role, link in (("parent", parent), ("child", child)):
        if link not in links:
            raise URDFError(path, f"joint '{name}' {role} link '{link}' is not defined", el.sourceline)
    if child in parent_joint:
        raise URDFError(path, f"link '{child}' has two parent joints ('{parent_joint[child]}', '{name}')",
                        el.sourceline)
    if jtype in ("revolute", "prismatic"):
        limit = el.find("limit")
        if limit is None or limit.get("lower") is None or limit.get("upper") is None:
            raise URDFError(path, f"{jtype} joint '{name}' has no <limit lower upper>", el.sourceline)
        lo = _number(path, limit, "lower", f"joint '{name}'")
        hi = _number(path, limit, "upper", f"joint '{name}'")
        if not lo <= hi:
            raise URDFError(path, f"joint '{name}' has lower limit {lo} > upper {hi}", limit.sourceline)
    if jtype in MOVABLE:
        axis = el.find("axis")
        if axis is not None:
            vals = _numbers(path, axis, "xyz", f"joint '{name}'", 3)
            if vals is not None and sum(v * v for v in vals) < 1e-12:
                raise URDFError(path, f"joint '{name}' has a zero axis <axis xyz=\"{axis.get('xyz')}\">",
                                axis.sourceline)
    return parent, child


def _read_joints(path: Path, robot: etree._Element, links: dict[str, etree._Element]
                 ) -> tuple[dict[str, etree._Element], dict[str, str], dict[str, list[str]]]:
    """(joints by name, parent joint per child link, child links per link); mimics resolved."""
    joints: dict[str, etree._Element] = {}
    parent_joint: dict[str, str] = {}
    children: dict[str, list[str]] = defaultdict(list)
    for el in robot.findall("joint"):
        name = el.get("name")
        if not name:
            raise URDFError(path, "a <joint> has no name", el.sourceline)
        if name in joints:
            raise URDFError(path, f"duplicate joint name '{name}'", el.sourceline)
        parent, child = _check_joint(path, name, el, links, parent_joint)
        joints[name] = el
        parent_joint[child] = name
        children[parent].append(child)
    for name, el in joints.items():
        mimic = el.find("mimic")
        if mimic is not None and mimic.get("joint") not in joints:
            raise URDFError(path, f"joint '{name}' mimics unknown joint '{mimic.get('joint')}'", mimic.sourceline)
    return joints, parent_joint, children


def _tree_root(path: Path, links: dict[str, etree._Element], parent_joint: dict[str, str],
               children: dict[str, list[str]]) -> str:
    """The one root link, after checking that every link hangs below it (no cycle, no forest)."""
    roots = [n for n in links if n not in parent_joint]
    if not roots:
        raise URDFError(path, "kinematic cycle: every link has a parent joint")
    if len(roots) > 1:
        raise URDFError(path, f"more than one root link (not a tree): {', '.join(sorted(roots))}")
    seen, stack = set(), [roots[0]]
    while stack:
        n = stack.pop()
        seen.add(n)
        stack.extend(children[n])
    if len(seen) != len(links):
        cyc = sorted(set(links) - seen)
        raise URDFError(path, f"kinematic cycle through links: {', '.join(cyc)}")
    return roots[0]


def _check_mesh_files(path: Path, robot: etree._Element) -> None:
    for el in robot.iter("mesh"):
        fname = el.get("filename")
        if not fname:
            raise URDFError(path, "a <mesh> has no filename", el.sourceline)
        if not resolve_mesh_path(fname, path).is_file():
            raise URDFError(path, f"mesh file not found: '{fname}'", el.sourceline)


def read_urdf_tree(path: Path, check_meshes: bool = True) -> URDFTree:
    """Parse and check a URDF: XML, names, tree shape, joint limits, mesh files."""
    path = Path(path)
    xml = _parse_xml(path)
    robot = xml.getroot()
    links = _read_links(path, robot)
    joints, parent_joint, children = _read_joints(path, robot, links)
    root = _tree_root(path, links, parent_joint, children)
    if check_meshes:
        _check_mesh_files(path, robot)
    return URDFTree(path=path.resolve(), xml=xml, root_link=root, parent_joint=parent_joint,
                    joints=joints, links=links)


def subtree_links(tree: URDFTree, link: str) -> set[str]:
    """``link`` and all its descendants."""
    kids: dict[str, list[str]] = defaultdict(list)
    for child, j in tree.parent_joint.items():
        kids[tree.joints[j].find("parent").get("link")].append(child)
    out, stack = set(), [link]
    while stack:
        n = stack.pop()
        out.add(n)
        stack.extend(kids[n])
    return out


def rewrite_urdf(
    tree: URDFTree,
    dst: Path,
    *,
    root_link: str | None = None,
    remove_subtrees_at: tuple[str, ...] = (),
    robot_name: str | None = None,
    header: str | None = None,
    strip_visuals: bool = False,
) -> bytes:
    """Write a pruned copy of a URDF: keep ``root_link``'s subtree minus the subtrees below the
    joints in ``remove_subtrees_at``. Mesh paths are rewritten relative to ``dst`` so the copy
    still finds them; a mimic whose leader is removed becomes an independent joint.
    Returns the bytes written (deterministic for the same input)."""
    keep = subtree_links(tree, root_link or tree.root_link)
    for jname in remove_subtrees_at:
        if jname not in tree.joints:
            raise URDFError(tree.path, f"no joint '{jname}' to remove")
        keep -= subtree_links(tree, tree.joints[jname].find("child").get("link"))
    xml = etree.fromstring(etree.tostring(tree.xml.getroot()))  # deep copy
    removed_joints = set()
    for el in list(xml):
        if el.tag == "link" and el.get("name") not in keep:
            xml.remove(el)
        elif el.tag == "joint" and not (
            el.find("child").get("link") in keep and el.find("parent").get("link") in keep
        ):
            removed_joints.add(el.get("name"))
            xml.remove(el)
    for el in list(xml):
        if el.tag == "transmission":
            names = {j.get("name") for j in el.findall("joint")}
            if names & removed_joints:
                xml.remove(el)
        elif el.tag == "joint":
            mimic = el.find("mimic")
            if mimic is not None and mimic.get("joint") in removed_joints:
                el.remove(mimic)
    if strip_visuals:  # physics-only copy: SAPIEN needs a render device to parse visuals
        for link in xml.findall("link"):
            for vis in link.findall("visual"):
                link.remove(vis)
        for mat in xml.findall("material"):
            xml.remove(mat)
    dst = Path(dst)
    for el in xml.iter("mesh"):
        src = resolve_mesh_path(el.get("filename"), tree.path).resolve()
        el.set("filename", Path(os.path.relpath(src, dst.parent.resolve())).as_posix())
    if robot_name:
        xml.set("name", robot_name)
    if header:
        xml.addprevious(etree.Comment(f" {header} "))
    data = etree.tostring(xml.getroottree(), pretty_print=True, xml_declaration=True, encoding="utf-8")
    atomic_write(dst, data)
    return data
