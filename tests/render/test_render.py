"""Grasp renderings: the posed hand mesh follows FK, PNGs are deterministic, the command draws a run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
import trimesh
from typer.testing import CliRunner

from ggn_bench.bench.run import RunConfig, run_benchmark
from ggn_bench.cli import app
from ggn_bench.errors import GGNError
from ggn_bench.hands import load_hand
from ggn_bench.render.cli import Outcome, figure_title, select_trials
from ggn_bench.render.draw import GraspPicture, posed_hand_mesh, render_grasps
from ggn_bench.store import RunMeta, read_chunks


@pytest.fixture(scope="module")
def allegro():
    return load_hand("allegro")


def test_posed_mesh_is_every_link_mesh_at_its_fk_frame(allegro) -> None:
    rng = np.random.default_rng(0)
    q = allegro.lower + rng.uniform(size=allegro.dof) * (allegro.upper - allegro.lower)
    root = trimesh.transformations.random_rotation_matrix(rng.uniform(size=3))
    root[:3, 3] = [0.1, -0.05, 0.2]
    mesh = posed_hand_mesh(allegro, q, root)
    frames = allegro.forward_kinematics(torch.as_tensor(q[None]), torch.as_tensor(root[None]))[0].numpy()
    expected = [trimesh.transform_points(m.vertices, frames[allegro.link_names.index(name)])
                for name, m in allegro.collision_meshes.items()]
    assert np.allclose(mesh.vertices, np.concatenate(expected), atol=1e-9)
    assert len(mesh.faces) == sum(len(m.faces) for m in allegro.collision_meshes.values())
    # the fingertips' surface points lie on the drawn geometry's scale: same bounding box as the
    # points the simulator-facing penetration test uses, to a few millimetres
    pts = allegro.surface_points(torch.as_tensor(q[None]), torch.as_tensor(root[None]))[0].reshape(-1, 3).numpy()
    pts = pts[np.abs(pts).sum(axis=1) > 0]
    assert np.all(pts.min(0) >= mesh.bounds[0] - 5e-3) and np.all(pts.max(0) <= mesh.bounds[1] + 5e-3)
    with pytest.raises(GGNError, match="non-finite"):
        posed_hand_mesh(allegro, np.full(allegro.dof, np.nan), root)


def test_render_writes_the_same_png_for_the_same_grasps(allegro, tmp_path: Path) -> None:
    obj = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24)
    root = np.eye(4)
    root[:3, 3] = [0.0, 0.0, -0.12]
    grasps = [GraspPicture(np.asarray(allegro.open_q), root, "#0 success", True),
              GraspPicture(np.asarray(allegro.open_q), root, "#1 failure", False)]
    a = render_grasps(allegro, obj, grasps, tmp_path / "a.png", title="test")
    b = render_grasps(allegro, obj, grasps, tmp_path / "b.png", title="test")
    assert a.read_bytes().startswith(b"\x89PNG") and a.read_bytes() == b.read_bytes()
    assert render_grasps(allegro, obj, grasps[:1], tmp_path / "c.png").read_bytes() != a.read_bytes()
    with pytest.raises(GGNError, match="no grasps"):
        render_grasps(allegro, obj, [], tmp_path / "d.png")


def test_trial_selection() -> None:
    rows = pd.DataFrame({"grasp_index": [3, 0, 1, 2, 4, 5], "success": [True, False, True, False, False, True],
                         "failure": [None, None, None, "generator raised", None, None]})
    def picked(outcome, count=2, indices=None):
        return select_trials(rows, outcome, indices, count)["grasp_index"].tolist()
    assert picked(Outcome.any, 3) == [0, 1, 3]  # in grasp order
    assert picked(Outcome.success, 5) == [1, 3, 5] and picked(Outcome.failure, 5) == [0, 4]  # 2 never ran
    assert picked(Outcome.both, 2) == [1, 0] and picked(Outcome.both, 5) == [1, 3, 5, 0, 4]
    assert picked(Outcome.failure, indices=[5, 0]) == [5, 0]
    with pytest.raises(GGNError, match="grasp index 2 is not among the trials that ran"):
        picked(Outcome.any, indices=[2])


def test_figure_title_labels_options_as_the_report_does() -> None:
    meta = RunMeta("graspgraphnet", "2", {"steps": 10, "refine": True}, {}, "p", 0, 100)
    assert figure_title(meta, "allegro", "proc40/mug") == \
        "graspgraphnet [refine=true, steps=10]: allegro on proc40/mug"
    plain = RunMeta("heuristic", "1", {}, {}, "p", 0, 100)
    assert figure_title(plain, "barrett", "proc40/mug") == "heuristic: barrett on proc40/mug"


def test_render_command_draws_trials_of_a_run(tmp_path: Path) -> None:
    mesh = tmp_path / "cyl.stl"
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24).export(mesh)
    run_benchmark(RunConfig(method="random", hands=("barrett",), objects=(str(mesh),), grasps=3,
                            workers=1, out=tmp_path / "results"))
    run_dir = next((tmp_path / "results").iterdir())
    obj = read_chunks(run_dir)["object"].iloc[0]
    runner = CliRunner()
    out = tmp_path / "r.png"
    res = runner.invoke(app, ["render", str(run_dir), "--hand", "barrett", "--object", obj, "--count", "2",
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "(2 grasps)" in res.output and out.read_bytes().startswith(b"\x89PNG")
    res = runner.invoke(app, ["render", str(run_dir), "--hand", "barrett", "--object", obj, "--grasp", "7"])
    assert isinstance(res.exception, GGNError) and "grasp index 7" in str(res.exception)
    res = runner.invoke(app, ["render", str(run_dir), "--hand", "allegro", "--object", obj])
    assert isinstance(res.exception, GGNError) and "no trials of allegro" in str(res.exception)
