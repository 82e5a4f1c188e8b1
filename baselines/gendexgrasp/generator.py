"""The ``gendexgrasp`` method: sample a contact map, lift it, fit 32 particles, keep the best.

Per grasp (docs/baselines.md 3.3; ``inf_cvae.py``, ``run_grasp_gen.py``, ``CMapAdam.py``):

1. ``n_object_points`` (2048) fresh surface samples of the object mesh with their face normals,
   z ~ N(0, I_128), the CVAE's map in eval mode (``inf_cvae.py:142-147``);
2. "sharp_lift": g = min(max c, 0.5); c > 0.4 gets + (1 - g); clamp <= 1 (``:35-42``);
3. fresh hand points (:class:`~.contact_map.HandPoints`) and the particle search
   (:func:`~.search.search_batch`: 32 particles, Adam lr 5e-3, E_contact + 100 E_pen, joint
   limits in the reported energy only), the particles of ``batch`` grasps searched together
   (each grasp gets the result it gets alone);
4. the lowest-energy particle: its root pose -> the palm pose (the spec's palm frame), its joints.

One grasp per contact map.  Every draw of grasp i comes from seeds derived from (seed, i).
The benchmark refuses joints outside the limits; upstream's q goes to Isaac Gym, whose joint
limits clamp an out-of-range target, so the returned q is clamped into the limits (the search
itself is not, unless ``clamp_joints=true``, a flagged option).

The search is ``search=fast`` by default (:func:`~.config.fast_search`: upstream's 32 particles
and 100 iterations, the contact energy on 512 of the 2048 map points with its aligned argmin
searched every 16th iteration, the SDF penetration energy; docs/baselines.md, "Search on a CPU",
has the measured cost and success of each) or ``search=exact`` (upstream's).  Every field away
from upstream is listed in the batch's ``info["deviations"]``.

Options (``--opt key=value``): ``checkpoint`` (a project checkpoint from
``ggn-bench train gendexgrasp``, or upstream's ``pointnet_cvae_model.pth``; default the shipped
``checkpoints/gendexgrasp_cpu.pt``), ``search`` (fast / exact), and on top of it ``particles``, ``iterations``,
``object_points``, ``penetration`` (points / sdf), ``contact_refresh``, ``batch`` (grasps per
search, 10), ``clamp_joints`` (false), ``threads`` (1; the caller's setting is restored).
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np
import torch

from baselines.gendexgrasp.checkpoint import load_model
from baselines.gendexgrasp.config import PENETRATION_MODES, SEARCHES, SearchConfig
from baselines.gendexgrasp.contact_map import sample_object
from baselines.gendexgrasp.search import search_batch, search_hand_points
from ggn_bench.api import (
    GGNError,
    GraspBatch,
    GraspObject,
    HandModel,
    LearnedGenerator,
    SDFQuery,
    matrix_to_pose,
)

GENERATOR_VERSION = "3"  # 2: the search options (search=fast by default), batched search; 3: fast refreshes
# the argmin every 16th iteration (was 8th), so a run of version 2 is not resumed with it
SHIPPED = Path(__file__).parent / "checkpoints" / "gendexgrasp_cpu.pt"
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


def _int_option(name: str, value: object, minimum: int) -> int:
    try:
        v = int(value)
    except (TypeError, ValueError):
        raise GGNError(f"gendexgrasp: {name}={value!r}: an integer is needed") from None
    if v < minimum:
        raise GGNError(f"gendexgrasp: {name} must be >= {minimum}, got {v}")
    return v


class GenDexGraspGenerator(LearnedGenerator):
    name = "gendexgrasp"
    autograd = True  # the search descends its energy by gradient

    def __init__(self, checkpoint: str | None = None, search: str = "fast", particles: int | None = None,
                 iterations: int | None = None, object_points: int | None = None, penetration: str | None = None,
                 contact_refresh: int | None = None, batch: int | None = None, clamp_joints: bool | str = False,
                 threads: int = 1) -> None:
        path = Path(checkpoint).expanduser() if checkpoint not in (None, "") else SHIPPED
        if search not in SEARCHES:
            raise GGNError(f"gendexgrasp: search={search!r}: use one of {', '.join(SEARCHES)}")
        if penetration is not None and penetration not in PENETRATION_MODES:
            raise GGNError(f"gendexgrasp: penetration={penetration!r}: use one of {', '.join(PENETRATION_MODES)}")
        changes = {k: _int_option(k, v, m) for k, v, m in (
            ("particles", particles, 1), ("iterations", iterations, 0), ("object_points", object_points, 1),
            ("contact_refresh", contact_refresh, 1), ("batch", batch, 1)) if v is not None}
        if penetration is not None:
            changes["penetration"] = penetration
        if not path.is_file():
            raise GGNError(NO_CHECKPOINT.format(path=path))
        self.model, self.info = load_model(path)
        self.clamp_joints = _flag(clamp_joints)
        self.threads = int(threads)
        self.cfg = self.model.cfg
        self.search: SearchConfig = SEARCHES[search]().replace(**changes)
        if "object_points" not in changes and self.search.object_points > self.cfg.n_object_points:
            self.search = self.search.replace(object_points=self.cfg.n_object_points)  # a smaller map: all of it
        if self.search.object_points > self.cfg.n_object_points:
            raise GGNError(f"gendexgrasp: object_points={self.search.object_points} exceeds the "
                           f"{self.cfg.n_object_points} points the CVAE map is computed on")
        self.version = f"{GENERATOR_VERSION}+{self.info.short_hash}"
        self.deviations = list(self.search.deviations()) + (
            ["joints clamped into the limits after every Adam step (upstream: not clamped)"]
            if self.clamp_joints else [])

    def _sdf(self, obj: GraspObject) -> SDFQuery | None:
        """The object's signed distance grid (cached on disk for assets with a hash), when the
        search's penetration energy needs it."""
        return self.object_sdf(obj) if self.search.penetration == "sdf" else None

    def prepare(self, hand: HandModel, obj: GraspObject) -> None:
        """The object's SDF (``penetration=sdf``), loaded or computed once, untimed."""
        self._sdf(obj)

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
        cfg, k = self.search, self.search.object_points
        palms, qs, energy, pen = [], [], [], []
        timing = {"cvae_s": 0.0, "search_s": 0.0}
        sdf = self._sdf(obj)
        for start in range(0, n, cfg.batch):
            seeds = [_grasp_seed(seed, i) for i in range(start, min(n, start + cfg.batch))]
            t0 = time.perf_counter()
            maps = [self._contact_map(obj, s) for s in seeds]
            t1 = time.perf_counter()
            hps = [search_hand_points(hand, cfg, s) for s in seeds]
            # the search's contact energy on the first k of the map's i.i.d. samples (all 2048 when exact)
            res = search_batch(hps, [m[0][:k] for m in maps], [m[1][:k] for m in maps], [m[2][:k] for m in maps],
                               seeds, cfg, sdf=sdf, clamp_joints=self.clamp_joints).results
            timing["cvae_s"] += t1 - t0
            timing["search_s"] += time.perf_counter() - t1
            for r in res:
                palms.append(hand.palm_from_root_pose(r.root_T.unsqueeze(0))[0])
                qs.append(torch.minimum(torch.maximum(r.q, lo), hi))
                energy.append(r.energy)
                pen.append(r.penetration)
        palm_T = torch.stack(palms).numpy() if palms else np.zeros((0, 4, 4))
        q = torch.stack(qs).numpy() if qs else np.zeros((0, hand.dof))
        info = {"checkpoint": str(self.info.path), "checkpoint_kind": self.info.kind, "search": cfg.name,
                "particles": cfg.particles, "iterations": cfg.iterations, "object_points": cfg.object_points,
                "penetration": cfg.penetration, "contact_refresh": cfg.contact_refresh, "batch": cfg.batch,
                "clamp_joints": self.clamp_joints, "deviations": self.deviations,
                "energy_mean": float(np.mean(energy)) if energy else float("nan"),
                "penetration_energy_mean": float(np.mean(pen)) if pen else float("nan"),
                **{k: round(v, 6) for k, v in timing.items()}}
        return GraspBatch(hand.name, matrix_to_pose(palm_T), q, info=info)
