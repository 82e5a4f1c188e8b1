"""Grasp renderings: the hand posed on the object, to look at why a grasp fails.

Drawn with matplotlib's 3-D axes on the Agg canvas, so it needs no render device (SAPIEN's
renderer has none on a headless CPU machine) and the same grasps give the same PNG bytes.
The hand is its collision geometry, the shapes the simulator collides, not the visual
meshes, so what the picture shows is what the perturbation test saw. Each grasp is drawn
from two sides of its palm (along the palm's x and y axes), where the fingers' wrap shows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from ggn_bench.errors import GGNError
from ggn_bench.figures import save_png
from ggn_bench.hands.model import HandModel

DPI = 110
PANEL_INCHES = 3.6
OBJECT_RGB = (0.72, 0.72, 0.74)
OUTCOME_RGB = {True: (0.20, 0.62, 0.32), False: (0.80, 0.25, 0.22), None: (0.25, 0.45, 0.80)}


@dataclass(frozen=True)
class GraspPicture:
    """One grasp to draw: actuated joints (J,), root-link pose (4, 4) in the object frame."""

    q: np.ndarray
    root_T: np.ndarray
    title: str = ""
    success: bool | None = None  # colours the hand: green / red / blue when unknown


def posed_hand_mesh(hand: HandModel, q: np.ndarray, root_T: np.ndarray) -> trimesh.Trimesh:
    """The hand's collision geometry at joints ``q`` with its root link at ``root_T``, as one mesh."""
    q = np.asarray(q, dtype=np.float64).reshape(1, hand.dof)
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(root_T)):
        raise GGNError(f"{hand.name}: cannot draw a grasp with non-finite joints or pose")
    root = torch.tensor(np.asarray(root_T, dtype=np.float64)[None])
    frames = hand.forward_kinematics(torch.as_tensor(q), root)[0].numpy()
    index = {name: i for i, name in enumerate(hand.link_names)}
    parts = []
    for name, mesh in hand.collision_meshes.items():
        m = mesh.copy()
        m.apply_transform(frames[index[name]])
        parts.append(m)
    return trimesh.util.concatenate(parts)


def _view_angles(direction: np.ndarray) -> tuple[float, float]:
    """matplotlib (elevation, azimuth) in degrees of a camera looking from ``direction``."""
    d = direction / np.linalg.norm(direction)
    return float(np.degrees(np.arcsin(np.clip(d[2], -1, 1)))), float(np.degrees(np.arctan2(d[1], d[0])))


def _shaded(mesh: trimesh.Trimesh, rgb: tuple[float, float, float], light: np.ndarray) -> np.ndarray:
    """Per-face colours lit by a head light (two-sided, so inverted normals still show)."""
    intensity = 0.35 + 0.65 * np.abs(mesh.face_normals @ light)
    return np.clip(np.asarray(rgb)[None, :] * intensity[:, None], 0, 1)


def _draw(ax, obj_mesh: trimesh.Trimesh, hand_mesh: trimesh.Trimesh, rgb, direction: np.ndarray) -> None:
    light = direction / np.linalg.norm(direction)
    tris = np.concatenate([obj_mesh.triangles, hand_mesh.triangles])
    colours = np.concatenate([_shaded(obj_mesh, OBJECT_RGB, light), _shaded(hand_mesh, rgb, light)])
    ax.add_collection3d(Poly3DCollection(tris, facecolors=colours, edgecolors=colours, linewidths=0.3))
    # frame the object and the part of the hand near it (a forearm can reach far)
    lo, hi = obj_mesh.bounds
    centre, half = (lo + hi) / 2, 0.75 * float(np.max(hi - lo))
    near = hand_mesh.vertices[np.linalg.norm(hand_mesh.vertices - centre, axis=1) < 3 * half]
    if len(near):
        lo, hi = np.minimum(lo, near.min(0)), np.maximum(hi, near.max(0))
        centre, half = (lo + hi) / 2, 0.55 * float(np.max(hi - lo))
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1), zoom=1.45)
    ax.view_init(*_view_angles(direction))
    ax.set_axis_off()


def render_grasps(hand: HandModel, obj_mesh: trimesh.Trimesh, grasps: Sequence[GraspPicture], out_png: Path,
                  *, title: str = "") -> Path:
    """One row per grasp, two views each (along the palm's x and y axes), written to
    :func:`png_path` of ``out_png``; returns the path written."""
    if not grasps:
        raise GGNError(f"{out_png}: no grasps to draw")
    palm = hand.palm_from_root_pose(torch.as_tensor(np.stack([g.root_T for g in grasps]), dtype=torch.float64)).numpy()
    fig = Figure(figsize=(2 * PANEL_INCHES, PANEL_INCHES * len(grasps) + (0.4 if title else 0)), layout="constrained")
    if title:
        fig.suptitle(title, fontsize="medium")
    for row, (g, frame) in enumerate(zip(grasps, palm, strict=True)):
        hand_mesh = posed_hand_mesh(hand, g.q, g.root_T)
        for col, axis in enumerate((0, 1)):
            ax = fig.add_subplot(len(grasps), 2, 2 * row + col + 1, projection="3d")
            _draw(ax, obj_mesh, hand_mesh, OUTCOME_RGB[g.success], frame[:3, axis])
            if col == 0 and g.title:
                ax.set_title(g.title, fontsize="small", loc="left")
    return save_png(fig, png_path(out_png), DPI)


def png_path(out: Path) -> Path:
    """Where a drawing asked for at ``out`` is written: ``out`` itself when it names a .png
    file, else ``out`` with ``.png`` added (``--out grasps`` writes ``grasps.png``)."""
    out = Path(out)
    return out if out.suffix.lower() == ".png" else out.with_name(out.name + ".png")
