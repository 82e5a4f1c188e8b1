"""HandModel: a hand as a kinematic graph with batched, differentiable forward kinematics.

Built from a URDF (parsed by yourdfpy) and a HandSpec. FK is the shared core of
:mod:`ggn_bench.hands.chain` run over every kept link: one small matrix product per tree
depth for a batch of B grasp states, in float32 or float64, on any device, with gradients.
Mimic joints are resolved by a linear map from the actuated joints to all movable joints.
"""

from __future__ import annotations

import hashlib
import warnings
from collections import defaultdict
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import torch
import trimesh

from ggn_bench.errors import HandError, URDFError
from ggn_bench.geometry import farthest_point_indices, pose_to_matrix
from ggn_bench.hands.chain import JOINT_TYPES, Chain, build_chain
from ggn_bench.hands.spec import HandSpec, check_spec_consistency
from ggn_bench.hands.urdf import MOVABLE, read_urdf_tree, resolve_mesh_path, subtree_links

POINTS_PER_LINK = 64


@dataclass(frozen=True)
class KinematicGraph:
    """Nodes are physical links; edges are joints parent -> child with their attributes.

    A link is a node when it has collision geometry or a movable parent joint (or is the
    root) and is not excluded by the spec; geometry-free links behind fixed joints (tip
    frames) are folded into their parent's edge transforms.
    """

    node_names: tuple[str, ...]
    node_link_index: np.ndarray  # (N,) index into HandModel.link_names
    node_depth: np.ndarray  # (N,) edges from the root node
    node_is_fingertip: np.ndarray  # (N,) bool: a leaf of the graph
    node_actuated_index: np.ndarray  # (N,) index of the parent joint in the actuated order, -1 if none
    node_movable_index: np.ndarray  # (N,) index of the parent joint among movable joints, -1 if fixed
    node_points: np.ndarray  # (N, 64, 3) surface points in the link frame
    edge_index: np.ndarray  # (2, E) parent node, child node
    edge_joint: tuple[str, ...]  # (E,) joint names
    edge_type: np.ndarray  # (E,) index into JOINT_TYPES
    edge_axis: np.ndarray  # (E, 3) joint axis in the joint frame
    edge_limits: np.ndarray  # (E, 2) lower, upper (0, 0 for fixed)
    edge_origin: np.ndarray  # (E, 4, 4) parent-node frame -> joint frame at zero motion
    palm_hub: int  # node with the highest out-degree

    @property
    def num_nodes(self) -> int:
        return len(self.node_names)

    @property
    def num_edges(self) -> int:
        return len(self.edge_joint)


@dataclass(frozen=True, eq=False)
class _HandTensors:
    """A hand's constants on one device and dtype (FK chain, limits, points, palm frame)."""

    chain: Chain
    lower: torch.Tensor  # (A,)
    upper: torch.Tensor  # (A,)
    node_points: torch.Tensor  # (N, 64, 3)
    palm: torch.Tensor  # (4, 4) root link -> canonical palm frame
    palm_inv: torch.Tensor  # (4, 4)


class HandModel:
    """A hand ready for batched FK; build with :func:`ggn_bench.hands.load_hand`."""

    def __init__(self, spec: HandSpec, points_per_link: int = POINTS_PER_LINK) -> None:
        self.spec = spec
        self.name = spec.name
        self.urdf_path = Path(spec.urdf)
        self._tree = read_urdf_tree(self.urdf_path)
        robot = self._load_yourdfpy().robot
        self._joints_urdf = {j.name: j for j in robot.joints}
        self._links_urdf = {lk.name: lk for lk in robot.links}
        self.root_link = _root_link(spec, self._tree, self._links_urdf, self.urdf_path)
        self.link_names: tuple[str, ...] = _links_breadth_first(robot.joints, self.root_link)
        kept = [j for j in robot.joints if j.child in self.link_names and j.child != self.root_link]
        movable = [j for j in kept if j.type in MOVABLE]
        actuated = _actuated(movable)
        self.joint_names_all = tuple(j.name for j in kept)
        self.movable_joint_names: tuple[str, ...] = tuple(j.name for j in movable)
        self.actuated_joint_names: tuple[str, ...] = tuple(j.name for j in actuated)
        self.lower = np.array([_joint_limits(j)[0] for j in actuated], dtype=np.float64)
        self.upper = np.array([_joint_limits(j)[1] for j in actuated], dtype=np.float64)
        mimic, mimic_offset = _mimic_map(movable, actuated, self.urdf_path)
        self.chain: Chain = _link_chain(kept, self.link_names, movable, mimic, mimic_offset)
        self._points_per_link = points_per_link
        self._validate_spec()
        self.graph = self._build_graph()
        self._const_cache: dict[tuple[torch.dtype, torch.device], _HandTensors] = {}

    @property
    def urdf_tree(self):
        """The hand's URDF as parsed and checked once at load (``hands.urdf.URDFTree``): what the
        simulator's loaders read instead of parsing the file again. Read it, never change it."""
        return self._tree

    # ---- construction helpers -----------------------------------------------------------
    def _load_yourdfpy(self):
        import yourdfpy

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return yourdfpy.URDF.load(
                    str(self.urdf_path), build_scene_graph=False, load_meshes=False,
                    filename_handler=lambda f: str(resolve_mesh_path(f, self.urdf_path)),
                )
        except Exception as exc:  # yourdfpy raises assorted types on bad content
            raise URDFError(self.urdf_path, f"yourdfpy could not parse it: {exc}") from None

    def _validate_spec(self) -> None:
        where = self.spec.spec_path or f"hand '{self.name}'"
        check_spec_consistency(self.spec, str(where))
        known_j, known_l = set(self.joint_names_all), set(self.link_names)
        urdf_j, urdf_l = set(self._tree.joints), set(self._tree.links)

        def need(kind: str, names, known, in_urdf) -> None:
            """Names missing from the URDF, then names the URDF has outside the kept tree."""
            missing = [n for n in names if n not in in_urdf]
            if missing:
                raise HandError(f"{where}: {kind} not in {self.urdf_path.name}: {', '.join(missing)}")
            outside = [n for n in names if n not in known]
            if outside:
                raise HandError(
                    f"{where}: {kind} {', '.join(outside)} are in {self.urdf_path.name} but not below "
                    f"root_link '{self.root_link}' (the URDF's root link is '{self._tree.root_link}')"
                )

        need("finger root joints", [f.root_joint for f in self.spec.fingers], known_j, urdf_j)
        need("finger tip links", [f.tip_link for f in self.spec.fingers], known_l, urdf_l)
        need("abduction joints", self.spec.abduction_joints, known_j, urdf_j)
        need("squeeze link-direction joints", self.spec.squeeze_link_dir_overrides, known_j, urdf_j)
        need("excluded links", self.spec.excluded_links, known_l, urdf_l)
        need("contact-candidate links", self.spec.contact_candidates, known_l, urdf_l)
        need("open_q joints", self.spec.open_q, known_j, urdf_j)
        not_actuated = [j for j in self.spec.open_q if j not in self.actuated_joint_names]
        if not_actuated:
            raise HandError(f"{where}: open_q joints {', '.join(not_actuated)} are not actuated joints "
                            f"(fixed or mimic) of {self.urdf_path.name}")
        locked_movable = [j for j in self.spec.locked_q if j in self.movable_joint_names]
        need("locked_q joints", self.spec.locked_q, known_j, urdf_j)
        if locked_movable:
            raise HandError(f"{where}: locked_q joints {', '.join(locked_movable)} are movable in "
                            f"{self.urdf_path.name}; a locked joint must be fixed there")
        owner: dict[str, str] = {}
        for f in self.spec.fingers:
            links = subtree_links(self._tree, self._tree.joints[f.root_joint].find("child").get("link"))
            if f.tip_link not in links:
                raise HandError(f"{where}: finger {f.id} tip_link '{f.tip_link}' is not below its "
                                f"root_joint '{f.root_joint}'")
            overlap = sorted(links & set(owner))
            if overlap:
                raise HandError(f"{where}: fingers {owner[overlap[0]]} and {f.id} overlap (link "
                                f"'{overlap[0]}' is in both); each finger needs its own subtree")
            owner.update(dict.fromkeys(links, f.id))
        for lk in self.spec.excluded_links:
            j = self._tree.parent_joint.get(lk)
            if j is not None and j in self.movable_joint_names:
                raise HandError(f"{where}: excluded link '{lk}' carries movable joint '{j}'")

    @cached_property
    def collision_meshes(self) -> dict[str, trimesh.Trimesh]:
        """Each kept link's collision geometry (visual where it has none) in its link frame;
        links without geometry are left out. What the simulator collides, for drawing."""
        meshes = {name: self._collision_mesh(name) for name in self.link_names}
        return {name: m for name, m in meshes.items() if m is not None}

    def _collision_mesh(self, link_name: str) -> trimesh.Trimesh | None:
        """The link's collision geometry (visual if it has none) as one mesh in the link frame."""
        link = self._links_urdf[link_name]
        parts = []
        for item in (link.collisions or link.visuals or []):
            g = item.geometry
            if g.box is not None:
                m = trimesh.creation.box(extents=np.asarray(g.box.size, float))
            elif g.cylinder is not None:
                m = trimesh.creation.cylinder(radius=float(g.cylinder.radius), height=float(g.cylinder.length),
                                              sections=24)
            elif g.sphere is not None:
                m = trimesh.creation.icosphere(subdivisions=2, radius=float(g.sphere.radius))
            elif g.mesh is not None:
                path = resolve_mesh_path(g.mesh.filename, self.urdf_path)
                try:
                    m = trimesh.load(str(path), force="mesh", process=False)
                except Exception as exc:
                    raise URDFError(self.urdf_path, f"link '{link_name}': cannot read mesh '{path}': {exc}") from None
                if len(getattr(m, "faces", ())) == 0:  # points only: nothing to collide or sample
                    raise URDFError(self.urdf_path, f"link '{link_name}': mesh '{path}' has no triangles")
                if g.mesh.scale is not None:
                    m.apply_scale(np.broadcast_to(np.asarray(g.mesh.scale, float), 3))
            else:
                continue
            if item.origin is not None:
                m.apply_transform(np.asarray(item.origin, float))
            parts.append(m)
        if not parts:
            return None
        return trimesh.util.concatenate(parts)

    def _sample_link_points(self, link_name: str, mesh: trimesh.Trimesh) -> np.ndarray:
        """64 evenly spread surface points: dense seeded samples, then farthest-point sampling."""
        seed = int.from_bytes(hashlib.sha256(link_name.encode()).digest()[:4], "little")
        dense, _ = trimesh.sample.sample_surface(mesh, 40 * self._points_per_link, seed=seed)
        return farthest_point_sample(np.asarray(dense), self._points_per_link)

    def _build_graph(self) -> KinematicGraph:
        excluded = set(self.spec.excluded_links)
        is_node, meshes = {}, {}
        for lk in self.link_names:
            mesh = self._collision_mesh(lk)
            meshes[lk] = mesh
            pj = self._tree.parent_joint.get(lk) if lk != self.root_link else None
            movable = pj is not None and pj in self.movable_joint_names
            is_node[lk] = lk not in excluded and (lk == self.root_link or mesh is not None or movable)
        nodes = [lk for lk in self.link_names if is_node[lk]]
        nidx = {n: i for i, n in enumerate(nodes)}
        act = {n: i for i, n in enumerate(self.actuated_joint_names)}
        mov = {n: i for i, n in enumerate(self.movable_joint_names)}
        edges, ej, et, ea, el, eo = [], [], [], [], [], []
        for lk in nodes[1:]:
            jn = self._tree.parent_joint[lk]
            j = self._joints_urdf[jn]
            parent, origin = self._node_above(j, is_node)
            edges.append((nidx[parent], nidx[lk]))
            ej.append(jn)
            et.append(JOINT_TYPES.index(j.type))
            ea.append(_joint_axis_xyz(j))
            el.append(_joint_limits(j) if jn in mov else (0.0, 0.0))
            eo.append(origin)
        edge_index = np.array(edges, dtype=int).T.reshape(2, -1)
        out_deg = np.bincount(edge_index[0], minlength=len(nodes)) if edges else np.zeros(len(nodes), int)
        depth = np.zeros(len(nodes), int)
        for (p, c) in edges:  # edges are in BFS order, parents first
            depth[c] = depth[p] + 1
        points = []
        for n in nodes:
            m = meshes[n]
            points.append(self._sample_link_points(n, m) if m is not None else np.zeros((self._points_per_link, 3)))
        pj_of = {n: self._tree.parent_joint.get(n) for n in nodes}
        return KinematicGraph(
            node_names=tuple(nodes),
            node_link_index=np.array([self.link_names.index(n) for n in nodes]),
            node_depth=depth,
            node_is_fingertip=(out_deg == 0) & (np.arange(len(nodes)) != 0),
            node_actuated_index=np.array([act.get(pj_of[n], -1) if n != self.root_link else -1 for n in nodes]),
            node_movable_index=np.array([mov.get(pj_of[n], -1) if n != self.root_link else -1 for n in nodes]),
            node_points=np.stack(points).astype(np.float32),
            edge_index=edge_index,
            edge_joint=tuple(ej),
            edge_type=np.array(et, dtype=int),
            edge_axis=np.array(ea).reshape(-1, 3),
            edge_limits=np.array(el).reshape(-1, 2),
            edge_origin=np.array(eo).reshape(-1, 4, 4),
            palm_hub=int(np.argmax(out_deg)),
        )

    def _node_above(self, joint, is_node: dict[str, bool]) -> tuple[str, np.ndarray]:
        """The nearest node above a joint and the transform from it: geometry-free links behind
        fixed joints fold into the edge, so the graph keeps only links that matter."""
        origin, parent = _joint_origin(joint), joint.parent
        while not is_node[parent]:
            above = self._joints_urdf[self._tree.parent_joint[parent]]
            origin = _joint_origin(above) @ origin
            parent = above.parent
        return parent, origin

    # ---- sizes and joint-space helpers ------------------------------------------------------
    @property
    def dof(self) -> int:
        """Actuated degrees of freedom (the length of q)."""
        return len(self.actuated_joint_names)

    @cached_property
    def open_q(self) -> np.ndarray:
        """The open-hand configuration: spec values, else 0 clipped into the limits."""
        q = np.clip(np.zeros(self.dof), self.lower, self.upper)
        for name, v in self.spec.open_q.items():
            q[self.actuated_joint_names.index(name)] = v
        return np.clip(q, self.lower, self.upper)

    def normalize_q(self, q: torch.Tensor) -> torch.Tensor:
        """Joint angles to [-1, 1] by their URDF limits (fixed-range joints map to 0)."""
        lo, hi = self._const(q).lower, self._const(q).upper
        span = (hi - lo).clamp_min(1e-9)
        return torch.where(hi - lo > 1e-9, 2 * (q - lo) / span - 1, torch.zeros_like(q))

    def denormalize_q(self, qn: torch.Tensor) -> torch.Tensor:
        lo, hi = self._const(qn).lower, self._const(qn).upper
        return lo + (qn + 1) * 0.5 * (hi - lo)

    def full_q(self, q: torch.Tensor) -> torch.Tensor:
        """Actuated (B, A) -> all movable joints (B, M), mimic joints filled in."""
        return self._const(q).chain.full_q(q)

    def random_q(self, n: int, seed: int = 0) -> np.ndarray:
        rng = np.random.default_rng(seed)
        return rng.uniform(self.lower, self.upper, size=(n, self.dof))

    # ---- kinematics -----------------------------------------------------------------------
    def _const(self, like: torch.Tensor) -> _HandTensors:
        """The hand's constants in ``like``'s dtype and device, made once per pair."""
        key = (like.dtype, like.device)
        if key not in self._const_cache:
            def t(a):
                return torch.as_tensor(np.asarray(a), dtype=like.dtype, device=like.device)
            self._const_cache[key] = _HandTensors(
                chain=self.chain.to(like.dtype, like.device),
                lower=t(self.lower),
                upper=t(self.upper),
                node_points=t(self.graph.node_points),
                palm=t(self.spec.palm_transform),
                palm_inv=t(np.linalg.inv(self.spec.palm_transform)),
            )
        return self._const_cache[key]

    def forward_kinematics(self, q: torch.Tensor, root_pose: torch.Tensor | None = None) -> torch.Tensor:
        """Link frames (B, L, 4, 4) for actuated joints ``q`` (B, A), in ``link_names`` order.

        ``root_pose`` places the root link: (B, 4, 4) or (B, 7) xyz+wxyz; default identity,
        i.e. frames in the root-link frame."""
        if q.ndim != 2 or q.shape[1] != self.dof:
            raise ValueError(f"{self.name}: q must be (B, {self.dof}), got {tuple(q.shape)}")
        B = q.shape[0]
        if root_pose is None:
            root_T = torch.eye(4, dtype=q.dtype, device=q.device).expand(B, 4, 4)
        else:
            root_T = pose_to_matrix(root_pose) if root_pose.shape[-1] == 7 else root_pose
        chain = self._const(q).chain
        R, t = chain.forward_kinematics(chain.full_q(q), root_T)
        bottom = torch.tensor([0, 0, 0, 1], dtype=q.dtype, device=q.device).expand(B, len(self.link_names), 1, 4)
        return torch.cat([torch.cat([R, t.unsqueeze(-1)], dim=-1), bottom], dim=-2)

    def node_frames(self, q: torch.Tensor, root_pose: torch.Tensor | None = None) -> torch.Tensor:
        """Frames (B, N, 4, 4) of the graph nodes."""
        return self.forward_kinematics(q, root_pose)[:, torch.as_tensor(self.graph.node_link_index)]

    def surface_points(self, q: torch.Tensor, root_pose: torch.Tensor | None = None) -> torch.Tensor:
        """Each node's 64 surface points in the world frame: (B, N, 64, 3)."""
        T = self.node_frames(q, root_pose)
        P = self._const(q).node_points
        return torch.einsum("bnij,npj->bnpi", T[..., :3, :3], P) + T[..., None, :3, 3]

    def fingertips(self, q: torch.Tensor, root_pose: torch.Tensor | None = None) -> torch.Tensor:
        """Fingertip points (B, F, 3) in spec finger order."""
        T = self.forward_kinematics(q, root_pose)
        pts = []
        for f in self.spec.fingers:
            Tl = T[:, self.link_names.index(f.tip_link)]
            p = torch.as_tensor(f.tip_point, dtype=q.dtype, device=q.device)
            pts.append((Tl[:, :3, :3] @ p) + Tl[:, :3, 3])
        return torch.stack(pts, dim=1)

    def root_pose_from_palm(self, palm_T: torch.Tensor) -> torch.Tensor:
        """Root-link pose (B, 4, 4) that puts the canonical palm frame at ``palm_T`` (B, 4, 4)."""
        return palm_T @ self._const(palm_T).palm_inv

    def palm_from_root_pose(self, root_T: torch.Tensor) -> torch.Tensor:
        return root_T @ self._const(root_T).palm

    def finger_links(self, finger_id: str) -> frozenset[str]:
        """Links of a finger's subtree (the root joint's child and everything below)."""
        from ggn_bench.hands.urdf import subtree_links

        f = self.spec.finger(finger_id)
        return frozenset(subtree_links(self._tree, self._joints_urdf[f.root_joint].child))

    def finger_joints(self, finger_id: str) -> tuple[str, ...]:
        """Movable joints of a finger's subtree, in URDF order."""
        links = self.finger_links(finger_id)
        return tuple(j for j in self.movable_joint_names if self._joints_urdf[j].child in links)

    def joint_child_index(self, joint: str) -> int:
        """Index into ``link_names`` of a joint's child link (the joint's frame)."""
        return int(self.chain.child[self.joint_names_all.index(joint)])

    def joint_axis(self, joint: str) -> np.ndarray:
        """Unit axis of a joint in its own (child-link) frame."""
        return self.chain.axis[self.joint_names_all.index(joint)].numpy()

    def summary(self) -> dict:
        """Machine-readable description for ``hands show --json``."""
        return {
            "name": self.name,
            "urdf": str(self.urdf_path),
            "spec": str(self.spec.spec_path) if self.spec.spec_path else None,
            "source": self.spec.source,
            "links": len(self.link_names),
            "joints": len(self.joint_names_all),
            "movable_joints": len(self.movable_joint_names),
            "dof": self.dof,
            "graph_nodes": self.graph.num_nodes,
            "palm_hub": self.graph.node_names[self.graph.palm_hub],
            "actuated_joints": [
                {"name": n, "lower": float(lo), "upper": float(hi)}
                for n, lo, hi in zip(self.actuated_joint_names, self.lower, self.upper)
            ],
            "mimic_joints": [n for n in self.movable_joint_names if n not in self.actuated_joint_names],
            "fingers": [
                {"id": f.id, "name": f.name, "root_joint": f.root_joint, "tip_link": f.tip_link,
                 "joints": list(self.finger_joints(f.id))}
                for f in self.spec.fingers
            ],
            "abduction_joints": list(self.spec.abduction_joints),
            "open_q": [float(v) for v in self.open_q],
            "base_hand": self.spec.base_hand,
            "hash": self.spec.content_hash(),
        }


def _root_link(spec: HandSpec, tree, links: dict, urdf_path: Path) -> str:
    """The spec's root link, else the URDF's; a wrong name is reported with the links there are."""
    root = spec.root_link or tree.root_link
    if root not in links:
        names = list(tree.links)
        shown = ", ".join(names[:6]) + (f", ... ({len(names)} links)" if len(names) > 6 else "")
        raise HandError(
            f"{spec.spec_path or spec.name}: root_link '{root}' is not a link of "
            f"{urdf_path.name}; its links: {shown}"
        )
    return root


def _links_breadth_first(joints: list, root: str) -> tuple[str, ...]:
    """Links below ``root`` in breadth-first order (children in URDF order): ``link_names``."""
    child_joints = defaultdict(list)
    for j in joints:
        child_joints[j.parent].append(j)
    order, frontier = [root], [root]
    while frontier:
        frontier = [j.child for lk in frontier for j in child_joints[lk]]
        order.extend(frontier)
    return tuple(order)


def _actuated(movable: list) -> list:
    """Movable joints that mimic no other movable joint: the entries of q."""
    names = {j.name for j in movable}
    return [j for j in movable if j.mimic is None or j.mimic.joint not in names]


def _joint_limits(joint) -> tuple[float, float]:
    """URDF limits; a continuous joint gets one turn, so that its value can be normalised."""
    if joint.type == "continuous":
        return (-np.pi, np.pi)
    return (float(joint.limit.lower), float(joint.limit.upper))


def _joint_origin(joint) -> np.ndarray:
    """Parent link -> joint frame (4, 4); URDF's default is the identity."""
    return np.asarray(joint.origin if joint.origin is not None else np.eye(4), float)


def _joint_axis_xyz(joint) -> np.ndarray:
    """The joint's axis as written (not normalised); URDF's default is +x."""
    return np.asarray(joint.axis if joint.axis is not None else [1.0, 0.0, 0.0], float)


def _mimic_map(movable: list, actuated: list, urdf_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``q_movable = M @ q + offset`` with mimic chains resolved, so FK needs actuated values only."""
    by_name = {j.name: j for j in movable}
    act_idx = {j.name: i for i, j in enumerate(actuated)}

    def resolve(name: str, depth: int = 0) -> tuple[np.ndarray, float]:
        if depth > len(movable):
            raise URDFError(urdf_path, f"mimic cycle through joint '{name}'")
        if name in act_idx:
            row = np.zeros(len(actuated))
            row[act_idx[name]] = 1.0
            return row, 0.0
        mim = by_name[name].mimic
        row, o = resolve(mim.joint, depth + 1)
        mult = 1.0 if mim.multiplier is None else float(mim.multiplier)
        offset = 0.0 if mim.offset is None else float(mim.offset)
        return mult * row, mult * o + offset

    M, off = np.zeros((len(movable), len(actuated))), np.zeros(len(movable))
    for i, j in enumerate(movable):
        M[i], off[i] = resolve(j.name)
    return M, off


def _link_chain(kept: list, link_names: tuple[str, ...], movable: list, mimic: np.ndarray,
                mimic_offset: np.ndarray) -> Chain:
    """The FK chain over every kept link: one joint per link below the root, in URDF order."""
    frame = {n: i for i, n in enumerate(link_names)}
    column = {j.name: i for i, j in enumerate(movable)}
    return build_chain(
        parent=[frame[j.parent] for j in kept],
        child=[frame[j.child] for j in kept],
        origin=[_joint_origin(j) for j in kept],
        axis=[_joint_axis_xyz(j) for j in kept],
        joint_type=[JOINT_TYPES.index(j.type) for j in kept],
        movable=[column.get(j.name, -1) for j in kept],
        mimic=mimic,
        mimic_offset=mimic_offset,
    )


def farthest_point_sample(points: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Greedy farthest-point subsample of ``points`` (n, 3) to (k, 3); deterministic."""
    n = len(points)
    if n <= k:
        reps = np.resize(np.arange(n), k)
        return points[reps]
    return points[farthest_point_indices(points, k, start)]
