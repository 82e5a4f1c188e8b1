"""Grasp synthesis for any hand: optimise candidates, validate them in simulation, keep successes.

Per (hand, object), in rounds until ``per_object`` grasps are validated or ``max_rounds`` is
reached:

1. ``batch`` initial states around the object's convex hull (``initialization``);
2. DexGraspNet's annealing on the energy of ``energy`` over the object's SDF (``optimizer``),
   ``annealing.steps`` of it (0: none);
3. every finger closed onto the object from where the optimiser left it (``settle``): the
   protocol's squeeze moves a joint only 15 % of its range, so a hovering finger never helps;
4. free filters: penetration by the SDF <= ``max_penetration_mm`` (+ the SDF's error): a
   deeper candidate would be discarded after its trial anyway (the trial measures the exact
   depth into the convex parts, which decides); and, where the recipe asks, the thumb and at
   least ``min_fingers_touching`` fingers touching the object after settling;
5. the protocol's perturbation test (``GraspEvaluator``, default ``Protocol``), in candidate
   order, stopping once the pair has enough; with ``give_up_beyond_m`` a trial whose object
   has left the hand ends there (a failure either way; a success is always simulated in full).

Recipes (``RECIPES``):

* ``dexgraspnet``: the optimiser above, 150 steps (what ``SynthConfig()`` is);
* ``approach``: no optimisation at all: palms placed 0-15 mm off the hull facing it, every
  finger closed onto the object, candidates without the thumb and a second finger touching
  dropped, trials of lost objects given up early;
* ``fast`` (the default): ``approach`` plus 30 annealing steps with one contact per finger and
  the thumb-finger opposition term (``energy.py``), which lifts Allegro's and Shadow's pass rates;
* ``learned``: ``fast``, but the initial states are a registered generator's grasps
  (``start_method``, default ``graspgraphnet`` with its contact refinement; ``start_options``
  pass a checkpoint): a model trained on earlier data proposes, the optimiser and the
  simulator still decide.  Step 1 is then that generator's ``generate``.

On the training objects ``fast`` keeps 5-30 times more grasps per minute than ``dexgraspnet``
(docs/data.md): the simulator, not the optimiser, sets the pace.

Every random draw comes from the pair's seed (``pair_seed(seed, hand, object)``, as in
``ggn-bench run``) and the round number, and torch runs on one thread, so a pair's grasps do
not depend on the worker count, the order of pairs, or what else ran.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import torch
import trimesh

from ggn_bench.bench.provenance import pair_seed
from ggn_bench.contact.sdf import DEFAULT_RESOLUTION, SDFQuery, load_sdf
from ggn_bench.contact.settle import FingerSettler
from ggn_bench.data.energy import (
    ContactSlots,
    Energy,
    EnergyWeights,
    HandGeometry,
    grasp_energy,
    palm_matrix,
    thumb_fingers,
)
from ggn_bench.data.format import GRASP_SCHEMA
from ggn_bench.data.initialization import InitParams, initial_states
from ggn_bench.data.optimizer import AnnealingParams, anneal
from ggn_bench.errors import GGNError
from ggn_bench.geometry import matrix_to_pose, pose_to_matrix
from ggn_bench.hands.model import HandModel
from ggn_bench.sim.protocol import Protocol

SYNTH_VERSION = "1"
SIM_CHUNK = 8  # trials per evaluator call; a pair stops simulating once it has enough
PREFILTER_SLACK_MM = 0.5  # the SDF's error: a borderline candidate is simulated, then judged exactly


@dataclass(frozen=True)
class SynthConfig:
    """Everything that decides a synthesized dataset (recorded in its manifest)."""

    per_object: int = 100
    batch: int = 128
    max_rounds: int = 8
    n_contact: int = 4
    contact_rule: str = "any"  # or "per_finger" (energy.ContactSlots)
    annealing: AnnealingParams = field(default_factory=lambda: AnnealingParams(steps=150))
    init: InitParams = field(default_factory=InitParams)
    # DexGraspNet's weights but w_pen 1000: at 100 too many candidates end > 5 mm deep
    weights: EnergyWeights = field(default_factory=lambda: EnergyWeights(pen=1000.0))
    settle: bool = True
    max_penetration_mm: float = 5.0
    # free filters after settling (0 / False: none, as DexGraspNet); a hand without a thumb skips that one
    min_fingers_touching: int = 0
    thumb_touching: bool = False
    give_up_beyond_m: float | None = None  # GraspEvaluator.run: end a trial once the object is this far
    hopeless_rounds: int | None = None  # a pair with no grasp after this many rounds stops (its hand cannot hold it)
    sdf_resolution: int = DEFAULT_RESOLUTION
    protocol: Protocol = field(default_factory=Protocol)
    # initial states from a registered generator's grasps instead of the hull (None: the hull)
    start_method: str | None = None
    start_options: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["protocol"] = self.protocol.to_dict()
        d["version"] = SYNTH_VERSION
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SynthConfig:
        d = {k: v for k, v in d.items() if k != "version"}
        nested = {"annealing": AnnealingParams, "init": InitParams, "weights": EnergyWeights}
        for k, kind in nested.items():
            if k in d:
                d[k] = kind(**{f: tuple(v) if isinstance(v, list) else v for f, v in d[k].items()})
        if "protocol" in d:
            d["protocol"] = Protocol.from_dict(d["protocol"])
        return cls(**d)


def approach_recipe() -> SynthConfig:
    """No optimiser: the hand approaches the hull and closes (measured in docs/data.md)."""
    return SynthConfig(annealing=AnnealingParams(steps=0), init=InitParams(distance=(0.0, 0.015), bend=(0.0, 0.1)),
                       min_fingers_touching=2, thumb_touching=True, give_up_beyond_m=0.10, hopeless_rounds=2)


def fast_recipe() -> SynthConfig:
    """``approach``'s start, then 30 annealing steps with one contact per finger and the opposition
    term: the default (docs/data.md)."""
    return dataclasses.replace(approach_recipe(), annealing=AnnealingParams(steps=30), contact_rule="per_finger",
                               weights=EnergyWeights(pen=1000.0, opp=1.0))


def learned_recipe() -> SynthConfig:
    """``fast`` started from GraspGraphNet's refined grasps (its shipped checkpoint unless
    ``start_options`` names one) instead of the hull (docs/data.md)."""
    return dataclasses.replace(fast_recipe(), start_method="graspgraphnet", start_options={"refine": True})


RECIPES: dict[str, Callable[[], SynthConfig]] = {"fast": fast_recipe, "approach": approach_recipe,
                                                 "learned": learned_recipe, "dexgraspnet": SynthConfig}


def recipe(name: str) -> SynthConfig:
    """The config of a named recipe; an unknown name is a one-line error listing the known ones."""
    if name not in RECIPES:
        raise GGNError(f"unknown recipe '{name}'; choose one of {', '.join(RECIPES)}")
    return RECIPES[name]()


@dataclass
class PairReport:
    """What one (hand, object) cost and yielded."""

    hand: str
    object: str
    wanted: int = 0  # per_object when the pair was synthesized
    rounds: int = 0
    candidates: int = 0  # optimised
    filtered: int = 0  # rejected by the free filters before simulation
    simulated: int = 0
    validated: int = 0  # simulated successes within the penetration limit
    kept: int = 0  # validated grasps stored (at most per_object)
    optimize_s: float = 0.0
    simulate_s: float = 0.0

    @property
    def pass_rate(self) -> float:
        """Validated share of the candidates that had a fair chance (optimised and not skipped)."""
        judged = self.filtered + self.simulated
        return self.validated / judged if judged else float("nan")


ProgressFn = Callable[[dict[str, Any]], None]


@dataclass
class Candidates:
    """One round's optimised and settled grasps, ready for validation."""

    palm_pose: np.ndarray  # (n, 7)
    q: np.ndarray  # (n, J)
    root_T: np.ndarray  # (n, 4, 4)
    penetration_mm: np.ndarray  # (n,) from the SDF (the trial measures it exactly)
    energy: Energy  # of the stored (settled) state
    touching: np.ndarray  # (n, fingers) bool: the finger touches the object after settling


def _round_seed(seed: int, round_index: int) -> tuple[np.random.Generator, torch.Generator]:
    ss = np.random.SeedSequence([seed, round_index])
    rng = np.random.default_rng(ss)
    return rng, torch.Generator().manual_seed(int(ss.generate_state(1, np.uint64)[0] >> 1))


class PairSynthesizer:
    """Synthesis state for one (hand, object): the SDF, hull, hand geometry and evaluator."""

    def __init__(self, hand: HandModel, obj, cfg: SynthConfig) -> None:
        from ggn_bench.sim.backends import make_evaluator

        self.hand, self.obj, self.cfg = hand, obj, cfg
        self.geo = HandGeometry.build(hand)
        self.slots = ContactSlots.build(self.geo, cfg.n_contact, cfg.contact_rule)
        self.sdf = SDFQuery(load_sdf(obj, cfg.sdf_resolution))
        self.hull = trimesh.util.concatenate(list(obj.convex_parts)).convex_hull
        # named, not the default: every grasp of a training set is validated in SAPIEN
        self.evaluator = make_evaluator("sapien", hand, obj, cfg.protocol)
        self.settler = FingerSettler(hand)
        self.thumbs = thumb_fingers(hand)
        self._hand_hash = hand.spec.content_hash()

    def energy_fn(self, pose: torch.Tensor, contacts: torch.Tensor):
        return grasp_energy(self.hand, self.geo, self.sdf, pose, contacts, self.cfg.weights)

    def start_states(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 9 + J) initial states: around the hull, or the start generator's grasps (a
        non-finite proposal is replaced by a hull state, so a round always has ``n``)."""
        hull = initial_states(self.hand, self.hull, n, rng, self.cfg.init)
        if self.cfg.start_method is None:
            return hull
        gen = start_generator(self.cfg.start_method, tuple(sorted(self.cfg.start_options.items())))
        gen.prepare(self.hand, self.obj)
        batch = gen.generate(self.hand, self.obj, n, seed=int(rng.integers(2**31)))
        T = pose_to_matrix(torch.as_tensor(np.asarray(batch.palm_pose, dtype=np.float64))).numpy()
        q = np.clip(np.asarray(batch.q, dtype=np.float64), self.hand.lower, self.hand.upper)
        x = np.concatenate([T[:, :3, 3], T[:, :3, 0], T[:, :3, 1], q], axis=1)
        if x.shape != hull.shape:
            raise GGNError(f"start method {self.cfg.start_method!r} returned {x.shape[0]} grasps of "
                           f"{x.shape[1] - 9} joints for {self.hand.name}, wanted {n} of {self.hand.dof}")
        bad = ~np.isfinite(x).all(axis=1)
        x[bad] = hull[bad]
        return x

    def optimise(self, n: int, rng: np.random.Generator, gen: torch.Generator):
        """Optimised states (n, 9 + J), their contacts and energies."""
        x0 = torch.as_tensor(self.start_states(n, rng), dtype=torch.float32)
        c0 = self.slots.draw(n, gen)
        return anneal(self.energy_fn, x0, c0, self.slots, self.geo.lower, self.geo.upper,
                      self.cfg.annealing, gen)

    def candidates(self, n: int, round_index: int, seed: int) -> Candidates:
        """One round: optimise ``n`` states, settle the fingers, measure penetration."""
        hand, cfg = self.hand, self.cfg
        rng, gen = _round_seed(seed, round_index)
        res = self.optimise(n, rng, gen)  # steps = 0: the initial states as they are
        pose = res.pose.detach().double()
        palm_T = palm_matrix(pose)
        root_T = hand.root_pose_from_palm(palm_T).numpy()
        q = np.clip(pose[:, 9:].numpy(), hand.lower, hand.upper)
        if cfg.settle:
            q = self.settler.settle(q, root_T, self.sdf)
        with torch.no_grad():  # the energy of what is stored (after settling); SDF penetration
            energy = self.energy_fn(torch.cat([pose[:, :9], torch.as_tensor(q)], dim=1).float(), res.contacts)
            pts = hand.surface_points(torch.as_tensor(q), torch.as_tensor(root_T)).float()
            depth_mm = 1000.0 * self.sdf.depth(pts).flatten(1).amax(dim=1).double().numpy()
        touching = self.settler.touching(q, torch.as_tensor(root_T), self.sdf)
        return Candidates(matrix_to_pose(palm_T.numpy()), q, root_T, depth_mm, energy, touching)

    def passes_filters(self, c: Candidates) -> np.ndarray:
        """(n,) bool: worth a trial (step 4 of the module docstring)."""
        cfg = self.cfg
        ok = c.penetration_mm <= cfg.max_penetration_mm + PREFILTER_SLACK_MM
        ok &= c.touching.sum(axis=1) >= cfg.min_fingers_touching
        if cfg.thumb_touching and self.thumbs:
            ok &= c.touching[:, self.thumbs].any(axis=1)
        return ok

    def row(self, c: Candidates, i: int, trial) -> dict[str, Any]:
        return {
            "hand": self.hand.name, "hand_hash": self._hand_hash, "object": self.obj.name,
            "object_hash": self.obj.asset_hash, "source": "synth",
            "palm_pose": c.palm_pose[i].tolist(), "q": c.q[i].tolist(), "energy": float(c.energy.total[i]),
            "energy_terms": json.dumps({term: float(v[i]) for term, v in c.energy.terms.items()}),
            "sim_success": True, "final_displacement_m": trial.final_displacement_m,
            "penetration_mm": trial.penetration_mm, "contact_links": trial.contact_links,
        }

    def run(self, seed: int, progress: ProgressFn | None = None) -> tuple[pd.DataFrame, PairReport]:
        """Rounds until ``per_object`` grasps are validated or ``max_rounds`` is used up."""
        cfg, hand, obj = self.cfg, self.hand, self.obj
        emit = progress or (lambda event: None)
        report = PairReport(hand.name, obj.name, wanted=cfg.per_object)
        kept: list[dict[str, Any]] = []
        for r in range(cfg.max_rounds):
            if len(kept) >= cfg.per_object:
                break
            if cfg.hopeless_rounds is not None and r >= cfg.hopeless_rounds and not kept:
                break
            n = cfg.batch  # a step costs about the same for 16 or 128 states; trials stop when enough
            t0 = time.perf_counter()
            c = self.candidates(n, r, seed)
            passes = self.passes_filters(c)
            report.rounds += 1
            report.candidates += n
            report.filtered += int((~passes).sum())
            report.optimize_s += time.perf_counter() - t0
            emit({"event": "optimised", "hand": hand.name, "object": obj.name, "candidates": n})
            todo = np.flatnonzero(passes)
            for k in range(0, len(todo), SIM_CHUNK):
                if len(kept) >= cfg.per_object:
                    break
                idx = todo[k:k + SIM_CHUNK]
                t1 = time.perf_counter()
                trials = self.evaluator.run(c.q[idx], c.root_T[idx], cfg.give_up_beyond_m)
                report.simulated += len(idx)
                report.simulate_s += time.perf_counter() - t1
                good = [(i, t) for i, t in zip(idx, trials) if t.success and t.penetration_mm <= cfg.max_penetration_mm]
                report.validated += len(good)
                new = [self.row(c, i, t) for i, t in good[: cfg.per_object - len(kept)]]
                kept += new
                emit({"event": "simulated", "hand": hand.name, "object": obj.name,
                      "simulated": len(idx), "validated": len(new)})
        report.kept = len(kept)
        return pd.DataFrame.from_records(kept, columns=GRASP_SCHEMA.names), report


@functools.lru_cache(maxsize=2)
def start_generator(method: str, options: tuple[tuple[str, Any], ...]):
    """The start generator, built once per process (a checkpoint loads once for all pairs)."""
    from ggn_bench.generators.registry import create_generator

    return create_generator(method, **dict(options))


def synthesize_pair(hand: HandModel, obj, cfg: SynthConfig, seed: int,
                    progress: ProgressFn | None = None) -> tuple[pd.DataFrame, PairReport]:
    """Validated grasps (GRASP_SCHEMA rows, at most ``cfg.per_object``) of one pair."""
    return PairSynthesizer(hand, obj, cfg).run(pair_seed(seed, hand.name, obj.name), progress)
