"""The ``graspgraphnet`` generator: valid grasps near the object, options, checkpoint errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ggn_bench.errors import GGNError
from ggn_bench.fileio import file_sha256
from ggn_bench.generators.grasp import problems
from ggn_bench.generators.registry import create_generator
from ggn_bench.graspgraphnet import checkpoint as ckpt
from ggn_bench.graspgraphnet.generator import GraspGraphNetGenerator
from ggn_bench.hands import load_hand


@pytest.mark.parametrize("name", ["allegro", "allegro_wo_f2", "barrett"])
def test_grasps_are_valid_and_near_the_object(tiny_checkpoint, objects, name):
    hand, obj = load_hand(name), objects["sphere"]
    gen = create_generator("graspgraphnet", checkpoint=str(tiny_checkpoint))
    gen.prepare(hand, obj)
    batch = gen.generate(hand, obj, 16, seed=0)
    assert batch.palm_pose.shape == (16, 7) and batch.q.shape == (16, hand.dof)
    assert np.isfinite(batch.palm_pose).all() and np.isfinite(batch.q).all()
    assert ((batch.q >= hand.lower - 1e-9) & (batch.q <= hand.upper + 1e-9)).all()
    assert problems(batch, hand, 16) == [None] * 16
    dist = np.linalg.norm(batch.palm_pose[:, None, :3] - obj.points[None], axis=-1).min(axis=1)
    assert (dist < 0.15).all(), dist.max()
    assert gen.version.endswith(file_sha256(tiny_checkpoint)[:12])
    again = gen.generate(hand, obj, 16, seed=0)
    assert np.array_equal(again.palm_pose, batch.palm_pose)


@pytest.mark.parametrize("opts", [dict(steps=1), dict(steps=10), dict(static_world_edges=True)])
def test_inference_options(tiny_checkpoint, objects, hands, opts):
    gen = GraspGraphNetGenerator(checkpoint=str(tiny_checkpoint), **opts)
    b = gen.generate(hands["allegro"], objects["box"], 5, seed=1)
    assert np.isfinite(b.q).all()


def test_missing_default_checkpoint_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(ckpt, "DEFAULT_CHECKPOINT", tmp_path / "none.pt")
    with pytest.raises(GGNError, match="no shipped GraspGraphNet checkpoint.*--opt checkpoint=PATH"):
        GraspGraphNetGenerator()
    with pytest.raises(GGNError, match="not found"):
        GraspGraphNetGenerator(checkpoint=str(tmp_path / "missing.pt"))


def test_checkpoint_for_another_hand_set(tiny_checkpoint, objects):
    gen = GraspGraphNetGenerator(checkpoint=str(tiny_checkpoint))
    shadow = load_hand("shadow_wo_f1")
    with pytest.raises(GGNError, match=r"trained for hands allegro, barrett; 'shadow_wo_f1' is neither"):
        gen.generate(shadow, objects["box"], 2, seed=0)
    ok = GraspGraphNetGenerator(checkpoint=str(tiny_checkpoint), allow_unseen_hands=True)
    assert ok.generate(shadow, objects["box"], 2, seed=0).q.shape == (2, shadow.dof)


def _tampered(src, dst, fn):
    doc = torch.load(src, weights_only=True)
    fn(doc)
    torch.save(doc, dst)
    return dst


def test_incompatible_checkpoints_name_the_file_and_the_difference(tiny_checkpoint, tmp_path):
    def smaller(doc):
        doc["model_config"]["hidden"] = 64
    bad = _tampered(tiny_checkpoint, tmp_path / "hidden64.pt", smaller)
    with pytest.raises(GGNError, match=r"hidden64\.pt: weights do not fit.*shape mismatches"):
        GraspGraphNetGenerator(checkpoint=str(bad))

    def unknown(doc):
        doc["model_config"]["wings"] = 2
    bad = _tampered(tiny_checkpoint, tmp_path / "wings.pt", unknown)
    with pytest.raises(GGNError, match=r"wings\.pt: incompatible model config: unknown model options: wings"):
        GraspGraphNetGenerator(checkpoint=str(bad))

    def old(doc):
        doc["format_version"] = 0
    bad = _tampered(tiny_checkpoint, tmp_path / "old.pt", old)
    with pytest.raises(GGNError, match="format version 0"):
        GraspGraphNetGenerator(checkpoint=str(bad))

    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(GGNError, match=r"junk\.pt: not a readable GraspGraphNet checkpoint"):
        GraspGraphNetGenerator(checkpoint=str(junk))


def test_architecture_options_must_match_the_checkpoint(tiny_checkpoint):
    with pytest.raises(GGNError, match="trained with cross_attention=True"):
        GraspGraphNetGenerator(checkpoint=str(tiny_checkpoint), no_cross_attention=True)
    GraspGraphNetGenerator(checkpoint=str(tiny_checkpoint), no_cross_attention=False, direct_regression=False)
    with pytest.raises(GGNError, match=r"unknown option 'colour' \(it takes: allow_unseen_hands, checkpoint, "):
        create_generator("graspgraphnet", checkpoint=str(tiny_checkpoint), colour="red")


@pytest.mark.skipif(not ckpt.DEFAULT_CHECKPOINT.is_file(), reason="no checkpoint shipped yet")
def test_shipped_checkpoint_runs_on_an_ablated_hand(objects):
    gen = GraspGraphNetGenerator()
    assert {"barrett", "allegro", "shadow"} <= set(gen.info.hands)
    hand = load_hand("allegro_wo_f2")
    b = gen.generate(hand, objects["sphere"], 4, seed=0)
    assert problems(b, hand, 4) == [None] * 4
    assert ckpt.DEFAULT_CHECKPOINT.stat().st_size <= 20 * 2**20


def test_generate_uses_its_own_thread_count_and_restores_the_callers(tiny_checkpoint, objects, hands):
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        gen = GraspGraphNetGenerator(checkpoint=str(tiny_checkpoint))  # threads=1 by default
        gen.generate(hands["barrett"], objects["box"], 2, seed=0)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_refine_option_takes_grasps_out_of_the_object(tiny_checkpoint, objects):
    import trimesh

    from ggn_bench.contact.penetration import part_planes, penetration_depth

    hand = load_hand("allegro")
    obj = objects["sphere"]
    solid = type(obj)(**{**vars(obj), "convex_parts": [trimesh.creation.icosphere(subdivisions=3, radius=0.04)]})
    planes = part_planes(solid.convex_parts)

    def worst_depth(batch) -> np.ndarray:
        pts = hand.surface_points(torch.as_tensor(batch.q), torch.as_tensor(batch.root_poses(hand))).numpy()
        return penetration_depth(pts, planes).reshape(len(batch.q), -1).max(axis=1)

    plain = GraspGraphNetGenerator(checkpoint=str(tiny_checkpoint)).generate(hand, solid, 16, seed=0)
    gen = GraspGraphNetGenerator(checkpoint=str(tiny_checkpoint), refine=True)
    gen.prepare(hand, solid)
    refined = gen.generate(hand, solid, 16, seed=0)
    assert problems(refined, hand, 16) == [None] * 16 and refined.info["refine"] is True
    before, after = worst_depth(plain), worst_depth(refined)
    assert before.max() > 0.005, "the tiny model's grasps should start inside the sphere"
    assert np.median(after) < 0.003 and (after <= before + 1e-3).all()
    assert gen.refine is True


def test_option_defaults_are_read_off_the_generator():
    """A run records these as its resolved options; the report places a default-options run on
    a sweep at the value recorded (K = 3)."""
    from ggn_bench.generators.registry import option_defaults

    defaults = option_defaults("graspgraphnet")
    assert defaults["steps"] == GraspGraphNetGenerator().steps == 3
    assert defaults["refine"] is False and defaults["checkpoint"] is None
    assert "standoff" in defaults and "no_such_option" not in defaults
    assert option_defaults("no_such_method") == {}


def test_a_refused_hand_stops_a_run_before_any_pair_is_written(tiny_checkpoint, tmp_path):
    """The checkpoint knows barrett and allegro: a grid over barrett and shadow stops at its start
    naming shadow, with nothing simulated, instead of after barrett's pairs."""
    import trimesh

    from ggn_bench.bench.run import RunConfig, run_benchmark
    mesh = tmp_path / "box.stl"
    trimesh.creation.box((0.05, 0.05, 0.05)).export(mesh)
    cfg = RunConfig(method="graspgraphnet", hands=("barrett", "shadow"), objects=(str(mesh),), grasps=2,
                    out=tmp_path / "results", options={"checkpoint": str(tiny_checkpoint)})
    with pytest.raises(GGNError, match=r"'shadow' is neither one of them"):
        run_benchmark(cfg)
    assert not list((tmp_path / "results").rglob("*.parquet"))
