"""Import CMapDataset grasps (GenDexGrasp's ``cmap_dataset.pt``) into the grasp dataset format.

The file holds ``{'metadata': [(q, object_id, robot_name), ...]}`` with ``q`` = 6 virtual root
joints (x, y, z translation, then intrinsic X-Y-Z Euler angles) followed by the reference
URDF's movable joints in URDF order, every joint independent (the data were made with a
kinematics library that ignores ``<mimic>``). Conversion, per hand:

1. the reference model (``--hand-source``) with its ``<mimic>`` tags removed and nothing
   pruned places every link exactly as the original did;
2. our hand's root link takes the pose the reference gave that link, and our palm pose follows
   from the spec's palm transform (Shadow: WRJ2 and WRJ1 are folded into the palm pose, since
   our Shadow is rooted at the palm); our joints take the values of the same-named joints;
3. our model's FK must put every shared link (its origin and its surface samples) within
   ``tolerance_m`` (1 mm) of the original;
   grasps that fail (e.g. a Barrett grasp whose coupled joints break the mimic ratio) are
   dropped and counted;
4. positions move from the mesh file's frame into our object frame (``p = s * p_src + offset``
   of the processed asset).
"""

from __future__ import annotations

import hashlib
import os
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ggn_bench import paths
from ggn_bench.data.format import GRASP_SCHEMA, GraspDataset
from ggn_bench.errors import GGNError
from ggn_bench.geometry import matrix_to_pose
from ggn_bench.hands.model import HandModel
from ggn_bench.hands.spec import HandSpec
from ggn_bench.hands.urdf import read_urdf_tree, rewrite_urdf

# CMapDataset robot name -> ggn-bench hand
ROBOT_NAMES: dict[str, str] = {"barrett": "barrett", "allegro": "allegro", "shadowhand": "shadow"}
VIRTUAL_JOINTS = 6
SOURCE = "import:cmap"


@dataclass(frozen=True)
class CMapGrasp:
    q: np.ndarray  # as stored: 6 virtual root joints + the reference model's joints
    object: str  # CMapDataset id, e.g. "contactdb+apple"
    robot: str  # CMapDataset robot name, e.g. "shadowhand"


@dataclass
class ImportReport:
    read: int = 0
    written: int = 0
    unknown_robot: Counter = field(default_factory=Counter)
    rejected_fk: Counter = field(default_factory=Counter)  # per hand
    max_error_m: dict[str, float] = field(default_factory=dict)  # per hand, over kept grasps
    pairs: int = 0


def read_cmap(path: Path) -> list[CMapGrasp]:
    """The grasps of a ``cmap_dataset.pt``; layout problems raise one GGNError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise GGNError(f"{path}: CMapDataset file not found")
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for foreign or damaged files
        raise GGNError(f"{path}: not a readable torch file ({type(exc).__name__}: {exc})".split("\n")[0]) from None
    meta = doc.get("metadata") if isinstance(doc, dict) else None
    if not isinstance(meta, (list, tuple)):
        raise GGNError(f"{path}: expected a dict with a 'metadata' list of (q, object, robot)")
    out = []
    for i, item in enumerate(meta):
        if not (isinstance(item, (list, tuple)) and len(item) == 3 and isinstance(item[1], str)
                and isinstance(item[2], str)):
            raise GGNError(f"{path}: metadata[{i}] is not a (q, object_id, robot_name) triple")
        q = np.asarray(torch.as_tensor(item[0]).detach().cpu().double().reshape(-1))
        out.append(CMapGrasp(q, item[1], item[2]))
    return out


def euler_xyz_intrinsic(angles: np.ndarray) -> np.ndarray:
    """(n, 3) intrinsic X-Y-Z Euler angles (about x, then the new y, then the new z) -> (n, 3, 3)."""
    a = np.asarray(angles, float).reshape(-1, 3)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones(len(a)), np.zeros(len(a))
    rx = np.stack([one, zero, zero, zero, c[:, 0], -s[:, 0], zero, s[:, 0], c[:, 0]], 1).reshape(-1, 3, 3)
    ry = np.stack([c[:, 1], zero, s[:, 1], zero, one, zero, -s[:, 1], zero, c[:, 1]], 1).reshape(-1, 3, 3)
    rz = np.stack([c[:, 2], -s[:, 2], zero, s[:, 2], c[:, 2], zero, zero, zero, one], 1).reshape(-1, 3, 3)
    return rx @ ry @ rz


def virtual_root_pose(q6: np.ndarray) -> np.ndarray:
    """(n, 4, 4) root-link poses from the 6 virtual joints."""
    q6 = np.asarray(q6, float).reshape(-1, VIRTUAL_JOINTS)
    T = np.tile(np.eye(4), (len(q6), 1, 1))
    T[:, :3, :3] = euler_xyz_intrinsic(q6[:, 3:])
    T[:, :3, 3] = q6[:, :3]
    return T


def reference_model(spec: HandSpec, hand_source: Path) -> HandModel:
    """The hand as the original dataset saw it: the full reference URDF, every joint free."""
    if spec.reference is None:
        raise GGNError(f"hand '{spec.name}' names no reference model; cannot import CMapDataset grasps")
    src = (Path(hand_source) / spec.reference.urdf).resolve()
    if not src.is_file():
        raise GGNError(f"{src}: reference URDF for hand '{spec.name}' not found in --hand-source {hand_source}")
    tree = read_urdf_tree(src)
    for el in tree.xml.getroot().iter("mimic"):
        el.getparent().remove(el)
    tag = hashlib.sha256(src.read_bytes()).hexdigest()[:12]
    dst = paths.cache_dir() / "cmap-reference" / f"{spec.name}-{tag}" / f"{spec.name}.urdf"
    rewrite_urdf(tree, dst, strip_visuals=True, header=f"{src.name} without <mimic>, for CMapDataset import")
    return HandModel(HandSpec(name=f"{spec.name}-cmap-reference", urdf=dst))


class HandConverter:
    """CMapDataset joint vectors of one robot -> our palm poses and joint angles, checked by FK."""

    def __init__(self, hand: HandModel, reference: HandModel, tolerance_m: float = 1e-3) -> None:
        self.hand, self.ref, self.tol = hand, reference, tolerance_m
        ref_joints = list(reference.actuated_joint_names)
        missing = [j for j in hand.actuated_joint_names if j not in ref_joints]
        if missing or hand.root_link not in reference.link_names:
            raise GGNError(f"hand '{hand.name}' does not match its reference model "
                           f"(missing joints {missing}, root '{hand.root_link}')")
        self.take = np.array([ref_joints.index(j) for j in hand.actuated_joint_names])
        self.shared = [lk for lk in hand.link_names if lk in reference.link_names]
        self._ours = np.array([hand.link_names.index(lk) for lk in self.shared])
        self._theirs = np.array([reference.link_names.index(lk) for lk in self.shared])
        # compared per link: its origin and its surface samples (so a rotation about the
        # link's own origin, e.g. a distal joint off its mimic ratio, is caught too)
        local = np.zeros((len(self.shared), 1 + hand.graph.node_points.shape[1], 3))
        for k, lk in enumerate(self.shared):
            if lk in hand.graph.node_names:
                local[k, 1:] = hand.graph.node_points[hand.graph.node_names.index(lk)]
        self._local = torch.as_tensor(local)

    @property
    def width(self) -> int:
        return VIRTUAL_JOINTS + self.ref.dof

    def convert(self, q_cmap: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(palm_T (n, 4, 4) in the mesh file's frame, q (n, J), FK error (n,) in m)."""
        q_cmap = np.asarray(q_cmap, float).reshape(-1, self.width)
        qr = torch.as_tensor(q_cmap[:, VIRTUAL_JOINTS:])
        theirs = self.ref.forward_kinematics(qr, torch.as_tensor(virtual_root_pose(q_cmap[:, :VIRTUAL_JOINTS])))
        root = theirs[:, self.ref.link_names.index(self.hand.root_link)]
        q = q_cmap[:, VIRTUAL_JOINTS:][:, self.take]
        ours = self.hand.forward_kinematics(torch.as_tensor(q), root)
        def place(T: torch.Tensor) -> torch.Tensor:
            return torch.einsum("blij,lpj->blpi", T[..., :3, :3], self._local) + T[..., None, :3, 3]

        err = (place(ours[:, self._ours]) - place(theirs[:, self._theirs])).norm(dim=-1).flatten(1).amax(dim=1)
        palm = self.hand.palm_from_root_pose(root)
        return palm.numpy(), q, err.numpy()


ObjectLookup = Callable[[str], tuple[str, str, float, np.ndarray]]  # id -> (name, hash, scale, offset)


def default_object_lookup(cmap_id: str) -> tuple[str, str, float, np.ndarray]:
    """Our name, asset hash and source->object transform of a CMapDataset object (builds it)."""
    from ggn_bench.objects import load_object

    name = f"cmap/{cmap_id}"
    asset = load_object(name)
    scale = asset.meta.get("params", {}).get("validate", {}).get("scale") or 1.0
    return name, asset.asset_hash, float(scale), asset.offset


def hand_source_default() -> Path | None:
    env = os.environ.get("GGN_HAND_SOURCE")
    if env:
        return Path(env)
    shared = paths.shared_data_dir()
    return shared / "hands" if shared is not None and (shared / "hands").is_dir() else None


def import_cmap(path: Path, out: Path, hand_source: Path | None = None, tolerance_m: float = 1e-3,
                object_lookup: ObjectLookup | None = None) -> ImportReport:
    """Convert a ``cmap_dataset.pt`` into a grasp dataset at ``out`` (one file per pair).

    ``object_lookup`` maps a CMapDataset id to (our name, asset hash, scale, offset); the
    default builds the object (``default_object_lookup``)."""
    from ggn_bench.hands import get_spec, load_hand

    object_lookup = object_lookup or default_object_lookup
    hand_source = hand_source or hand_source_default()
    if hand_source is None or not Path(hand_source).is_dir():
        raise GGNError("CMapDataset import needs the reference hand models: pass --hand-source DIR "
                       "(the folder with allegro_hand_description/, barrett_adagrasp/, sr_grasp_description/)")
    grasps = read_cmap(path)
    report = ImportReport(read=len(grasps))
    by_robot: dict[str, list[CMapGrasp]] = {}
    for g in grasps:
        if g.robot not in ROBOT_NAMES:
            report.unknown_robot[g.robot] += 1
        else:
            by_robot.setdefault(g.robot, []).append(g)
    ds = GraspDataset(out)
    files: dict[str, dict] = {}
    objects: dict[str, tuple[str, str, float, np.ndarray]] = {}
    for robot, items in by_robot.items():
        hand = load_hand(ROBOT_NAMES[robot])
        conv = HandConverter(hand, reference_model(get_spec(hand.name), Path(hand_source)), tolerance_m)
        bad = [i for i, g in enumerate(items) if g.q.shape != (conv.width,)]
        if bad:
            raise GGNError(f"{path}: {robot} grasp {bad[0]} has {items[bad[0]].q.size} joint values, "
                           f"expected {conv.width} (6 virtual + {conv.ref.dof} of {conv.ref.urdf_path.name})")
        palm, q, err = conv.convert(np.stack([g.q for g in items]))
        ok = err <= tolerance_m
        report.rejected_fk[hand.name] += int((~ok).sum())
        report.max_error_m[hand.name] = float(err[ok].max()) if ok.any() else float("nan")
        rows: dict[str, list[dict]] = {}
        for i in np.flatnonzero(ok):
            oid = items[i].object
            if oid not in objects:
                objects[oid] = object_lookup(oid)
            name, ohash, scale, offset = objects[oid]
            if abs(scale - 1.0) > 1e-12:
                raise GGNError(f"object {name} is processed with scale {scale}; a hand cannot be scaled with it")
            T = palm[i].copy()
            T[:3, 3] += offset
            rows.setdefault(name, []).append({
                "hand": hand.name, "hand_hash": hand.spec.content_hash(), "object": name, "object_hash": ohash,
                "source": SOURCE, "palm_pose": matrix_to_pose(T).tolist(), "q": q[i].tolist(),
                "energy": float("nan"), "energy_terms": "{}", "sim_success": None,
                "final_displacement_m": float("nan"), "penetration_mm": float("nan"), "contact_links": -1,
            })
        for name, recs in rows.items():
            entry = ds.write(hand.name, name, pd.DataFrame.from_records(recs, columns=GRASP_SCHEMA.names))
            files[ds.relative(hand.name, name)] = entry.to_dict()
            report.written += len(recs)
            report.pairs += 1
    ds.write_manifest({"name": Path(out).name, "kind": "import:cmap", "source_file": str(Path(path).resolve()),
                       "hand_source": str(Path(hand_source).resolve()), "tolerance_m": tolerance_m,
                       "read": report.read, "written": report.written,
                       "rejected_fk": dict(report.rejected_fk), "unknown_robot": dict(report.unknown_robot),
                       "files": dict(sorted(files.items()))})
    return report
