"""Distal phalanx removal: ``<hand>_wo_f<k>d``, a finger one link shorter.

The distal link is the child of the last movable joint on the path from the finger's root
joint to its tip link; that joint and everything below it (the distal link, a fixed tip frame)
are cut, and their spec entries go (contact candidates, open values, ...). The finger stays,
with its other joints: its tip becomes the point where the distal joint was, i.e. ``tip_link``
is the distal joint's parent link and ``tip_point`` that joint's origin in it. A finger with a
single movable joint has no distal link to spare (remove it whole with ``_wo_f<k>``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from ggn_bench.errors import HandError
from ggn_bench.hands.derive import Target, pruned, rounded
from ggn_bench.hands.spec import FingerSpec, HandSpec
from ggn_bench.hands.urdf import MOVABLE, URDFTree, read_urdf_tree, subtree_links


def finger_path(tree: URDFTree, finger: FingerSpec) -> list[str]:
    """Joints from the finger's root joint down to its tip link, in order."""
    top = tree.joints[finger.root_joint].find("child").get("link")
    path, link = [], finger.tip_link
    while True:
        joint = tree.parent_joint.get(link)
        if joint is None:
            raise HandError(f"finger {finger.id}: tip_link '{finger.tip_link}' is not below its root joint "
                            f"'{finger.root_joint}' in {tree.path}")
        path.append(joint)
        if link == top:
            return path[::-1]
        link = tree.joints[joint].find("parent").get("link")


def distal_joint(tree: URDFTree, spec: HandSpec, finger: FingerSpec, name: str | None = None) -> str:
    """The last movable joint of the finger's chain (the distal link is its child)."""
    movable = [j for j in finger_path(tree, finger) if tree.joints[j].get("type") in MOVABLE]
    if len(movable) < 2:
        raise HandError(f"hand '{name or spec.name}': finger {finger.id} ({finger.name}) has {len(movable)} movable "
                        f"joint(s) from '{finger.root_joint}' to '{finger.tip_link}': removing its distal link "
                        f"would leave no finger; remove it whole with {spec.name}_wo_{finger.id.lower()}")
    return movable[-1]


def remove_distal(parent: HandSpec, fingers: Sequence[str], target: Target) -> HandSpec:
    """Write the hand with the distal link of each finger in ``fingers`` removed."""
    tree = read_urdf_tree(parent.urdf)
    chosen = [parent.finger(f) for f in fingers]
    cut: dict[str, str] = {}  # finger id -> distal joint
    for f in chosen:
        if f.root_joint not in tree.joints:
            raise HandError(f"{parent.spec_path}: finger {f.id} root joint '{f.root_joint}' not in {parent.urdf}")
        cut[f.id] = distal_joint(tree, parent, f, target.name)
    gone_links: set[str] = set()
    for j in cut.values():
        gone_links |= subtree_links(tree, tree.joints[j].find("child").get("link"))
    gone_joints = {j for child, j in tree.parent_joint.items() if child in gone_links}
    label = ", ".join(f"{f.id} ({f.name}) without its distal link '{tree.joints[cut[f.id]].find('child').get('link')}'"
                      for f in chosen)
    target.write_urdf(tree, f"with {label}", remove_subtrees_at=tuple(cut.values()))

    def new_tip(f: FingerSpec) -> FingerSpec:
        if f.id not in cut:
            return f
        joint = tree.joints[cut[f.id]]
        origin = joint.find("origin")
        xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()] if origin is not None else [0.0] * 3
        return dataclasses.replace(f, tip_link=joint.find("parent").get("link"),
                                   tip_point=tuple(rounded(v) for v in xyz))

    variant = parent.replace(
        **target.variant_fields(),
        description=f"{parent.description} with {label}",
        fingers=tuple(new_tip(f) for f in parent.fingers),
        **pruned(parent, gone_links, gone_joints),
        locked_q={k: v for k, v in parent.locked_q.items() if k not in gone_joints},
    )
    return target.write_spec(variant)
