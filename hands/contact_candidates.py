#!/usr/bin/env python
"""Write the ``contact_candidates:`` block of the four base hands' ``spec.yaml``.

    python hands/contact_candidates.py           # (re)write the blocks
    python hands/contact_candidates.py --check   # exit 1 if a committed block differs

Contact candidates are the points where grasp synthesis (``ggn_bench/data``) may put a
contact: a few points per link on the link's palmar (inner) surface, in the link frame. They
are computed from the collision geometry of the shipped URDF, deterministically:

* inner direction of a link, in its own frame: for a link behind a flexion joint (any
  actuated joint that is not an abduction joint), the side that closing the joint sweeps
  forward, with "closing" decided exactly as the protocol's squeeze controller decides it
  (joint axis x link direction, signed towards an object centred ``TARGET_DEPTH`` in front of
  the palm, at the open hand). Links behind a fixed joint inherit their parent's inner
  direction; the palm and links behind abduction joints use the palm normal (+z of the
  canonical palm frame).
* points: dense seeded samples of the link's collision surface whose outward normal is within
  ``MAX_ANGLE_DEG`` of the inner direction and that lie within ``BAND`` of the link's most
  inner point along it (the exposed pad, not a recessed face behind it), reduced by
  farthest-point sampling to
  ``PER_PHALANX`` points (``PER_PALM`` for the root link), rounded to 0.1 mm. Links whose
  inner-facing area is under ``MIN_AREA`` (knuckle hubs, wrist blocks) get none.

Finger-removal variants inherit the candidates of their remaining links automatically.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np
import torch
import trimesh

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from ggn_bench.hands.model import HandModel, farthest_point_sample  # noqa: E402
from ggn_bench.hands.names import PAPER_ORDER  # noqa: E402
from ggn_bench.hands.spec import load_spec  # noqa: E402

HANDS = PAPER_ORDER
TARGET_DEPTH = 0.06  # m in front of the palm: where the squeeze controller's object centre sits
MAX_ANGLE_DEG = 50.0
PER_PHALANX = 4
PER_PALM = 8
DENSE = 4000
BAND = 0.005  # m
MIN_AREA = 0.5e-4  # m^2
HEADER = "# Contact candidates (link frame, m): written by hands/contact_candidates.py; do not edit."
BLOCK_RE = re.compile(rf"\n*{re.escape(HEADER)}\ncontact_candidates:\n(?:  .*\n)*|\ncontact_candidates:.*\n(?:  .*\n)*")


def inner_directions(hand: HandModel) -> dict[str, np.ndarray]:
    """Unit inner direction of every graph node, in the node's link frame."""
    q = torch.as_tensor(hand.open_q[None], dtype=torch.float64)
    palm = torch.eye(4, dtype=torch.float64)[None]  # express every frame in the palm frame
    frames = hand.forward_kinematics(q, hand.root_pose_from_palm(palm))[0].numpy()
    target = np.array([0.0, 0.0, TARGET_DEPTH])
    palm_z = np.array([0.0, 0.0, 1.0])
    out: dict[str, np.ndarray] = {}
    for name in hand.graph.node_names:  # breadth-first: parents first
        k = hand.link_names.index(name)
        R, p = frames[k, :3, :3], frames[k, :3, 3]
        joint = hand._tree.parent_joint.get(name) if name != hand.root_link else None
        if joint in hand.actuated_joint_names and joint not in hand.spec.abduction_joints:
            n = np.cross(hand.joint_axis(joint), hand.spec.link_dir(joint))
            d = n if (R @ n) @ (target - p) >= 0 else -n
        elif joint is not None and joint not in hand.movable_joint_names:
            parent = hand._joints_urdf[joint].parent
            while parent not in out and parent != hand.root_link:
                parent = hand._joints_urdf[hand._tree.parent_joint[parent]].parent
            Rp = frames[hand.link_names.index(parent), :3, :3]
            d = R.T @ (Rp @ out[parent]) if parent in out else R.T @ palm_z
        else:
            d = R.T @ palm_z
        out[name] = d / np.linalg.norm(d)
    return out


def link_candidates(mesh: trimesh.Trimesh, inner: np.ndarray, k: int, seed: int) -> np.ndarray:
    pts, faces = trimesh.sample.sample_surface(mesh, DENSE, seed=seed)
    facing = mesh.face_normals @ inner >= np.cos(np.radians(MAX_ANGLE_DEG))
    if mesh.area_faces[facing].sum() < MIN_AREA:
        return np.zeros((0, 3))
    pts = np.asarray(pts)
    height = pts @ inner
    keep = facing[faces] & (height >= height[facing[faces]].max() - BAND)
    if keep.sum() < k:
        return np.zeros((0, 3))
    sel = pts[keep]
    start = int(np.argmax(sel @ inner))  # begin at the most palmar point
    return np.unique(np.round(farthest_point_sample(sel, k, start), 4), axis=0)


def candidates(hand: HandModel) -> dict[str, np.ndarray]:
    dirs = inner_directions(hand)
    out = {}
    for i, name in enumerate(hand.graph.node_names):
        mesh = hand._collision_mesh(name)
        if mesh is None:
            continue
        k = PER_PALM if name == hand.root_link else PER_PHALANX
        pts = link_candidates(mesh, dirs[name], k, seed=i)
        if len(pts):
            out[name] = pts
    return out


def render_block(cands: dict[str, np.ndarray]) -> str:
    def num(v: float) -> str:
        s = f"{v:.4f}".rstrip("0").rstrip(".")
        return "0" if s in ("-0", "") else s

    lines = [HEADER, "contact_candidates:"]
    for link, pts in cands.items():
        body = ", ".join("[" + ", ".join(num(v) for v in p) + "]" for p in pts)
        lines.append(f"  '{link}': [{body}]")
    return "\n".join(lines) + "\n"


def updated_text(spec_path: Path) -> str:
    text = spec_path.read_text()
    base = BLOCK_RE.sub("\n", text).rstrip("\n") + "\n"
    spec = load_spec(spec_path).replace(contact_candidates={})
    return base + render_block(candidates(HandModel(spec)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a spec's block is out of date")
    args = ap.parse_args(argv)
    stale = []
    for name in HANDS:
        path = HERE / name / "spec.yaml"
        new = updated_text(path)
        if new != path.read_text():
            stale.append(path)
            if not args.check:
                path.write_text(new)
    for p in stale:
        print(f"{'stale' if args.check else 'wrote'} {p}")
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    sys.exit(main())
