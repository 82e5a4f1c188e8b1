#!/usr/bin/env python
"""Write the convex hulls of a reference hand's collision meshes, which the shipped hand uses.

    python hands/reference_hulls.py --source ../shared/data/hands          # (re)write the hulls
    python hands/reference_hulls.py --source ../shared/data/hands --check  # exit 1 if one differs

A simulator collides a URDF mesh as its convex hull (SAPIEN's URDF loader and Isaac Gym's
default, ``vhacd_enabled=False``), so the hull *is* the reference model's collision geometry.
Primitives fitted to the Barrett meshes collided very differently (heuristic grasps: 33 %
against 88 % on the reference meshes, docs/hands-physics.md), so the shipped Barrett collides
with these hulls instead. Each hull is the convex hull of the mesh's vertices in the mesh's
own frame (the URDF's collision origin and scale are applied by the URDF, as in the
reference), vertices rounded to 1 um and sorted, faces re-derived from the rounded points:
two runs write the same bytes. The source meshes are not shipped; only these hulls, derived
by this script, under the source's licence (``LICENSE`` beside them).

Only hands whose every collision is a primitive or whose licence allows redistribution are
listed: Barrett (BSD-3-Clause, Robotnik Automation). Allegro's and Shadow's reference
collisions are already boxes; LEAP's two fingertip meshes are fitted with boxes in
build_descriptions.py.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

HANDS_DIR = Path(__file__).resolve().parent
ROUND_M = 1e-6


@dataclass(frozen=True)
class HullSet:
    hand: str
    reference_dir: str  # under --source
    meshes: tuple[str, ...]  # file names under <reference_dir>/meshes
    attribution: str
    licence: str


BARRETT_LICENCE = """\
Copyright (c) 2015, Robotnik Automation
All rights reserved.

Redistribution and use in source and binary forms, with or without
modification, are permitted provided that the following conditions are met:

* Redistributions of source code must retain the above copyright notice, this
  list of conditions and the following disclaimer.

* Redistributions in binary form must reproduce the above copyright notice,
  this list of conditions and the following disclaimer in the documentation
  and/or other materials provided with the distribution.

* Neither the name of barrett_hand_common nor the names of its
  contributors may be used to endorse or promote products derived from
  this software without specific prior written permission.

THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS "AS IS"
AND ANY EXPRESS OR IMPLIED WARRANTIES, INCLUDING, BUT NOT LIMITED TO, THE
IMPLIED WARRANTIES OF MERCHANTABILITY AND FITNESS FOR A PARTICULAR PURPOSE ARE
DISCLAIMED. IN NO EVENT SHALL THE COPYRIGHT HOLDER OR CONTRIBUTORS BE LIABLE
FOR ANY DIRECT, INDIRECT, INCIDENTAL, SPECIAL, EXEMPLARY, OR CONSEQUENTIAL
DAMAGES (INCLUDING, BUT NOT LIMITED TO, PROCUREMENT OF SUBSTITUTE GOODS OR
SERVICES; LOSS OF USE, DATA, OR PROFITS; OR BUSINESS INTERRUPTION) HOWEVER
CAUSED AND ON ANY THEORY OF LIABILITY, WHETHER IN CONTRACT, STRICT LIABILITY,
OR TORT (INCLUDING NEGLIGENCE OR OTHERWISE) ARISING IN ANY WAY OUT OF THE USE
OF THIS SOFTWARE, EVEN IF ADVISED OF THE POSSIBILITY OF SUCH DAMAGE.
"""

HULL_SETS = (
    HullSet(
        "barrett", "barrett_adagrasp",
        ("palm_282.dae.obj", "knuckle.dae.obj", "knuckle_fixed.dae.obj", "finger.dae.obj", "finger_tip.dae.obj"),
        "Convex hulls of the collision meshes of barrett_hand_description (RobotnikAutomation/"
        "barrett_hand_common, as used by GenDexGrasp / DRO-Grasp / CMapDataset), computed by "
        "hands/reference_hulls.py.",
        BARRETT_LICENCE,
    ),
)


def hull_obj(mesh_path: Path, header: str) -> bytes:
    """The OBJ text of the convex hull of ``mesh_path``'s vertices (rounded, sorted)."""
    import numpy as np
    import trimesh

    mesh = trimesh.load(mesh_path, force="mesh", process=False)
    points = np.round(np.asarray(mesh.convex_hull.vertices) / ROUND_M) * ROUND_M
    hull = trimesh.convex.convex_hull(np.unique(points, axis=0))
    order = np.lexsort(np.asarray(hull.vertices).T[::-1])
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    faces = rank[np.asarray(hull.faces)]
    faces = np.array([np.roll(f, -int(np.argmin(f))) for f in faces])  # smallest index first, winding kept
    faces = faces[np.lexsort(faces.T[::-1])]
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.asarray(hull.vertices)[order]]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return ("\n".join(lines) + "\n").encode()


def outputs(source: Path) -> dict[Path, bytes]:
    out: dict[Path, bytes] = {}
    for hs in HULL_SETS:
        folder = HANDS_DIR / hs.hand / "collision"
        for name in hs.meshes:
            src = source / hs.reference_dir / "meshes" / name
            if not src.is_file():
                raise SystemExit(f"{src}: reference mesh not found (pass --source, the folder of the reference hands)")
            header = (f"{hs.attribution}\nsource mesh: {hs.reference_dir}/meshes/{name}; "
                      "licence: LICENSE beside this file")
            out[folder / name.replace(".dae.obj", ".obj")] = hull_obj(src, header)
        out[folder / "LICENSE"] = (hs.attribution + "\n\n" + hs.licence).encode()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--source", type=Path, required=True, help="the reference hands (../shared/data/hands)")
    ap.add_argument("--check", action="store_true", help="exit 1 if a committed hull differs")
    args = ap.parse_args(argv)
    differ = []
    for path, data in outputs(args.source).items():
        if args.check:
            if not path.is_file() or path.read_bytes() != data:
                differ.append(path)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            print(f"wrote {path.relative_to(HANDS_DIR.parent)} ({len(data)} bytes)")
    for path in differ:
        print(f"differs: {path}", file=sys.stderr)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
