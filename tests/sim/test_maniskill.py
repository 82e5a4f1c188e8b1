"""``--sim-backend maniskill``: ManiSkill3's CPU backend agrees with the SAPIEN evaluator on a
small reference set, runs the same interface, parks escaped objects, and the backend is
recorded in rows and runs, which ``report`` and ``check`` refuse to mix unless asked."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import torch
import trimesh

from ggn_bench.errors import GGNError
from ggn_bench.report.check import check_against_reference
from ggn_bench.report.cli import DEFAULT_FORMAT, report_command
from ggn_bench.sim.maniskill_agreement import PairedTrial, agreement
from ggn_bench.store import TRIAL_SCHEMA, RunMeta, load_meta, open_run, read_chunks

needs_maniskill = pytest.mark.skipif(
    importlib.util.find_spec("mani_skill") is None,
    reason='ManiSkill3 is not installed (optional extra: pip install -e ".[dev,gpu]")')


def side_palm(distance: float, roll: float = 0.0) -> np.ndarray:
    """Palm facing the object from +x (normal -x), fingers along +y, turned by ``roll`` about the normal."""
    T = np.eye(4)
    x_axis, z_axis = np.array([0.0, 1.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    T[:3, :3] = np.stack([x_axis, np.cross(z_axis, x_axis), z_axis], axis=1)
    c, s = np.cos(roll), np.sin(roll)
    T[:3, :2] = T[:3, :2] @ np.array([[c, s], [-s, c]])
    T[:3, 3] = [distance, 0.0, 0.0]
    return T


def shapes() -> list[SimpleNamespace]:
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=32)
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    return [SimpleNamespace(name="cylinder", mesh=cyl, convex_parts=[cyl]),
            SimpleNamespace(name="sphere", mesh=ball, convex_parts=[ball])]


def grasps(hand, obj, gaps=(0.002, 0.012), rolls=(0.0, np.pi / 4, np.pi / 2)):
    """Heuristic closures of palms around the object: some hold, some do not."""
    from ggn_bench.contact.penetration import part_planes
    from ggn_bench.generators.heuristic import close_until_contact

    palms = np.stack([side_palm(0.03 + g, r) for g in gaps for r in rolls])
    q = close_until_contact(hand, part_planes(obj.convex_parts), palms)
    return q, hand.root_pose_from_palm(torch.as_tensor(palms)).numpy()


@needs_maniskill
def test_agrees_with_the_sapien_evaluator_on_a_small_reference_set():
    from ggn_bench.hands import load_hand
    from ggn_bench.sim.maniskill_eval import ESCAPE_M, ManiSkillEvaluator
    from ggn_bench.sim.protocol import Protocol
    from ggn_bench.sim.sapien_eval import GraspEvaluator

    trials, held = [], []  # held: per trial whose object stayed within ESCAPE_M, are the displacements equal?
    for hand_name in ("allegro", "barrett"):
        hand = load_hand(hand_name)
        for obj in shapes():
            q, roots = grasps(hand, obj)
            a = GraspEvaluator(hand, obj, Protocol(early_exit=False)).run(q, roots)  # the physics alone
            b = ManiSkillEvaluator(hand, obj).run(q, roots)
            trials += [PairedTrial("heuristic", hand_name, obj.name, i, x.success, x.final_displacement_m,
                                   y.success, y.final_displacement_m)
                       for i, (x, y) in enumerate(zip(a, b, strict=True))]
            assert all(r.failure is None for r in b)
            held += [x.final_displacement_m == y.final_displacement_m for x, y in zip(a, b, strict=True)
                     if max(x.final_displacement_m, y.final_displacement_m) < ESCAPE_M]
    result = agreement(trials, Protocol().threshold_m)
    assert result.trials == 24
    assert 0 < sum(t.sapien_success for t in trials) < 24  # the set has both outcomes
    # 24 trials: at most 2 may disagree (ManiSkill3 and SAPIEN share PhysX; only borderline trials may flip)
    assert result.agreeing >= 22, result.to_dict()["disagreeing"]
    assert result.rates_agree
    # both drive the same PhysX with the same inputs: on the machines tried, bit-identical displacements
    assert len(held) >= 12 and sum(held) >= 0.9 * len(held), held


@needs_maniskill
def test_same_interface_as_grasp_evaluator_and_escaped_objects_are_parked():
    from ggn_bench.hands import load_hand
    from ggn_bench.sim.maniskill_eval import ESCAPE_M, ManiSkillEvaluator

    hand = load_hand("allegro")
    obj = shapes()[0]
    ev = ManiSkillEvaluator(hand, obj)
    assert ev.run(np.zeros((0, hand.dof)), np.zeros((0, 4, 4))) == []
    root = hand.root_pose_from_palm(torch.as_tensor(side_palm(0.25)[None])).numpy()
    far = ev.run(hand.open_q[None], root)[0]  # nothing holds the object: the pushes carry it off
    assert not far.success and far.contact_links == 0 and far.failure is None
    assert ESCAPE_M <= far.final_displacement_m < ESCAPE_M + 0.1  # stopped where it passed ESCAPE_M
    with pytest.raises(GGNError, match="give_up_beyond_m"):
        ev.run(hand.open_q[None], root, give_up_beyond_m=0.1)


@needs_maniskill
def test_run_with_the_maniskill_backend_records_it(tmp_path):
    from ggn_bench.bench.run import RunConfig, run_benchmark

    mesh = tmp_path / "cyl.stl"
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24).export(mesh)
    base = dict(method="heuristic", hands=("allegro",), objects=(str(mesh),), grasps=3)
    ms = run_benchmark(RunConfig(**base, out=tmp_path / "runs", sim_backend="maniskill"))
    sp = run_benchmark(RunConfig(**base, out=tmp_path / "runs"))
    assert ms.run_dir != sp.run_dir and load_meta(ms.run_dir).sim_backend == "maniskill"
    a, b = read_chunks(ms.run_dir), read_chunks(sp.run_dir)
    assert set(a["sim_backend"]) == {"maniskill"} and set(b["sim_backend"]) == {"sapien"}
    assert a["failure"].isna().all()
    assert (a["success"].to_numpy() == b["success"].to_numpy()).sum() >= 2
    with pytest.raises(GGNError, match="--sim-backend 'bullet'"):
        RunConfig(**base, sim_backend="bullet").validate()


# ---- recorded backends: no ManiSkill3 needed ------------------------------------------------------
def fake_run(root: Path, backend: str | None, successes: int = 8, n: int = 10) -> Path:
    """A run of 'ggn' on one (hand, object); ``backend=None``: written as before backends were recorded."""
    meta = RunMeta(method="ggn", method_version="1", options={}, protocol={}, protocol_hash="p0", seed=0,
                   grasps=n, sim_backend=backend or "sapien")
    run = open_run(root / (backend or "old"), meta)
    rows = [{"run_id": run.run_id, "method": "ggn", "hand": "allegro", "hand_hash": "h", "object": "o",
             "object_hash": "o", "protocol_hash": "p0", "seed": 0, "grasp_index": i, "palm_pose": [0.0] * 7,
             "q": [0.0] * 4, "seconds_per_grasp": 0.01, "success": i < successes,
             "final_displacement_m": 0.0 if i < successes else 0.1, "squeeze_displacement_m": 0.0,
             "penetration_mm": 1.0, "contact_links": 3, "sim_seconds": 0.1, "failure": None,
             **({"sim_backend": backend} if backend else {})} for i in range(n)]
    names = TRIAL_SCHEMA.names if backend else [c for c in TRIAL_SCHEMA.names if c != "sim_backend"]
    run.write_chunk("allegro", "o", pd.DataFrame(rows, columns=names).reindex(columns=TRIAL_SCHEMA.names))
    return run.path


def test_runs_made_before_backends_were_recorded_read_as_sapien(tmp_path):
    old = fake_run(tmp_path, None)
    d = json.loads((old / "meta.json").read_text())
    d.pop("sim_backend")
    (old / "meta.json").write_text(json.dumps(d))
    meta = load_meta(old)
    assert meta.sim_backend == "sapien" and "sim_backend" not in meta.identity() and meta.run_id == old.name
    assert set(read_chunks(old)["sim_backend"]) == {"sapien"}
    assert RunMeta(**{**d, "sim_backend": "maniskill"}).run_id != meta.run_id


def test_report_and_check_refuse_mixed_backends_unless_asked(tmp_path, capsys):
    sapien, maniskill = fake_run(tmp_path / "a", "sapien"), fake_run(tmp_path / "b", "maniskill")
    report = dict(format=DEFAULT_FORMAT, out=None, plots=None, max_3d=0, renders=0, max_rendered=0)
    with pytest.raises(GGNError, match="--mix-backends"):
        report_command([sapien, maniskill], **report, mix_backends=False)
    report_command([sapien, maniskill], **report, mix_backends=True)
    assert "maniskill backend" in capsys.readouterr().out
    with pytest.raises(GGNError, match="--mix-backends"):
        check_against_reference([maniskill], [sapien])
    mixed = check_against_reference([maniskill], [sapien], mix_backends=True)
    assert mixed.passed and any("simulator backends" in n for n in mixed.notes)
    assert check_against_reference([maniskill], [fake_run(tmp_path / "c", "maniskill")]).passed
