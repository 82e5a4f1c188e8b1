"""The method template: installed as an outside package, found by its entry point, run."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ggn_bench.api import GraspBatch, LearnedGenerator
from ggn_bench.hands import load_hand

TEMPLATE = Path(__file__).resolve().parents[2] / "baselines" / "_template"


def test_the_template_generates_open_hand_grasps_deterministically():
    from types import SimpleNamespace

    from baselines._template.generator import TemplateGenerator

    hand = load_hand("allegro")
    pts = np.random.default_rng(0).normal(scale=0.03, size=(256, 3))
    obj = SimpleNamespace(name="blob", points=pts, normals=pts)
    gen = TemplateGenerator(standoff=0.01)
    a, b = (gen.generate(hand, obj, 8, seed=3) for _ in range(2))
    assert isinstance(gen, LearnedGenerator) and isinstance(a, GraspBatch)
    assert a.palm_pose.shape == (8, 7) and np.array_equal(a.palm_pose, b.palm_pose)
    assert np.allclose(a.q, hand.open_q)
    dist = np.linalg.norm(a.palm_pose[:, :3] - pts.mean(axis=0), axis=1)
    assert dist.min() > 0.01, "the palm sits beyond the surface"


@pytest.mark.slow
def test_a_method_made_from_the_template_runs_from_an_outside_package(tmp_path: Path):
    """Copy the template as ``my_method`` with its example pyproject, pip-install it into a
    temporary target (no network, no build isolation), and run it through ``ggn-bench run``:
    only its entry point tells ggn-bench it exists."""
    pytest.importorskip("setuptools")
    src = tmp_path / "src"
    shutil.copytree(TEMPLATE, src / "my_method", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(src / "my_method" / "pyproject.toml.example", src / "pyproject.toml")
    target = tmp_path / "site"
    pip = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                          "--no-build-isolation", "--target", str(target), str(src)],
                         capture_output=True, text=True)
    assert pip.returncode == 0, pip.stderr
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), os.environ.get("PYTHONPATH", "")])}
    cli = [sys.executable, "-c", "from ggn_bench.cli import main; main()"]
    methods = subprocess.run([*cli, "methods"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert methods.returncode == 0 and "my_method" in methods.stdout, methods.stdout + methods.stderr
    run = subprocess.run([*cli, "run", "--method", "my_method", "--hand", "barrett", "--objects",
                          "proc40/cube_medium", "--grasps", "3", "--out", str(tmp_path / "results"),
                          "--opt", "standoff=0.002", "--no-grasp-metrics"],
                         capture_output=True, text=True, env=env, cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    from ggn_bench.store import find_runs, load_results

    df, metas = load_results(find_runs([tmp_path / "results"]))
    assert len(df) == 3 and df["failure"].isna().all(), df[["failure"]]
    meta = next(iter(metas.values()))
    assert meta.method == "my_method" and meta.options == {"standoff": 0.002}
    bad = subprocess.run([*cli, "run", "--method", "my_method", "--hand", "barrett", "--objects", "proc40/cube_medium",
                          "--grasps", "1", "--out", str(tmp_path / "r2"), "--opt", "stand_off=1"],
                         capture_output=True, text=True, env=env, cwd=tmp_path)
    assert bad.returncode != 0 and "standoff" in bad.stderr, bad.stderr
