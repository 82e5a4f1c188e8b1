"""Conditional flow matching: start states, target pairing, the loss, and Euler sampling."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from ggn_bench.graspgraphnet.encoders import HandContext
from ggn_bench.graspgraphnet.handgraph import HandGraph
from ggn_bench.graspgraphnet.model import (
    PALM_DIM,
    GraspGraphNet,
    ObjectContext,
    grasp_from_state,
    state_from_grasp,
)


# ---- start states ------------------------------------------------------------------------------------
def _uniform_directions(n: int, gen: torch.Generator) -> torch.Tensor:
    d = torch.randn(n, 3, generator=gen, dtype=torch.float64)
    return d / d.norm(dim=1, keepdim=True).clamp_min(1e-12)


def _cone_directions(axis: torch.Tensor, cone_rad: float, gen: torch.Generator) -> torch.Tensor:
    """Uniform on the spherical cap of half-angle ``cone_rad`` around each unit ``axis`` (n, 3)."""
    n = axis.shape[0]
    cos_t = 1 - torch.rand(n, generator=gen, dtype=torch.float64) * (1 - math.cos(cone_rad))
    sin_t = (1 - cos_t**2).clamp_min(0).sqrt()
    phi = torch.rand(n, generator=gen, dtype=torch.float64) * 2 * math.pi
    helper = torch.where(axis[:, :1].abs() < 0.9, axis.new_tensor([1.0, 0, 0]), axis.new_tensor([0, 1.0, 0]))
    u = torch.nn.functional.normalize(torch.cross(helper, axis, dim=1), dim=1)
    w = torch.cross(axis, u, dim=1)
    return cos_t[:, None] * axis + sin_t[:, None] * (torch.cos(phi)[:, None] * u + torch.sin(phi)[:, None] * w)


def palm_frames_facing(d: torch.Tensor, roll: torch.Tensor) -> torch.Tensor:
    """Rotations (n, 3, 3) whose +z (palm normal) is -d, rolled by ``roll`` about it."""
    z = -d
    helper = torch.where(z[:, :1].abs() < 0.9, z.new_tensor([1.0, 0, 0]), z.new_tensor([0, 1.0, 0]))
    x = torch.nn.functional.normalize(torch.cross(helper, z, dim=1), dim=1)
    y = torch.cross(z, x, dim=1)
    c, s = torch.cos(roll)[:, None], torch.sin(roll)[:, None]
    return torch.stack([c * x + s * y, -s * x + c * y, z], dim=-1)


def start_palms(points: torch.Tensor, n: int, gen: torch.Generator, standoff: tuple[float, float],
                around: torch.Tensor | None = None, cone_deg: float = 30.0) -> torch.Tensor:
    """Open-hand start palm frames (n, 4, 4), metres, float64.

    The approach direction d (object -> palm) is uniform on the sphere, or within ``cone_deg``
    of ``around`` (n, 3); the palm faces the object (+z = -d) with a uniform roll and sits a
    stand-off beyond the object's extent along d."""
    d = _uniform_directions(n, gen) if around is None else _cone_directions(around, math.radians(cone_deg), gen)
    roll = torch.rand(n, generator=gen, dtype=torch.float64) * 2 * math.pi
    off = standoff[0] + torch.rand(n, generator=gen, dtype=torch.float64) * (standoff[1] - standoff[0])
    support = (points.to(torch.float64) @ d.T).amax(dim=0)  # (n,)
    T = torch.eye(4, dtype=torch.float64).repeat(n, 1, 1)
    T[:, :3, :3] = palm_frames_facing(d, roll)
    T[:, :3, 3] = d * (support + off)[:, None]
    return T


def start_joints(hg: HandGraph, n: int, gen: torch.Generator, spread: float = 0.0) -> torch.Tensor:
    """Start joint vectors (n, J) radians, float64: the open hand, or (``spread`` > 0) the open
    hand moved by up to ``spread`` of each joint's half-range, uniformly, within the limits.

    A fixed open hand makes every start state's joints alike, so the first velocity must carry
    all the information about which target a sample is heading to; spread joints give the
    pairing (see ``joint_cost``) and the network something to tell targets apart by."""
    open_q = hg.open_q.to(torch.float64).expand(n, -1)
    if spread <= 0:
        return open_q  # exactly, not through a normalise round trip: old runs start where they did
    qn = hg.normalize_q(open_q) + spread * (2 * torch.rand(open_q.shape, generator=gen, dtype=torch.float64) - 1)
    return hg.denormalize_q(qn.clamp(-1, 1))


def nearest_targets(T0: torch.Tensor, T1: torch.Tensor, scale: float, rotation_cost: float,
                    qn0: torch.Tensor | None = None, qn1: torch.Tensor | None = None,
                    joint_cost: float = 0.0) -> torch.Tensor:
    """For each start palm (n, 4, 4), the index of the nearest annotated palm among T1 (m, 4, 4):
    translation distance (scaled units) + ``rotation_cost`` x geodesic angle (+ ``joint_cost`` x
    the RMS difference of the normalised joints ``qn0`` (n, J) and ``qn1`` (m, J), when given)."""
    dt = torch.cdist(T0[:, :3, 3] * scale, T1[:, :3, 3] * scale)
    tr = torch.einsum("aij,bij->ab", T0[:, :3, :3], T1[:, :3, :3])
    ang = torch.arccos(((tr - 1) / 2).clamp(-1, 1))
    cost = dt + rotation_cost * ang
    if joint_cost > 0 and qn0 is not None and qn1 is not None and qn0.shape[1]:
        cost = cost + joint_cost * torch.cdist(qn0, qn1) / qn0.shape[1] ** 0.5
    return cost.argmin(dim=1)


# ---- training pairs and loss ------------------------------------------------------------------------
@dataclass(frozen=True)
class Pairing:
    """How a state is paired with its nearest annotated grasp (see :func:`nearest_targets`)."""

    scale: float  # translation scale of the state (metres -> state units)
    rotation_cost: float
    joint_cost: float = 0.0


@dataclass
class FlowPairs:
    x0: torch.Tensor  # (B, 9 + J)
    x1: torch.Tensor  # (B, 9 + J)
    sample_obj: torch.Tensor  # (B,) object index within the batch
    # every object's annotated grasps (palm frames (m, 4, 4), q (m, J)) and the pairing rule, so
    # that a state met along the way can be paired again (``rollout_repair``)
    targets: list[tuple[torch.Tensor, torch.Tensor]] = field(default_factory=list)
    pairing: Pairing | None = None


def nearest_states(hg: HandGraph, x: torch.Tensor, sample_obj: torch.Tensor, pairs: FlowPairs) -> torch.Tensor:
    """For each state x (n, 9 + J) of object ``sample_obj``, the state of the annotated grasp of
    that object nearest to it, under the batch's pairing rule."""
    rule = pairs.pairing
    T, q = grasp_from_state(hg, x.double().cpu(), rule.scale, clip=True)
    out = torch.empty_like(x)
    obj = sample_obj.cpu()
    for o in obj.unique().tolist():
        rows = (obj == o).nonzero()[:, 0]
        T1, q1 = pairs.targets[o]
        j = nearest_targets(T[rows], T1, rule.scale, rule.rotation_cost, hg.normalize_q(q[rows]),
                            hg.normalize_q(q1.to(torch.float64)), rule.joint_cost)
        out[rows.to(x.device)] = state_from_grasp(hg, T1[j], q1[j].to(torch.float64), rule.scale).to(x)
    return out


def make_pairs(hg: HandGraph, objects_points: list[torch.Tensor], grasps: list[tuple[torch.Tensor, torch.Tensor]],
               per_object: int, gen: torch.Generator, scale: float, cone_deg: float,
               standoff: tuple[float, float], rotation_cost: float, joint_spread: float = 0.0,
               joint_cost: float = 0.0) -> FlowPairs:
    """x0 (open hand, approach in a cone around a random annotated grasp's) and x1 (the
    annotated grasp of that object nearest to x0) for ``per_object`` samples per object.

    ``grasps[o]`` = (palm frames (m, 4, 4) float64 metres, q (m, J) radians). With
    ``joint_spread`` the start joints are drawn around the open hand (:func:`start_joints`) and
    with ``joint_cost`` the pairing weighs joints too; at 0 (the paper's recipe) no extra random
    numbers are drawn, so runs without them pair exactly as before."""
    x0s, x1s, ids = [], [], []
    for o, (pts, (T1, q1)) in enumerate(zip(objects_points, grasps)):
        pick = torch.randint(len(T1), (per_object,), generator=gen)
        around = -T1[pick, :3, 2]  # target approach: object -> palm, opposite the palm normal
        T0 = start_palms(pts, per_object, gen, standoff, around, cone_deg)
        q0 = start_joints(hg, per_object, gen, joint_spread)
        j = nearest_targets(T0, T1, scale, rotation_cost, hg.normalize_q(q0), hg.normalize_q(q1.to(torch.float64)),
                            joint_cost)
        x0s.append(state_from_grasp(hg, T0, q0, scale))
        x1s.append(state_from_grasp(hg, T1[j], q1[j], scale))
        ids.append(torch.full((per_object,), o, dtype=torch.long))
    return FlowPairs(torch.cat(x0s).float(), torch.cat(x1s).float(), torch.cat(ids), list(grasps),
                     Pairing(scale, rotation_cost, joint_cost))


def training_states(model: GraspGraphNet, hg: HandGraph, hctx: HandContext, obj: ObjectContext,
                    pairs: FlowPairs, gen: torch.Generator, fixed_t: float | None = None,
                    rollout_fraction: float = 0.0, rollout_steps: int = 3, t0_fraction: float = 0.0,
                    rollout_repair: bool = False,
                    repair_at_endpoint: bool = False) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(t, x_t, target velocity) of a batch: x_t = (1 - t) x0 + t x1 with target x1 - x0,
    t ~ U(0, 1) (0 for direct regression, ``fixed_t`` when given).

    ``t0_fraction`` (not in the paper) puts that share of the samples at t = 0: the first
    velocity decides a few-step path (docs/graspgraphnet.md, rung A), and under t ~ U(0, 1) it
    gets no more weight than the easy late times.

    ``rollout_fraction`` (not in the paper) replaces that share of the samples by the state x_k
    the model's own ``rollout_steps``-step Euler path reaches after k = 1 .. steps - 1 steps,
    at t = k / steps, with target (x1 - x_k) / (1 - t): the velocity that reaches x1 from where
    the sampler actually is. With 0 no extra random numbers are drawn, so the published recipe
    trains exactly as before. ``rollout_repair`` pairs x_k again with the annotated grasp nearest
    to it (not the one x0 was paired with): the later steps learn to land on the grasp nearest
    to wherever the first step left the sampler, which a blurred first step cannot spoil.
    ``repair_at_endpoint`` pairs x_k instead with the grasp nearest to where the model's own
    velocity at x_k would land it at t = 1: a prediction between two grasps is then pulled to
    the one it is nearer, rather than to the mean a state-based target averages to near a
    boundary between them (winner takes all)."""
    x0, x1 = pairs.x0, pairs.x1
    B = x0.shape[0]
    if fixed_t is not None:
        t = x0.new_full((B,), float(fixed_t))
    elif model.cfg.direct_regression:
        t = x0.new_zeros(B)
    else:
        t = torch.rand(B, generator=gen).to(x0.device)
        if t0_fraction > 0:
            t = torch.where((torch.rand(B, generator=gen) < t0_fraction).to(x0.device), torch.zeros_like(t), t)
    xt = (1 - t[:, None]) * x0 + t[:, None] * x1
    target = x1 - x0
    if rollout_fraction > 0 and fixed_t is None and not model.cfg.direct_regression and rollout_steps > 1:
        on = (torch.rand(B, generator=gen) < rollout_fraction).to(x0.device)
        k = torch.randint(1, rollout_steps, (B,), generator=gen).to(x0.device)
        idx = on.nonzero()[:, 0]
        if len(idx):
            sample_obj = pairs.sample_obj.to(x0.device)[idx]
            xk = rollout_states(model, hg, hctx, obj, sample_obj, x0[idx], k[idx], rollout_steps)
            t[idx] = k[idx].to(t.dtype) / rollout_steps
            xt[idx] = xk.to(xt.dtype)
            if repair_at_endpoint:
                with torch.no_grad():
                    vk = model(hg, hctx, obj, sample_obj, xk, t[idx]).float()
                goal = nearest_states(hg, xk + (1 - t[idx, None]) * vk, sample_obj, pairs)
            else:
                goal = nearest_states(hg, xk, sample_obj, pairs) if rollout_repair else x1[idx]
            target[idx] = (goal.to(xt.dtype) - xt[idx]) / (1 - t[idx, None])
    return t, xt, target


def flow_matching_loss(model: GraspGraphNet, hg: HandGraph, hctx: HandContext, obj: ObjectContext,
                       pairs: FlowPairs, gen: torch.Generator, lambda_q: float = 1.0,
                       fixed_t: float | None = None, rollout_fraction: float = 0.0,
                       rollout_steps: int = 3, t0_fraction: float = 0.0,
                       rollout_repair: bool = False, repair_at_endpoint: bool = False) -> dict[str, torch.Tensor]:
    """MSE(v_palm) + lambda_q MSE(v_q) at the states of :func:`training_states`.

    ``fixed_t`` evaluates the loss at one flow time (diagnostics: where along the path a model
    is worse); the direct-regression variant trains at t = 0 only (predicting x1 - x0 from x0)."""
    t, xt, target = training_states(model, hg, hctx, obj, pairs, gen, fixed_t, rollout_fraction, rollout_steps,
                                    t0_fraction, rollout_repair, repair_at_endpoint)
    v = model(hg, hctx, obj, pairs.sample_obj.to(xt.device), xt, t).float()
    loss_palm = ((v[:, :PALM_DIM] - target[:, :PALM_DIM]) ** 2).mean()
    loss_q = ((v[:, PALM_DIM:] - target[:, PALM_DIM:]) ** 2).mean()
    return {"loss": loss_palm + lambda_q * loss_q, "loss_palm": loss_palm, "loss_q": loss_q}


# ---- sampling -----------------------------------------------------------------------------------------
@torch.no_grad()
def rollout_states(model: GraspGraphNet, hg: HandGraph, hctx: HandContext, obj: ObjectContext,
                   sample_obj: torch.Tensor, x0: torch.Tensor, steps_taken: torch.Tensor, steps: int) -> torch.Tensor:
    """Per sample, the state after ``steps_taken[i]`` of the ``steps`` Euler steps
    :func:`integrate` takes from ``x0[i]`` (0 gives x0)."""
    B = x0.shape[0]
    x, out = x0, x0.clone()
    for k in range(int(steps_taken.max()) if B else 0):
        x = x + (1.0 / steps) * model(hg, hctx, obj, sample_obj, x, x.new_full((B,), k / steps)).float()
        done = steps_taken == k + 1
        out[done] = x[done]
    return out


@torch.no_grad()
def integrate(model: GraspGraphNet, hg: HandGraph, hctx: HandContext, obj: ObjectContext, sample_obj: torch.Tensor,
              x0: torch.Tensor, steps: int = 3, static_world_edges: bool = False) -> torch.Tensor:
    """K Euler steps of dx/dt = v from t = 0 to 1 (one step of x1 - x0 for direct regression).

    ``static_world_edges`` builds the world edges once from x0 and keeps them (ablation)."""
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    B = x0.shape[0]
    if model.cfg.direct_regression:
        steps = 1
    edges = None
    if static_world_edges and model.world_layers is not None:
        edges = model.world_edges(hg, hctx, obj, sample_obj, x0)
    x = x0
    dt = 1.0 / steps
    for k in range(steps):
        t = x.new_full((B,), k * dt)
        x = x + dt * model(hg, hctx, obj, sample_obj, x, t, edges).float()
    return x
