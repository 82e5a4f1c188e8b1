#!/usr/bin/env python
"""Write the four shipped hand descriptions (URDF) from published kinematics.

    python hands/build_descriptions.py           # (re)write the four URDF files
    python hands/build_descriptions.py --check   # exit 1 if a committed file differs

Each hand is described below by tables of kinematic facts (link and joint names, joint
types, parent/child, origins, axes, limits, ``<mimic>`` tags) read off the model used by the
multi-hand grasping literature, written here with the reference's own literal values and in
the reference's joint order (which defines the actuated-joint order downstream). Geometry is
primitive (box, cylinder, sphere), except Barrett's: the convex hulls of its reference
collision meshes (``hands/barrett/collision/``, written once by ``hands/reference_hulls.py``
from the reference meshes, BSD-3-Clause), which is exactly what a simulator collides for those
meshes. The visual of a link is the same set of shapes as its collision. Sizes fitted to meshes
were measured once, offline, on the reference collision meshes in their link frame (trimesh
vertex bounds, rounded outward to 0.1 mm) and are written below as constants; running this
script reads nothing but itself and the hull files.

Every link gets an ``<inertial>``: mass = shape volume x 1000 kg/m^3 (overlaps between
shapes of one link are counted twice), at least 0.01 kg; inertia = the exact tensor of
the shapes about the centre of mass (box / cylinder / sphere formulas, signed tetrahedra for
a hull, parallel-axis theorem), each principal moment at least 1e-6 kg m^2. Links without
geometry in the reference get 0.01 kg and 1e-6 kg m^2 at their origin. The reference masses
and inertias (several are placeholders, e.g. 1 kg m^2 on a 3 kg Barrett palm) are not used;
joint dynamics tags (damping/friction) are not written: the simulator sets the drives.

Shape choices per hand
----------------------
* Barrett BH-282 (every reference collision is a mesh): the convex hull of each mesh at the
  reference's collision origin. Primitives fitted to the meshes (a disc and boxes for the
  palm, hub cylinders and boxes for the knuckles and fingers, two 45-degree boxes per
  fingertip) were shipped before and held 33 % of heuristic grasps against 88 % on the
  reference meshes (docs/hands-physics.md).
* Allegro v4 (right): the reference collision is already primitive (boxes, tip spheres
  r 12 mm); kept as is.
* Shadow Hand: the reference collision boxes are kept as is (note they are thinner than the
  real phalanges: 8 mm against ~20 mm for the F3/F2 meshes, as in the reference that the
  published evaluations simulate). The distal meshes (``distal_ellipsoid.obj`` for ff, rf and
  th; ``F1.obj`` for mf and lf; scale 0.1) are replaced by one box each, fitted to the mesh
  bounds *where the reference places them*. These OBJ files were exported from Blender with
  +Y up, so the reference's pads stand out along +y of the link frame, 8-32 mm off the
  finger's axis, instead of running along it (+z, the tip frames at z = 26 mm). The
  literature simulates them that way: DRO-Grasp loads the meshes as stored
  (``utils/hand_model.py``, trimesh without a transform), and neither Isaac Gym nor SAPIEN
  rotates an OBJ. Upright boxes (the real hand's pads) were shipped before; on a fixed set of
  700 Shadow grasps they held 8.0 % against the reference's 5.0 %, the boxes in the
  reference's place 5.9 % (docs/hands-physics.md).
* LEAP (right): the reference collision boxes are kept as is; each fingertip mesh
  (``white_tip.obj``, ``white_tip_thumb.obj``; a convex pad filling 84 % of its bounds) is
  replaced by three boxes: its straight part and two slabs of its rounded end.

Joints: every revolute joint gets ``<limit lower upper effort velocity>``; where the reference
gives no usable effort/velocity (Allegro writes effort="0" velocity="0" as placeholders) the
values 10 N m and 3 rad/s are written instead. Numbers computed here are written with
``%.6g`` (geometry falls back to more digits if that moved a value by more than 1e-9 m), so
two runs give byte-identical files.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

HANDS_DIR = Path(__file__).resolve().parent

DENSITY = 1000.0  # kg/m^3
MIN_MASS = 0.01  # kg
MIN_INERTIA = 1e-6  # kg m^2
DEFAULT_EFFORT = "10"
DEFAULT_VELOCITY = "3"

# --------------------------------------------------------------------------------------------
# small deterministic 3x3 algebra (pure Python: same bytes on every machine)


def _rpy_matrix(rpy):
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def _matvec(m, v):
    return [m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2] for i in range(3)]


def _rot_tensor(m, t):
    """m t m^T for 3x3 tuples."""
    mt = [[sum(m[i][k] * t[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return [[sum(mt[i][k] * m[j][k] for k in range(3)) for j in range(3)] for i in range(3)]


# --------------------------------------------------------------------------------------------
# primitives


@dataclass(frozen=True)
class Prim:
    """A shape in its link's frame: box dims = (x, y, z) sizes; cylinder = (radius,
    length) along its local z; sphere = (radius,); mesh = a convex hull file under the hand's
    folder (``mesh``), written by hands/reference_hulls.py."""

    kind: str
    dims: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mesh: str = ""


def box(size, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> Prim:
    return Prim("box", tuple(float(v) for v in size), tuple(xyz), tuple(rpy))


def cyl(radius, length, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> Prim:
    return Prim("cylinder", (float(radius), float(length)), tuple(xyz), tuple(rpy))


def sphere(radius, xyz=(0.0, 0.0, 0.0)) -> Prim:
    return Prim("sphere", (float(radius),), tuple(xyz))


def hull(path, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> Prim:
    """A convex hull mesh, ``path`` relative to the hand's folder."""
    return Prim("mesh", (), tuple(xyz), tuple(rpy), path)


def box_from_bounds(lo, hi, rpy=(0.0, 0.0, 0.0)) -> Prim:
    """Box spanning [lo, hi], bounds taken in the box's own (rpy-rotated) frame."""
    size = tuple(round(b - a, 9) for a, b in zip(lo, hi, strict=True))
    centre_local = [(a + b) / 2.0 for a, b in zip(lo, hi, strict=True)]
    centre = _matvec(_rpy_matrix(rpy), centre_local)
    return box(size, tuple(round(c, 9) for c in centre), rpy)


def _shift(lo, hi, offset):
    return (
        tuple(round(a + o, 9) for a, o in zip(lo, offset, strict=True)),
        tuple(round(b + o, 9) for b, o in zip(hi, offset, strict=True)),
    )


# --------------------------------------------------------------------------------------------
# kinematics tables


@dataclass(frozen=True)
class Joint:
    """One joint, every value the reference's literal text (whitespace normalised)."""

    name: str
    type: str
    parent: str
    child: str
    xyz: str
    rpy: str
    axis: str | None = None
    lower: str | None = None
    upper: str | None = None
    effort: str | None = None
    velocity: str | None = None
    mimic: tuple[str, str | None, str | None] | None = None  # (joint, multiplier, offset)


J = Joint


@dataclass(frozen=True)
class Hand:
    key: str  # folder and file stem under hands/
    robot_name: str
    header: str
    links: tuple[str, ...]
    joints: tuple[Joint, ...]
    geometry: dict  # link -> tuple[Prim, ...]
    color: str  # rgba of the visuals
    # link -> (mass, centre of mass xyz, (ixx, iyy, izz)): the reference's own inertial, written
    # instead of the one computed from the shapes (see the hand's table for why)
    inertials: dict = field(default_factory=dict)


# ---- Barrett BH-282 -----------------------------------------------------------------------
# Reference: barrett_adagrasp/model.urdf (xacro output of RobotnikAutomation
# barrett_hand_common, bh_alone.urdf.xacro), as used by GenDexGrasp / DRO-Grasp / CMapDataset.

BARRETT_HEADER = """\
Barrett BH-282 hand.
Generated by hands/build_descriptions.py from published kinematics; do not edit by hand,
rerun the script. Kinematics (link and joint names, origins, axes, limits, mimic tags) from
the Barrett hand description of RobotnikAutomation barrett_hand_common
(barrett_hand_description, BSD-3-Clause, Copyright (c) 2015 Robotnik Automation), as used by
AdaGrasp, GenDexGrasp and DRO-Grasp. Collision and visual geometry: the convex hulls of that
description's collision meshes (collision/, written by hands/reference_hulls.py; licence in
collision/LICENSE). Masses and inertias are the reference's own (placeholders, kept because
the literature simulates them)."""

BARRETT_LINKS = (
    "bh_base_link", "bh_finger_31_link", "bh_finger_32_link", "bh_finger_33_link",
    "bh_finger_11_link", "bh_finger_12_link", "bh_finger_13_link", "bh_finger_21_link",
    "bh_finger_22_link", "bh_finger_23_link",
)  # fmt: skip

BARRETT_JOINTS = (
    J("bh_j31_joint", "fixed", "bh_base_link", "bh_finger_31_link", "0 0 0.0252", "0 0 -1.570796327"),
    J("bh_j32_joint", "revolute", "bh_finger_31_link", "bh_finger_32_link", "-0.05 0 0.0339", "1.5708 -8.8281E-17 0",
      "0 0 -1", "0.0", "2.44", "30.0", "2.0"),
    J("bh_j33_joint", "revolute", "bh_finger_32_link", "bh_finger_33_link", "-0.069936 0.003 0", "0 0 0",
      "0 0 -1", "0.0", "0.84", "30.0", "2.0", ("bh_j32_joint", "0.344262295082", None)),
    J("bh_j11_joint", "revolute", "bh_base_link", "bh_finger_11_link", "-0.025 0 0.0252", "0 0 1.5708",
      "0 0 -1", "0", "3.1416", "30.0", "2.0"),
    J("bh_j12_joint", "revolute", "bh_finger_11_link", "bh_finger_12_link", "-0.05 0 0.0339", "1.5708 0 0",
      "0 0 -1", "0.0", "2.44", "30.0", "2.0"),
    J("bh_j13_joint", "revolute", "bh_finger_12_link", "bh_finger_13_link", "-0.069936 0.003 0", "0 0 0",
      "0 0 -1", "0.0", "0.84", "30.0", "2.0", ("bh_j12_joint", "0.344262295082", None)),
    J("bh_j21_joint", "revolute", "bh_base_link", "bh_finger_21_link", "0.025 0 0.0252", "0 0 1.5708",
      "0 0 1", "0", "3.1416", "30.0", "2.0", ("bh_j11_joint", "1", None)),
    J("bh_j22_joint", "revolute", "bh_finger_21_link", "bh_finger_22_link", "-0.05 0 0.0339", "1.5708 -8.8281E-17 0",
      "0 0 -1", "0.0", "2.44", "30.0", "2.0"),
    J("bh_j23_joint", "revolute", "bh_finger_22_link", "bh_finger_23_link", "-0.069936 0.003 0", "0 0 0",
      "0 0 -1", "0.0", "0.84", "30.0", "2.0", ("bh_j22_joint", "0.344262295082", None)),
)  # fmt: skip

# Collision: the convex hull of each reference collision mesh (hands/reference_hulls.py),
# which is what a simulator collides for a URDF mesh (SAPIEN's loader, Isaac Gym's default),
# at the reference's collision origins. Primitives fitted to these meshes held 33 % of heuristic
# grasps against 88 % on the reference (docs/hands-physics.md).
# Inertials: the reference's (barrett_adagrasp/model.urdf), placeholders as they are: 3 kg and
# 1 kg m^2 for the palm, 0.1 kg and 0.01 kg m^2 for every finger link (about 100 times a real
# phalanx's inertia). The literature simulates these (DRO-Grasp loads the URDF's inertials), and
# they decide outcomes: the same grasps held 82.5 % with them and 14.5 % with inertias computed
# from the hulls (docs/hands-physics.md), so the shipped hand keeps them.
_BH_FINGER_INERTIAL = (0.1, (0.0, 0.0, 0.0), (0.01, 0.01, 0.01))
_BH_KNUCKLE_INERTIAL = (0.1, (-0.046, 0.0, 0.0), (0.01, 0.01, 0.01))
BARRETT_INERTIALS = {
    "bh_base_link": (3.0, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)),
    "bh_finger_31_link": _BH_KNUCKLE_INERTIAL,
    "bh_finger_11_link": _BH_KNUCKLE_INERTIAL,
    "bh_finger_21_link": _BH_KNUCKLE_INERTIAL,
    **{f"bh_finger_{k}_link": _BH_FINGER_INERTIAL for k in (12, 13, 22, 23, 32, 33)},
}

BARRETT_GEOMETRY = {
    "bh_base_link": (hull("collision/palm_282.obj"),),
    "bh_finger_31_link": (hull("collision/knuckle_fixed.obj", xyz=(-0.04, 0.0, 0.0)),),
    "bh_finger_11_link": (hull("collision/knuckle.obj"),),
    "bh_finger_21_link": (hull("collision/knuckle.obj"),),
    "bh_finger_12_link": (hull("collision/finger.obj"),),
    "bh_finger_22_link": (hull("collision/finger.obj"),),
    "bh_finger_32_link": (hull("collision/finger.obj"),),
    "bh_finger_13_link": (hull("collision/finger_tip.obj"),),
    "bh_finger_23_link": (hull("collision/finger_tip.obj"),),
    "bh_finger_33_link": (hull("collision/finger_tip.obj"),),
}

# ---- Allegro v4, right hand ---------------------------------------------------------------
# Reference: allegro_hand_description/allegro_hand_description_right.urdf (Wonik Robotics).

ALLEGRO_HEADER = """\
Wonik Robotics Allegro hand v4, right.
Generated by hands/build_descriptions.py from published kinematics, with primitive collision
geometry (box/cylinder/sphere, no meshes); do not edit by hand, rerun the script.
Kinematics and the primitive collision shapes from allegro_hand_description
(allegro_hand_description_right.urdf), Copyright Wonik Robotics / SimLab, BSD licence.
The reference gives effort="0" velocity="0" placeholders; effort 10, velocity 3 are written.
Masses and inertias come from the primitives (density 1000 kg/m^3)."""

ALLEGRO_LINKS = (
    "base_link", "link_0.0", "link_1.0", "link_2.0", "link_3.0", "link_3.0_tip", "link_4.0",
    "link_5.0", "link_6.0", "link_7.0", "link_7.0_tip", "link_8.0", "link_9.0", "link_10.0",
    "link_11.0", "link_11.0_tip", "link_12.0", "link_13.0", "link_14.0", "link_15.0",
    "link_15.0_tip",
)  # fmt: skip

ALLEGRO_JOINTS = (
    J("joint_0.0", "revolute", "base_link", "link_0.0", "0 0.0435 -0.001542", "-0.08726646255 0 0",
      "0 0 1", "-0.47", "0.47", "0", "0"),
    J("joint_1.0", "revolute", "link_0.0", "link_1.0", "0 0 0.0164", "0 0 0", "0 1 0", "-0.196", "1.61", "0", "0"),
    J("joint_2.0", "revolute", "link_1.0", "link_2.0", "0 0 0.054", "0 0 0", "0 1 0", "-0.174", "1.709", "0", "0"),
    J("joint_3.0", "revolute", "link_2.0", "link_3.0", "0 0 0.0384", "0 0 0", "0 1 0", "-0.227", "1.618", "0", "0"),
    J("joint_3.0_tip", "fixed", "link_3.0", "link_3.0_tip", "0 0 0.0267", "0 0 0"),
    J("joint_4.0", "revolute", "base_link", "link_4.0", "0 0 0.0007", "0.0 0 0", "0 0 1", "-0.47", "0.47", "0", "0"),
    J("joint_5.0", "revolute", "link_4.0", "link_5.0", "0 0 0.0164", "0 0 0", "0 1 0", "-0.196", "1.61", "0", "0"),
    J("joint_6.0", "revolute", "link_5.0", "link_6.0", "0 0 0.054", "0 0 0", "0 1 0", "-0.174", "1.709", "0", "0"),
    J("joint_7.0", "revolute", "link_6.0", "link_7.0", "0 0 0.0384", "0 0 0", "0 1 0", "-0.227", "1.618", "0", "0"),
    J("joint_7.0_tip", "fixed", "link_7.0", "link_7.0_tip", "0 0 0.0267", "0 0 0"),
    J("joint_8.0", "revolute", "base_link", "link_8.0", "0 -0.0435 -0.001542", "0.08726646255 0 0",
      "0 0 1", "-0.47", "0.47", "0", "0"),
    J("joint_9.0", "revolute", "link_8.0", "link_9.0", "0 0 0.0164", "0 0 0", "0 1 0", "-0.196", "1.61", "0", "0"),
    J("joint_10.0", "revolute", "link_9.0", "link_10.0", "0 0 0.054", "0 0 0", "0 1 0", "-0.174", "1.709", "0", "0"),
    J("joint_11.0", "revolute", "link_10.0", "link_11.0", "0 0 0.0384", "0 0 0", "0 1 0", "-0.227", "1.618", "0", "0"),
    J("joint_11.0_tip", "fixed", "link_11.0", "link_11.0_tip", "0 0 0.0267", "0 0 0"),
    J("joint_12.0", "revolute", "base_link", "link_12.0", "-0.0182 0.019333 -0.045987",
      "0 -1.65806278845 -1.5707963259", "-1 0 0", "0.263", "1.396", "0", "0"),
    J("joint_13.0", "revolute", "link_12.0", "link_13.0", "-0.027 0.005 0.0399", "0 0 0",
      "0 0 1", "-0.105", "1.163", "0", "0"),
    J("joint_14.0", "revolute", "link_13.0", "link_14.0", "0 0 0.0177", "0 0 0", "0 1 0", "-0.189", "1.644", "0", "0"),
    J("joint_15.0", "revolute", "link_14.0", "link_15.0", "0 0 0.0514", "0 0 0", "0 1 0", "-0.162", "1.719", "0", "0"),
    J("joint_15.0_tip", "fixed", "link_15.0", "link_15.0_tip", "0 0 0.0423", "0 0 0"),
)  # fmt: skip

# The reference collision shapes (already primitive), unchanged.
_al_w = (0.0196, 0.0275)  # finger link cross-section (x, y)
_al_base = (box((0.0408, 0.1130, 0.095), (-0.0093, 0.0, -0.0475)),)
_al_l0 = (box((*_al_w, 0.0164), (0.0, 0.0, 0.0082)),)
_al_l1 = (box((*_al_w, 0.054), (0.0, 0.0, 0.027)),)
_al_l2 = (box((*_al_w, 0.0384), (0.0, 0.0, 0.0192)),)
_al_l3 = (box((*_al_w, 0.0267), (0.0, 0.0, 0.01335)),)
_al_tip = (sphere(0.012),)

ALLEGRO_GEOMETRY = {
    "base_link": _al_base,
    "link_0.0": _al_l0, "link_1.0": _al_l1, "link_2.0": _al_l2, "link_3.0": _al_l3,
    "link_3.0_tip": _al_tip,
    "link_4.0": _al_l0, "link_5.0": _al_l1, "link_6.0": _al_l2, "link_7.0": _al_l3,
    "link_7.0_tip": _al_tip,
    "link_8.0": _al_l0, "link_9.0": _al_l1, "link_10.0": _al_l2, "link_11.0": _al_l3,
    "link_11.0_tip": _al_tip,
    "link_12.0": (box((0.0358, 0.034, 0.0455), (-0.0179, 0.009, 0.0145)),),
    "link_13.0": (box((*_al_w, 0.0177), (0.0, 0.0, 0.00885)),),
    "link_14.0": (box((*_al_w, 0.0514), (0.0, 0.0, 0.0257)),),
    "link_15.0": (box((*_al_w, 0.0423), (0.0, 0.0, 0.02115)),),
    "link_15.0_tip": _al_tip,
}  # fmt: skip

# ---- Shadow Dexterous Hand (22 DoF, rooted at palm) ---------------------------------------
# Reference: sr_grasp_description/urdf/shadowhand.urdf without the links forearm and wrist
# and the joints WRJ2 and WRJ1.

SHADOW_HEADER = """\
Shadow Dexterous Hand, 22 DoF, rooted at the palm (no forearm, wrist, WRJ2 or WRJ1).
Generated by hands/build_descriptions.py from published kinematics, with primitive collision
geometry (box/cylinder/sphere, no meshes); do not edit by hand, rerun the script.
Kinematics and the collision boxes from sr_grasp_description (Shadow Robot Company,
shadowhand.urdf; its package.xml states the licence as "Private") as used by GenDexGrasp
and DRO-Grasp; the distal pads are boxes fitted by this project to the reference's pad meshes,
where the reference places them (off the finger's axis along +y, as it simulates them). Only
kinematic parameters are reproduced, no meshes.
Masses and inertias come from the primitives (density 1000 kg/m^3)."""

SHADOW_LINKS = (
    "palm",
    "ffknuckle", "ffproximal", "ffmiddle", "ffdistal", "fftip",
    "mfknuckle", "mfproximal", "mfmiddle", "mfdistal", "mftip",
    "rfknuckle", "rfproximal", "rfmiddle", "rfdistal", "rftip",
    "lfmetacarpal", "lfknuckle", "lfproximal", "lfmiddle", "lfdistal", "lftip",
    "thbase", "thproximal", "thhub", "thmiddle", "thdistal", "thtip",
)  # fmt: skip

_sr_j4 = ("-0.43633231299858238", "0.43633231299858238")
_sr_j123 = ("0", "1.57079632679")
SHADOW_JOINTS = (
    J("FFJ4", "revolute", "palm", "ffknuckle", "0.033 0 0.095", "0 0 0", "0 -1 0", *_sr_j4, "100", "1.0"),
    J("FFJ3", "revolute", "ffknuckle", "ffproximal", "0 0 0", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("FFJ2", "revolute", "ffproximal", "ffmiddle", "0 0 0.045", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("FFJ1", "revolute", "ffmiddle", "ffdistal", "0 0 0.025", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("FFtip", "fixed", "ffdistal", "fftip", "0 0 0.026", "0 0 0"),
    J("MFJ4", "revolute", "palm", "mfknuckle", "0.011 0 0.099", "0 0 0", "0 -1 0", *_sr_j4, "100", "1.0"),
    J("MFJ3", "revolute", "mfknuckle", "mfproximal", "0 0 0", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("MFJ2", "revolute", "mfproximal", "mfmiddle", "0 0 0.045", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("MFJ1", "revolute", "mfmiddle", "mfdistal", "0 0 0.025", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("MFtip", "fixed", "mfdistal", "mftip", "0 0 0.026", "0 0 0"),
    J("RFJ4", "revolute", "palm", "rfknuckle", "-0.011 0 0.095", "0 0 0", "0 1 0", *_sr_j4, "100", "1.0"),
    J("RFJ3", "revolute", "rfknuckle", "rfproximal", "0 0 0", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("RFJ2", "revolute", "rfproximal", "rfmiddle", "0 0 0.045", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("RFJ1", "revolute", "rfmiddle", "rfdistal", "0 0 0.025", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("RFtip", "fixed", "rfdistal", "rftip", "0 0 0.026", "0 0 0"),
    J("LFJ5", "revolute", "palm", "lfmetacarpal", "-0.033 0 0.02071", "0 0 0",
      "0.573576436 0 0.819152044", "0", "0.69813170079773179", "100", "1.0"),
    J("LFJ4", "revolute", "lfmetacarpal", "lfknuckle", "0 0 0.06579", "0 0 0", "0 1 0", *_sr_j4, "100", "1.0"),
    J("LFJ3", "revolute", "lfknuckle", "lfproximal", "0 0 0", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("LFJ2", "revolute", "lfproximal", "lfmiddle", "0 0 0.045", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("LFJ1", "revolute", "lfmiddle", "lfdistal", "0 0 0.025", "0 0 0", "1 0 0", *_sr_j123, "100", "1.0"),
    J("LFtip", "fixed", "lfdistal", "lftip", "0 0 0.026", "0 0 0"),
    J("THJ5", "revolute", "palm", "thbase", "0.034 -0.0085 0.029", "0 0.785398163397 0",
      "0 0 -1.0", "-1.047", "1.047", "100", "1.0"),
    J("THJ4", "revolute", "thbase", "thproximal", "0 0 0", "0 0 0", "1.0 0 0", "0", "1.309", "100", "1.0"),
    J("THJ3", "revolute", "thproximal", "thhub", "0 0 0.038", "0 0 0", "1 0 0", "-0.2618", "0.2618", "100", "1.0"),
    J("THJ2", "revolute", "thhub", "thmiddle", "0 0 0", "0 0 0", "0 -1 0", "-0.5237", "0.5237", "100", "1.0"),
    J("THJ1", "revolute", "thmiddle", "thdistal", "0 0 0.032", "0 0 -1.570796327", "1 0 0", "0", "1.571", "100", "1.0"),
    J("thtip", "fixed", "thdistal", "thtip", "0 0 0.0275", "0 0 0"),
)  # fmt: skip

# Measured on sr_grasp_description/meshes/*.obj x 0.1 (the reference's mesh scale), as the
# reference places them (the OBJ's coordinates are the link frame's; see the docstring):
# vertex bounds in metres, rounded outward to 0.1 mm:
#   distal_ellipsoid.obj (ffdistal, rfdistal; thdistal at the reference's collision origin
#   xyz = (0, 0.002, 0.0025)): a half-ellipsoid pad, flat on its -z side.
SR_DISTAL_ELLIPSOID = ((-0.0096, 0.008, -0.0052), (0.0096, 0.032, 0.0096))
SR_THDISTAL_OFFSET = (0.0, 0.002, 0.0025)
#   F1.obj (mfdistal, lfdistal):
SR_DISTAL_F1 = ((-0.0089, 0.0022, -0.007), (0.0089, 0.0296, 0.0076))

_sr_knuckle = (box((0.005, 0.005, 0.005)),)
_sr_proximal = (box((0.008, 0.008, 0.04), (0.0, 0.0, 0.025)),)
_sr_middle = (box((0.008, 0.008, 0.015), (0.0, 0.0, 0.0125)),)
_sr_distal_e = (box_from_bounds(*SR_DISTAL_ELLIPSOID),)
_sr_distal_f1 = (box_from_bounds(*SR_DISTAL_F1),)

SHADOW_GEOMETRY = {
    "palm": (box((0.05, 0.02, 0.07), (0.005, 0.0, 0.035)),),
    "ffknuckle": _sr_knuckle, "ffproximal": _sr_proximal, "ffmiddle": _sr_middle,
    "ffdistal": _sr_distal_e,
    "mfknuckle": _sr_knuckle, "mfproximal": _sr_proximal, "mfmiddle": _sr_middle,
    "mfdistal": _sr_distal_f1,
    "rfknuckle": _sr_knuckle, "rfproximal": _sr_proximal, "rfmiddle": _sr_middle,
    "rfdistal": _sr_distal_e,
    "lfmetacarpal": (box((0.008, 0.008, 0.03), (0.0, 0.0, 0.04)),),
    "lfknuckle": _sr_knuckle, "lfproximal": _sr_proximal, "lfmiddle": _sr_middle,
    "lfdistal": _sr_distal_f1,
    "thbase": (box((0.001, 0.001, 0.001)),),
    "thproximal": (box((0.008, 0.008, 0.020), (0.0, 0.0, 0.019)),),
    "thhub": (box((0.001, 0.001, 0.001)),),
    "thmiddle": (box((0.008, 0.008, 0.015), (0.0, 0.0, 0.016)),),
    "thdistal": (box_from_bounds(*_shift(*SR_DISTAL_ELLIPSOID, SR_THDISTAL_OFFSET)),),
}  # fmt: skip

# ---- LEAP hand, right (rooted at palm_lower) ----------------------------------------------
# Reference: leap_hand/leap_hand_right.urdf without the empty link base and base_joint.

LEAP_HEADER = """\
LEAP hand, right, rooted at palm_lower (the reference's empty base link and base_joint,
xyz 0 0.038 0.098 rpy 0 -1.57079 0, are not included).
Generated by hands/build_descriptions.py from published kinematics, with primitive collision
geometry (box/cylinder/sphere, no meshes); do not edit by hand, rerun the script.
Kinematics and the collision boxes from the LEAP hand URDF (leap_hand_right.urdf,
https://leaphand.com); the two fingertip meshes are replaced by boxes fitted by this project.
Masses and inertias come from the primitives (density 1000 kg/m^3).

MIT License. Copyright 2023 Ananye Agarwal.
Permission is hereby granted, free of charge, to any person obtaining a copy of this software
and associated documentation files (the "Software"), to deal in the Software without
restriction, including without limitation the rights to use, copy, modify, merge, publish,
distribute, sublicense, and/or sell copies of the Software, and to permit persons to whom the
Software is furnished to do so, subject to the following conditions:
The above copyright notice and this permission notice shall be included in all copies or
substantial portions of the Software.
THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED, INCLUDING
BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND
NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM,
DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE SOFTWARE."""

LEAP_LINKS = (
    "palm_lower",
    "mcp_joint", "pip", "dip", "fingertip",
    "mcp_joint_2", "pip_2", "dip_2", "fingertip_2",
    "mcp_joint_3", "pip_3", "dip_3", "fingertip_3",
    "thumb_temp_base", "thumb_pip", "thumb_dip", "thumb_fingertip",
    "thumb_tip_head", "index_tip_head", "middle_tip_head", "ring_tip_head",
)  # fmt: skip

_lp = ("0.95", "8.48")  # effort, velocity
LEAP_JOINTS = (
    J("0", "revolute", "mcp_joint", "pip", "-0.0122 0.03810 0.01450", "-1.57079 0 1.57079",
      "0 0 -1", "-1.047", "1.047", *_lp),
    J("1", "revolute", "palm_lower", "mcp_joint", "-0.0070 0.0230 -0.0187", "1.57079 1.57079 0",
      "0 0 -1", "-0.314", "2.23", *_lp),
    J("2", "revolute", "pip", "dip", "0.015 0.0143 -0.013", "1.57079 -1.57079 0", "0 0 -1", "-0.506", "1.885", *_lp),
    J("3", "revolute", "dip", "fingertip", "0 -0.0361 0.0002", "0 0 0", "0 0 -1", "-0.366", "2.042", *_lp),
    J("4", "revolute", "mcp_joint_2", "pip_2", "-0.0122 0.0381 0.0145", "-1.57079 0 1.57079",
      "0 0 -1", "-1.047", "1.047", *_lp),
    J("5", "revolute", "palm_lower", "mcp_joint_2", "-0.0071 -0.0224 -0.0187", "1.57079 1.57079 0",
      "0 0 -1", "-0.314", "2.23", *_lp),
    J("6", "revolute", "pip_2", "dip_2", "0.015 0.0143 -0.013", "1.57079 -1.57079 0",
      "0 0 -1", "-0.506", "1.885", *_lp),
    J("7", "revolute", "dip_2", "fingertip_2", "0 -0.0361 0.0002", "0 0 0", "0 0 -1", "-0.366", "2.042", *_lp),
    J("8", "revolute", "mcp_joint_3", "pip_3", "-0.0122 0.0381 0.0145", "-1.57079 0 1.57079",
      "0 0 -1", "-1.047", "1.047", *_lp),
    J("9", "revolute", "palm_lower", "mcp_joint_3", "-0.00709 -0.0678 -0.0187", "1.57079 1.57079 0",
      "0 0 -1", "-0.314", "2.23", *_lp),
    J("10", "revolute", "pip_3", "dip_3", "0.015 0.0143 -0.013", "1.57079 -1.57079 0",
      "0 0 -1", "-0.506", "1.885", *_lp),
    J("11", "revolute", "dip_3", "fingertip_3", "0 -0.03609 0.0002", "0 0 0", "0 0 -1", "-0.366", "2.042", *_lp),
    J("12", "revolute", "palm_lower", "thumb_temp_base", "-0.0693 -0.0012 -0.0216", "0 1.57079 0",
      "0 0 -1", "-0.349", "2.094", *_lp),
    J("13", "revolute", "thumb_temp_base", "thumb_pip", "0 0.0143 -0.013", "1.57079 -1.57079 0",
      "0 0 -1", "-0.47", "2.443", *_lp),
    J("14", "revolute", "thumb_pip", "thumb_dip", "0 0.0145 -0.017", "-1.57079 0 0", "0 0 -1", "-1.20", "1.90", *_lp),
    J("15", "revolute", "thumb_dip", "thumb_fingertip", "0 0.0466 0.0002", "0 0 3.14159",
      "0 0 -1", "-1.34", "1.88", *_lp),
    J("thumb_tip", "fixed", "thumb_fingertip", "thumb_tip_head", "0 -0.06 -0.015", "0 0 0"),
    J("index_tip", "fixed", "fingertip", "index_tip_head", "0 -0.048 0.015", "0 0 0"),
    J("middle_tip", "fixed", "fingertip_2", "middle_tip_head", "0 -0.048 0.015", "0 0 0"),
    J("ring_tip", "fixed", "fingertip_3", "ring_tip_head", "0 -0.048 0.015", "0 0 0"),
)  # fmt: skip

# Measured on leap_hand/meshes/collision/*.obj, bounds in the link frame (metres, rounded
# outward to 0.1 mm); both are the same convex pad (84 % of its bounds), straight along -y and
# rounded over its last 7 mm: one box for the straight part and two for slabs of the rounded
# end (surface samples).
#   white_tip.obj (fingertip, fingertip_2, fingertip_3); whole mesh
#   (-0.0113, -0.0501, 0.0023)..(0.0097, -0.0194, 0.0267):
LEAP_WHITE_TIP = (
    ((-0.0113, -0.044, 0.0023), (0.0097, -0.0194, 0.0267)),
    ((-0.0113, -0.0475, 0.0032), (0.0088, -0.044, 0.0258)),
    ((-0.0113, -0.0501, 0.0057), (0.0063, -0.0475, 0.0233)),
)
#   white_tip_thumb.obj (thumb_fingertip); whole mesh
#   (-0.0113, -0.0621, -0.0267)..(0.0097, -0.0314, -0.0023):
LEAP_WHITE_TIP_THUMB = (
    ((-0.0113, -0.056, -0.0267), (0.0097, -0.0314, -0.0023)),
    ((-0.0113, -0.0595, -0.0258), (0.0088, -0.056, -0.0032)),
    ((-0.0113, -0.0621, -0.0233), (0.0063, -0.0595, -0.0057)),
)

# The reference collision boxes, unchanged.
_lp_palm = (
    box((0.022, 0.026, 0.034), (-0.009, 0.008, -0.011)),
    box((0.022, 0.026, 0.034), (-0.009, -0.037, -0.011)),
    box((0.022, 0.026, 0.034), (-0.009, -0.082, -0.011)),
    box((0.058, 0.02, 0.046), (-0.066, -0.078, -0.0115), (0.0, 0.0, -0.2967)),
    box((0.02, 0.12, 0.03), (-0.03, -0.035, -0.003)),
    box((0.01, 0.12, 0.02), (-0.032, -0.035, -0.024), (0.0, 0.785, 0.0)),
    box((0.024, 0.116, 0.046), (-0.048, -0.033, -0.0115)),
    box((0.044, 0.052, 0.046), (-0.078, -0.053, -0.0115)),
    box((0.004, 0.036, 0.034), (-0.098, -0.009, -0.006)),
    box((0.044, 0.056, 0.004), (-0.078, -0.003, 0.01)),
)
_lp_mcp = (
    box((0.02, 0.006, 0.034), (0.0, 0.018, 0.0147)),
    box((0.028, 0.04, 0.02), (-0.027, 0.042, 0.015)),
    box((0.034, 0.006, 0.02), (-0.0262, 0.02, 0.0146)),
    box((0.02, 0.024, 0.008), (-0.0295, 0.035, 0.029)),
    box((0.014, 0.02, 0.004), (0.0, 0.005, 0.03)),
    box((0.014, 0.02, 0.004), (0.0, 0.005, -0.001)),
)
_lp_pip = (box((0.034, 0.026, 0.022), (0.0075, -0.0002, -0.011)),)
_lp_dip = (
    box((0.016, 0.006, 0.026), (0.0, -0.02, 0.015)),
    box((0.02, 0.004, 0.034), (0.0, -0.016, 0.015)),
    box((0.014, 0.02, 0.004), (0.0, -0.0045, 0.03)),
    box((0.014, 0.02, 0.004), (0.0, -0.0045, 0.0)),
    box((0.034, 0.022, 0.026), (0.0075, -0.035, 0.015)),
)
_lp_tip = (
    box((0.02, 0.006, 0.03), (0.0, -0.017, 0.015)),
    box((0.014, 0.022, 0.004), (0.0, -0.006, 0.03)),
    box((0.014, 0.022, 0.004), (0.0, -0.006, -0.001)),
    *(box_from_bounds(*b) for b in LEAP_WHITE_TIP),  # was meshes/collision/white_tip.obj
)
_lp_thumb_pip = (
    box((0.018, 0.033, 0.004), (0.0, 0.0, -0.0015)),
    box((0.014, 0.004, 0.02), (0.0, -0.015, -0.013)),
    box((0.014, 0.004, 0.02), (0.0, 0.015, -0.013)),
)
_lp_thumb_dip = (
    box((0.02, 0.04, 0.024), (0.0, 0.0105, -0.014)),
    box((0.02, 0.004, 0.032), (0.0, 0.031, -0.015)),
    box((0.014, 0.02, 0.004), (0.0, 0.042, 0.001)),
    box((0.014, 0.02, 0.004), (0.0, 0.042, -0.029)),
    box((0.01, 0.024, 0.018), (-0.0135, 0.0175, -0.011656)),
)
_lp_thumb_tip = (
    box((0.02, 0.036, 0.024), (0.0, -0.0085, -0.015)),
    box((0.02, 0.004, 0.03), (0.0, -0.029, -0.014)),
    box((0.008, 0.024, 0.018), (0.015, -0.0175, -0.0115)),
    *(box_from_bounds(*b) for b in LEAP_WHITE_TIP_THUMB),  # was white_tip_thumb.obj
)

LEAP_GEOMETRY = {
    "palm_lower": _lp_palm,
    "mcp_joint": _lp_mcp, "pip": _lp_pip, "dip": _lp_dip, "fingertip": _lp_tip,
    "mcp_joint_2": _lp_mcp, "pip_2": _lp_pip, "dip_2": _lp_dip, "fingertip_2": _lp_tip,
    "mcp_joint_3": _lp_mcp, "pip_3": _lp_pip, "dip_3": _lp_dip, "fingertip_3": _lp_tip,
    "thumb_temp_base": _lp_pip,
    "thumb_pip": _lp_thumb_pip, "thumb_dip": _lp_thumb_dip, "thumb_fingertip": _lp_thumb_tip,
}  # fmt: skip

HANDS = (
    Hand("barrett", "bhand", BARRETT_HEADER, BARRETT_LINKS, BARRETT_JOINTS, BARRETT_GEOMETRY,
         "0.75 0.75 0.75 1", BARRETT_INERTIALS),
    Hand("allegro", "allegro_hand_right", ALLEGRO_HEADER, ALLEGRO_LINKS, ALLEGRO_JOINTS,
         ALLEGRO_GEOMETRY, "0.2 0.2 0.2 1"),
    Hand("shadow", "shadowhand", SHADOW_HEADER, SHADOW_LINKS, SHADOW_JOINTS, SHADOW_GEOMETRY,
         "0.2 0.2 0.2 1"),
    Hand("leap", "leap_right", LEAP_HEADER, LEAP_LINKS, LEAP_JOINTS, LEAP_GEOMETRY,
         "0.9 0.9 0.9 1"),
)  # fmt: skip


def _volume(p: Prim) -> float:
    if p.kind == "box":
        return p.dims[0] * p.dims[1] * p.dims[2]
    if p.kind == "cylinder":
        return math.pi * p.dims[0] ** 2 * p.dims[1]
    return 4.0 / 3.0 * math.pi * p.dims[0] ** 3


def _unit_inertia(p: Prim):
    """Principal moments per unit mass in the primitive's own frame."""
    if p.kind == "box":
        x, y, z = p.dims
        return ((y * y + z * z) / 12.0, (x * x + z * z) / 12.0, (x * x + y * y) / 12.0)
    if p.kind == "cylinder":
        r, h = p.dims
        a = (3.0 * r * r + h * h) / 12.0
        return (a, a, r * r / 2.0)
    r = p.dims[0]
    return (0.4 * r * r,) * 3


def read_hull(path: str) -> tuple[list[tuple[float, float, float]], list[tuple[int, int, int]]]:
    """Vertices and triangles of a hull OBJ under HANDS_DIR/<hand> (as reference_hulls writes it)."""
    verts, faces = [], []
    for line in Path(path).read_text().splitlines():
        if line.startswith("v "):
            verts.append(tuple(float(v) for v in line.split()[1:4]))
        elif line.startswith("f "):
            faces.append(tuple(int(v.split("/")[0]) - 1 for v in line.split()[1:4]))
    return verts, faces


def _mesh_mass(path: str):
    """(volume, centroid, second moment sum(x x^T dV) about the origin) of a closed mesh, by
    signed tetrahedra from the origin (exact for a polyhedron)."""
    verts, faces = read_hull(path)
    volume, first = 0.0, [0.0, 0.0, 0.0]
    second = [[0.0] * 3 for _ in range(3)]
    for ia, ib, ic in faces:
        a, b, c = verts[ia], verts[ib], verts[ic]
        det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
               + a[2] * (b[0] * c[1] - b[1] * c[0]))
        volume += det / 6.0
        s = [a[i] + b[i] + c[i] for i in range(3)]
        for i in range(3):
            first[i] += det / 24.0 * s[i]
            for j in range(3):
                second[i][j] += det / 120.0 * (a[i] * a[j] + b[i] * b[j] + c[i] * c[j] + s[i] * s[j])
    return volume, [f / volume for f in first], second


def _shape_mass(p: Prim, hand_dir: Path):
    """(mass, centre of mass, inertia about it) of one shape, in the link frame."""
    rot = _rpy_matrix(p.rpy)
    if p.kind != "mesh":
        m = DENSITY * _volume(p)
        u = _unit_inertia(p)
        local = [[m * u[i] if i == j else 0.0 for j in range(3)] for i in range(3)]
        return m, p.xyz, (_rot_tensor(rot, local) if any(p.rpy) else local)
    volume, centroid, second = _mesh_mass(str(hand_dir / p.mesh))
    m = DENSITY * volume
    cov = [[DENSITY * (second[i][j] - volume * centroid[i] * centroid[j]) for j in range(3)] for i in range(3)]
    trace = cov[0][0] + cov[1][1] + cov[2][2]
    local = [[(trace if i == j else 0.0) - cov[i][j] for j in range(3)] for i in range(3)]
    com = [sum(rot[i][k] * centroid[k] for k in range(3)) + p.xyz[i] for i in range(3)]
    return m, tuple(com), (_rot_tensor(rot, local) if any(p.rpy) else local)


def inertial(prims, hand_dir: Path = HANDS_DIR) -> tuple[float, tuple[float, float, float], list[list[float]]]:
    """(mass, centre of mass, inertia tensor about it in the link frame) of a link."""
    if not prims:
        return (
            MIN_MASS,
            (0.0, 0.0, 0.0),
            [[MIN_INERTIA if i == j else 0.0 for j in range(3)] for i in range(3)],
        )
    shapes = [_shape_mass(p, hand_dir) for p in prims]
    mass = sum(m for m, _, _ in shapes)
    com = tuple(sum(m * c[i] for m, c, _ in shapes) / mass for i in range(3))
    tensor = [[0.0] * 3 for _ in range(3)]
    for m, c, rot in shapes:
        d = [c[i] - com[i] for i in range(3)]
        dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        for i in range(3):
            for j in range(3):
                tensor[i][j] += rot[i][j] + m * ((dd if i == j else 0.0) - d[i] * d[j])
    if mass < MIN_MASS:  # keep the shape of the tensor, scale it with the mass
        scale = MIN_MASS / mass
        tensor = [[v * scale for v in row] for row in tensor]
        mass = MIN_MASS
    off = [abs(tensor[0][1]), abs(tensor[0][2]), abs(tensor[1][2])]
    if max(off) < 1e-15:
        # diagonal: floor each principal moment (keeps the triangle inequality)
        for i in range(3):
            tensor[i][i] = max(tensor[i][i], MIN_INERTIA)
        for i, j in ((0, 1), (0, 2), (1, 2)):
            tensor[i][j] = tensor[j][i] = 0.0
    else:
        # lower bound on the smallest principal moment (Gershgorin); lift isotropically
        low = min(
            tensor[i][i] - sum(abs(tensor[i][j]) for j in range(3) if j != i) for i in range(3)
        )
        if low < MIN_INERTIA:
            for i in range(3):
                tensor[i][i] += MIN_INERTIA - low
    return mass, com, tensor


# --------------------------------------------------------------------------------------------
# writing


def _num(v: float) -> str:
    """A computed length: %.6g unless that moves it by more than 1e-9."""
    for digits in (6, 9, 12, 17):
        s = f"{v:.{digits}g}"
        if abs(float(s) - v) <= 1e-9:
            break
    return "0" if float(s) == 0.0 else s


def _g(v: float) -> str:
    """A mass or an inertia: 6 significant digits."""
    s = f"{v:.6g}"
    return "0" if float(s) == 0.0 else s


def _vec(vs) -> str:
    return " ".join(_num(v) for v in vs)


def _geometry_xml(p: Prim) -> str:
    if p.kind == "mesh":
        return f'<mesh filename="{p.mesh}"/>'
    if p.kind == "box":
        return f'<box size="{_vec(p.dims)}"/>'
    if p.kind == "cylinder":
        return f'<cylinder radius="{_num(p.dims[0])}" length="{_num(p.dims[1])}"/>'
    return f'<sphere radius="{_num(p.dims[0])}"/>'


def _origin_xml(xyz, rpy) -> str:
    return f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'


def _comment(text: str) -> str:
    assert "--" not in text, "XML comments may not contain '--'"
    body = "\n".join(("  " + line) if line else "" for line in text.splitlines())
    return f"<!--\n{body}\n-->"


def render(hand: Hand) -> str:
    """The URDF text of one hand."""
    _validate(hand)
    out = [
        '<?xml version="1.0" encoding="utf-8"?>',
        _comment(hand.header),
        f'<robot name="{hand.robot_name}">',
    ]
    for name in hand.links:
        prims = hand.geometry.get(name, ())
        if name in hand.inertials:
            mass, com, moments = hand.inertials[name]
            t = [[moments[i] if i == j else 0.0 for j in range(3)] for i in range(3)]
        else:
            mass, com, t = inertial(prims, HANDS_DIR / hand.key)
        out.append(f'  <link name="{name}">')
        out.append("    <inertial>")
        out.append(f'      <origin xyz="{" ".join(_g(c) for c in com)}" rpy="0 0 0"/>')
        out.append(f'      <mass value="{_g(mass)}"/>')
        out.append(
            f'      <inertia ixx="{_g(t[0][0])}" ixy="{_g(t[0][1])}" ixz="{_g(t[0][2])}"'
            f' iyy="{_g(t[1][1])}" iyz="{_g(t[1][2])}" izz="{_g(t[2][2])}"/>'
        )
        out.append("    </inertial>")
        for p in prims:
            out.append("    <visual>")
            out.append(f"      {_origin_xml(p.xyz, p.rpy)}")
            out.append(f"      <geometry>{_geometry_xml(p)}</geometry>")
            out.append(
                f'      <material name="{hand.key}_grey"><color rgba="{hand.color}"/></material>'
            )
            out.append("    </visual>")
        for p in prims:
            out.append("    <collision>")
            out.append(f"      {_origin_xml(p.xyz, p.rpy)}")
            out.append(f"      <geometry>{_geometry_xml(p)}</geometry>")
            out.append("    </collision>")
        out.append("  </link>")
    for j in hand.joints:
        out.append(f'  <joint name="{j.name}" type="{j.type}">')
        out.append(f'    <parent link="{j.parent}"/>')
        out.append(f'    <child link="{j.child}"/>')
        out.append(f'    <origin xyz="{j.xyz}" rpy="{j.rpy}"/>')
        if j.type != "fixed":
            effort, velocity = j.effort, j.velocity
            if not effort or float(effort) <= 0.0 or not velocity or float(velocity) <= 0.0:
                effort, velocity = DEFAULT_EFFORT, DEFAULT_VELOCITY
            out.append(f'    <axis xyz="{j.axis}"/>')
            out.append(
                f'    <limit lower="{j.lower}" upper="{j.upper}" effort="{effort}" velocity="{velocity}"/>'
            )
            if j.mimic is not None:
                src, mult, offset = j.mimic
                attrs = f' joint="{src}"'
                if mult is not None:
                    attrs += f' multiplier="{mult}"'
                if offset is not None:
                    attrs += f' offset="{offset}"'
                out.append(f"    <mimic{attrs}/>")
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def _validate(hand: Hand) -> None:
    links = set(hand.links)
    assert len(links) == len(hand.links), f"{hand.key}: duplicate link names"
    assert set(hand.geometry) <= links, (
        f"{hand.key}: geometry for unknown links {set(hand.geometry) - links}"
    )
    children = [j.child for j in hand.joints]
    assert len(set(children)) == len(children), f"{hand.key}: a link has two parents"
    roots = links - set(children)
    assert len(roots) == 1 and hand.links[0] in roots, (
        f"{hand.key}: expected one root {hand.links[0]}, got {roots}"
    )
    for j in hand.joints:
        assert j.parent in links and j.child in links, (
            f"{hand.key}: joint {j.name} names unknown links"
        )
        assert j.type in ("fixed", "revolute"), f"{hand.key}: joint {j.name} has type {j.type}"
        if j.type == "revolute":
            assert None not in (j.axis, j.lower, j.upper), (
                f"{hand.key}: joint {j.name} lacks axis/limits"
            )
    for prims in hand.geometry.values():
        for p in prims:
            if p.kind == "mesh":
                assert (HANDS_DIR / hand.key / p.mesh).is_file(), (
                    f"{hand.key}: {p.mesh} missing (run reference_hulls.py)"
                )
            else:
                assert p.kind in ("box", "cylinder", "sphere") and all(d > 0 for d in p.dims)


def output_path(hand: Hand, root: Path = HANDS_DIR) -> Path:
    return root / hand.key / f"{hand.key}.urdf"


def build(root: Path = HANDS_DIR) -> list[Path]:
    """Write the four URDF files under ``root`` (default: this folder); returns their paths."""
    paths = []
    for hand in HANDS:
        path = output_path(hand, root)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(render(hand).encode("utf-8"))
        paths.append(path)
    return paths


def check(root: Path = HANDS_DIR) -> list[Path]:
    """The files under ``root`` that are missing or differ from what :func:`build` writes."""
    stale = []
    for hand in HANDS:
        path = output_path(hand, root)
        if not path.is_file() or path.read_bytes() != render(hand).encode("utf-8"):
            stale.append(path)
    return stale


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a written file is stale")
    args = parser.parse_args(argv)
    if args.check:
        stale = check()
        for path in stale:
            print(f"stale: {path} (run python hands/build_descriptions.py)", file=sys.stderr)
        return 1 if stale else 0
    for path in build():
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
