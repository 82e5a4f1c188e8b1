"""The simulator backends: one factory by name, and a trial record that needs no simulator."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh

from ggn_bench.errors import GGNError
from ggn_bench.sim.backends import DEFAULT_SIM_BACKEND, SIM_BACKENDS, check_backend, make_evaluator
from ggn_bench.store import UNRECORDED_SIM_BACKEND

PACKAGE = Path(__file__).resolve().parents[2] / "ggn_bench"


def test_the_factory_builds_the_named_backend_and_refuses_others():
    from types import SimpleNamespace

    from ggn_bench.hands import load_hand
    from ggn_bench.sim.protocol import Protocol
    from ggn_bench.sim.sapien_eval import GraspEvaluator

    obj = SimpleNamespace(name="box", convex_parts=[trimesh.creation.box((0.05, 0.05, 0.05))])
    ev = make_evaluator("sapien", load_hand("barrett"), obj, Protocol())
    assert isinstance(ev, GraspEvaluator)
    with pytest.raises(GGNError, match=r"--sim-backend 'bullet': choose one of sapien, maniskill"):
        make_evaluator("bullet", load_hand("barrett"), obj, Protocol())
    assert check_backend(DEFAULT_SIM_BACKEND) in SIM_BACKENDS


def test_the_default_backend_is_the_one_old_runs_read_as():
    """Runs on the default keep the identity of runs made before the backend was recorded; a new
    default would give new runs a new id, which is right, but it should be a decision: this
    test then changes with it."""
    assert DEFAULT_SIM_BACKEND == UNRECORDED_SIM_BACKEND == "sapien"


def test_importing_the_factory_and_the_trial_record_loads_no_simulator():
    code = ("import sys; import ggn_bench.sim.backends, ggn_bench.sim.trial; "
            "print(sorted(m for m in ('sapien', 'mani_skill', 'torch') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_evaluators_are_built_only_by_the_factory():
    """run, verify and synthesis get their evaluator from sim/backends.py, never by class."""
    builders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.parent.name == "sim":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call)
                    and getattr(node.func, "id", None) in ("GraspEvaluator", "ManiSkillEvaluator")):
                builders.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}")
    assert builders == []


def test_an_evaluator_reads_the_hands_urdf_as_parsed_at_load(monkeypatch):
    """Building an evaluator for a loaded hand parses no URDF again (the physics copy is cached
    on disk by content; the drive limits and inertia checks read the hand's own tree)."""
    from types import SimpleNamespace

    from ggn_bench.hands import load_hand
    from ggn_bench.sim import hand_physics
    from ggn_bench.sim.protocol import Protocol

    hand = load_hand("allegro")
    obj = SimpleNamespace(name="box", convex_parts=[trimesh.creation.box((0.05, 0.05, 0.05))])
    make_evaluator("sapien", hand, obj, Protocol())  # warms the physics copy's cache

    def parse(*args, **kwargs):
        raise AssertionError(f"parsed again: {args}")
    monkeypatch.setattr(hand_physics, "read_urdf_tree", parse)
    make_evaluator("sapien", hand, obj, Protocol())
    assert hand_physics.inertia_problems(hand.urdf_tree) == []
