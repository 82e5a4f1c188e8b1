"""The ``gendexgrasp`` method: sample a contact map, lift it, fit 32 particles, keep the best.

Per grasp (docs/baselines.md 3.3; ``inf_cvae.py``, ``run_grasp_gen.py``, ``CMapAdam.py``):

1. ``n_object_points`` (2048) fresh surface samples of the object mesh with their face normals,
   z ~ N(0, I_128), the CVAE's map in eval mode (``inf_cvae.py:142-147``);
2. "sharp_lift": g = min(max c, 0.5); c > 0.4 gets + (1 - g); clamp <= 1 (``:35-42``);
3. fresh hand points (:class:`~.contact_map.HandPoints`) and the particle search
   (:func:`~.search.particle_search`: 32 particles, Adam lr 5e-3, 100 iterations,
   E_contact + 100 E_pen, joint limits in the reported energy only);
4. the lowest-energy particle: its root pose -> the palm pose (the spec's palm frame), its joints.

One grasp per contact map.  Every draw of grasp i comes from seeds derived from (seed, i).
The benchmark refuses joints outside the limits; upstream's q goes to Isaac Gym, whose joint
limits clamp an out-of-range target, so the returned q is clamped into the limits (the search
itself is not, unless ``clamp_joints=true``, a flagged option).

Options (``--opt key=value``): ``checkpoint`` (a project checkpoint from
``ggn-bench train gendexgrasp``, or upstream's ``pointnet_cvae_model.pth``; default the shipped
``weights/cvae.pt``), ``particles`` (32), ``iterations`` (100), ``clamp_joints`` (false),
``threads`` (1; the caller's setting is restored).
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np
import torch

from baselines.gendexgrasp.checkpoint import load_model
from baselines.gendexgrasp.contact_map import sample_object
from baselines.gendexgrasp.data import hand_points
from baselines.gendexgrasp.search import particle_search
from ggn_bench.errors import GGNError
from ggn_bench.generators.base import GeneratorBase, GraspObject, torch_threads
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.geometry import matrix_to_pose
from ggn_bench.hands.model import HandModel

GENERATOR_VERSION = "1"
SHIPPED = Path(__file__).parent / "weights" / "cvae.pt"
NO_CHECKPOINT = (
    "gendexgrasp: no CVAE checkpoint at {path}; train one with `ggn-bench train gendexgrasp --data DIR "
    "--out runs/gendexgrasp` and pass it with --opt checkpoint=runs/gendexgrasp/best.pt, or pass upstream's "
    "pointnet_cvae_model.pth with --opt checkpoint=PATH (docs/baselines.md, GenDexGrasp)")


def sharp_lift(c: torch.Tensor, gap: float = 0.5, threshold: float = 0.4) -> torch.Tensor:
    """``inf_cvae.py:35-42``: lift the values above ``threshold`` by 1 - min(max c, gap), clamp at 1."""
    g = min(float(c.max()), gap)
    out = c.clone()
    out[out > threshold] += 1 - g
    return out.clamp(max=1.0)


def _grasp_seed(seed: int, i: int) -> int:
    return int.from_bytes(hashlib.sha256(f"gendexgrasp:{seed}:{i}".encode()).digest()[:4], "little")


def _flag(value: object) -> bool:
    if isinstance(value, str):
        if value.lower() in ("1", "true", "yes", "on"):
            return True
        if value.lower() in ("0", "false", "no", "off", ""):
            return False
        raise GGNError(f"gendexgrasp: clamp_joints={value!r}: use true or false")
    return bool(value)


class GenDexGraspGenerator(GeneratorBase):
    name = "gendexgrasp"

    def __init__(self, checkpoint: str | None = None, particles: int = 32, iterations: int = 100,
                 clamp_joints: bool | str = False, threads: int = 1) -> None:
        path = Path(checkpoint).expanduser() if checkpoint not in (None, "") else SHIPPED
        if not path.is_file():
            raise GGNError(NO_CHECKPOINT.format(path=path))
        if int(particles) < 1 or int(iterations) < 0:
            raise GGNError(f"gendexgrasp: particles must be >= 1 and iterations >= 0, got {particles}, {iterations}")
        self.model, self.info = load_model(path)
        self.clamp_joints = _flag(clamp_joints)
        self.threads = int(threads)
        self.cfg = self.model.cfg.replace(particles=int(particles), iterations=int(iterations))
        self.version = f"{GENERATOR_VERSION}+{self.info.short_hash}"
        self.deviations = [d for d, on in (
            (f"particles {particles} (upstream 32)", int(particles) != 32),
            (f"iterations {iterations} (upstream 100)", int(iterations) != 100),
            ("joints clamped into the limits after every Adam step (upstream: not clamped)", self.clamp_joints),
        ) if on]

    def generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        with torch_threads(self.threads):
            return self._generate(hand, obj, n, seed)

    def _contact_map(self, obj: GraspObject, seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Fresh object samples, normals and the lifted sampled map (steps 1-2)."""
        mesh = getattr(obj, "mesh", None)
        if mesh is None:
            raise GGNError(f"gendexgrasp: object {getattr(obj, 'name', '?')!r} has no mesh to sample points from")
        pts, nrm = sample_object(mesh, self.cfg.n_object_points, seed)
        gen = torch.Generator().manual_seed(seed)
        z = torch.randn(1, self.cfg.latent_dim, generator=gen)
        with torch.no_grad():
            c = self.model.inference(pts.unsqueeze(0), z)[0]
        return pts, nrm, sharp_lift(c, self.cfg.sharp_gap, self.cfg.sharp_threshold)

    def _generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        lo, hi = torch.as_tensor(hand.lower), torch.as_tensor(hand.upper)
        palms, qs, energy, pen = [], [], [], []
        timing = {"cvae_s": 0.0, "search_s": 0.0}
        for i in range(n):
            s = _grasp_seed(seed, i)
            t0 = time.perf_counter()
            pts, nrm, goal = self._contact_map(obj, s)
            t1 = time.perf_counter()
            hp = hand_points(hand, self.cfg, s)
            res = particle_search(hp, pts, nrm, goal, self.cfg, s, clamp_joints=self.clamp_joints)
            timing["cvae_s"] += t1 - t0
            timing["search_s"] += time.perf_counter() - t1
            palms.append(hand.palm_from_root_pose(res.root_T.unsqueeze(0))[0])
            qs.append(torch.minimum(torch.maximum(res.q, lo), hi))
            energy.append(res.energy)
            pen.append(res.penetration)
        palm_T = torch.stack(palms).numpy() if palms else np.zeros((0, 4, 4))
        q = torch.stack(qs).numpy() if qs else np.zeros((0, hand.dof))
        info = {"checkpoint": str(self.info.path), "checkpoint_kind": self.info.kind, "particles": self.cfg.particles,
                "iterations": self.cfg.iterations, "clamp_joints": self.clamp_joints, "deviations": self.deviations,
                "energy_mean": float(np.mean(energy)) if energy else float("nan"),
                "penetration_energy_mean": float(np.mean(pen)) if pen else float("nan"),
                **{k: round(v, 6) for k, v in timing.items()}}
        return GraspBatch(hand.name, matrix_to_pose(palm_T), q, info=info)
