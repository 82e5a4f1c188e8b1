"""TRO-Grasp training and the ``tro_grasp`` method: batches from project grasps, a tiny run that
lowers the held-out loss, determinism and exact resume, checkpoints, the generator (trained
hands, LEAP, a finger-removal hand, palm-conditioned mode, the link-node limit), and upstream
``model_state`` checkpoints loaded with every key checked.

Synthetic data (point-cloud spheres and boxes, palms facing them, random in-limit joints) and a
tiny network, so the file runs in well under a minute on one thread.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from baselines.tro_grasp.checkpoint import load_model, read_checkpoint
from baselines.tro_grasp.cli import TROTrainConfig
from baselines.tro_grasp.config import full
from baselines.tro_grasp.data import TROSampler, hand_graph
from baselines.tro_grasp.generator import TROGraspGenerator
from baselines.tro_grasp.network import TROGraspNet
from baselines.tro_grasp.se3 import vec_to_matrix
from baselines.tro_grasp.train import TROTrainer, read_log
from ggn_bench.data.training_set import TrainingSet
from ggn_bench.errors import GGNError
from ggn_bench.generators.grasp import problems
from ggn_bench.generators.registry import available_methods
from ggn_bench.hands import load_hand
from tests.baselines.test_tro_network import TINY
from tests.synthetic import facing_grasps, point_object

HANDS = ("barrett", "allegro")


@pytest.fixture(scope="module")
def hands():
    return {h: load_hand(h) for h in HANDS}


@pytest.fixture(scope="module")
def objects():
    return {"sphere": point_object("sphere", "sphere", n=256), "box": point_object("box", "box", 0.03, n=256, seed=1),
            "ball": point_object("ball", "sphere", 0.05, n=256, seed=2)}


@pytest.fixture(scope="module")
def data(hands, objects) -> TrainingSet:
    frames = [facing_grasps(hands[h], objects[o], 6, seed=i * 3 + j)
              for i, h in enumerate(HANDS) for j, o in enumerate(objects)]
    return TrainingSet.from_frame(pd.concat(frames, ignore_index=True), load=lambda n: objects[n])


def run_config(out: Path, **kw) -> TROTrainConfig:
    base = dict(data=("synthetic",), hands=HANDS, out=str(out), steps=6, vqvae_steps=3, val_objects=1,
                val_batches=2, seed=0, checkpoint_every=3, log_every=1)
    return TROTrainConfig(**(base | kw))


def trainer(out: Path, data, hands, **kw) -> TROTrainer:
    return TROTrainer(run_config(out, **kw), data=data, hands=hands, model_config=TINY)


def test_batches_hold_each_links_pose_in_the_object_frame(data, hands, objects):
    sampler = TROSampler(data.pairs, objects, hands, TINY)
    b = sampler.sample(6, torch.Generator().manual_seed(0))
    assert b.object_pc.shape == (6, TINY.n_object_points, 3) and b.target.shape == (6, TINY.max_link_node, 6)
    counts = {g.n_links for g in sampler.graphs.values()}
    assert set(b.mask.sum(1).tolist()) <= counts and not (b.link_feats * ~b.mask[..., None]).any()
    # one grasp only: every target is that grasp's link frames (FK at the root the palm implies)
    pair = data.pairs["barrett"][0]
    one = TROSampler({"barrett": [dataclasses.replace(pair, palm_T=pair.palm_T[:1], q=pair.q[:1])]}, objects,
                     hands, TINY)
    b = one.sample(3, torch.Generator().manual_seed(1))
    g = one.graphs["barrett"]
    T = g.link_poses(pair.q[:1], hands["barrett"].root_pose_from_palm(pair.palm_T[:1]))[0]
    got = vec_to_matrix(b.target[:, :g.n_links].double())
    assert torch.allclose(got, T.expand_as(got), atol=1e-5)
    assert torch.equal(b.link_feats[0, :g.n_links], g.features)
    # object clouds: distinct pool points plus N(0, 0.002^2) noise
    pool = torch.as_tensor(objects[pair.object].points)
    gap = torch.cdist(b.object_pc[0], pool).amin(1)
    assert 0.0005 < gap.mean() < 0.006


def test_a_tiny_run_lowers_the_held_out_loss_and_writes_checkpoints(tmp_path, data, hands):
    tr = trainer(tmp_path / "run", data, hands, steps=60, checkpoint_every=30, log_every=10)
    tr.step = tr.cfg.vqvae_steps  # the held-out loss is a stage-2 quantity
    before = tr.validation_loss()["val_total"]
    tr.step = 0
    res = tr.run()
    after = tr.validation_loss()["val_total"]
    assert res.step == 63 and not res.stopped_early
    assert after < 0.8 * before, (before, after)
    log = read_log(tmp_path / "run" / "log.jsonl")
    assert any("vq_chamfer" in r for r in log) and any("val_total" in r for r in log)
    for f in ("last.pt", "model.pt", "best.pt", "log_summary.json"):
        assert (tmp_path / "run" / f).is_file()
    doc = read_checkpoint(tmp_path / "run" / "model.pt")
    assert "training_state" not in doc and doc["budget"] == "tiny" and doc["step"] == 63
    assert any("VQ-VAE pretrained here" in d for d in doc["tro_config"]["deviations"])


def test_training_is_deterministic_and_resumes_exactly(tmp_path, data, hands):
    a = trainer(tmp_path / "a", data, hands)
    a.run()
    b = trainer(tmp_path / "b", data, hands)
    b.run(until=4)  # stops inside stage 2, after a checkpoint at step 3 and 4's end-of-run save
    b2 = trainer(tmp_path / "b", data, hands)
    assert b2.resume() and b2.step == 4
    b2.run(resume=True)
    for (k, va), vb in zip(a.model.state_dict().items(), b2.model.state_dict().values()):
        assert torch.equal(va, vb), k
    c = trainer(tmp_path / "c", data, hands, seed=1)
    c.run(until=5)
    differs = any(not torch.equal(x, y) for x, y in zip(a.model.parameters(), c.model.parameters()))
    assert differs


def test_idle_codes_restart_use_more_of_the_codebook_and_resume_exactly(tmp_path, data, hands):
    """Upstream's plain quantiser leaves most of the codebook unused (uniform(-1/n, 1/n) codes sit
    at the origin, where few encoder outputs fall); with --vq-restart-after, idle codes move onto
    encoder tokens, so the batches pick more distinct codes. A stop inside the VQ-VAE stage
    resumes to the same weights (the idle counters and the draws travel in last.pt)."""
    def late_perplexity(run: str) -> float:  # the batch perplexity of the last 5 VQ-VAE steps
        return float(np.mean([r["vq_perplexity"] for r in read_log(tmp_path / run / "log.jsonl")][-5:]))

    plain = trainer(tmp_path / "plain", data, hands, steps=0, vqvae_steps=12)
    plain.run()
    restart = trainer(tmp_path / "restart", data, hands, steps=0, vqvae_steps=12, vq_restart_after=2)
    restart.run()
    assert sum(r.get("vq_restarted", 0) for r in read_log(tmp_path / "restart" / "log.jsonl")) > 0
    assert not any("vq_restarted" in r for r in read_log(tmp_path / "plain" / "log.jsonl"))
    assert late_perplexity("restart") > 1.5 * late_perplexity("plain")  # measured: about 20 against 7
    assert any("random encoder output" in d for d in restart.mcfg.deviations)
    # the stage's last record says how much of the codebook the frozen encoder gives the objects
    last = [r for r in read_log(tmp_path / "plain" / "log.jsonl") if "vq_total" in r][-1]
    assert last["step"] == 12 and 1 <= last["vq_codes_used"] <= TINY.vq_codebook
    assert 1 <= last["vq_objects_perplexity"] <= last["vq_codes_used"] + 1e-6

    part = trainer(tmp_path / "part", data, hands, steps=0, vqvae_steps=12, vq_restart_after=2)
    part.run(until=7)
    rest = trainer(tmp_path / "part", data, hands, steps=0, vqvae_steps=12, vq_restart_after=2)
    assert rest.resume() and rest.step == 7
    rest.run(resume=True)
    for (k, va), vb in zip(restart.model.state_dict().items(), rest.model.state_dict().values()):
        assert torch.equal(va, vb), k


def test_resume_refuses_other_settings(tmp_path, data, hands):
    trainer(tmp_path / "r", data, hands).run(until=3)
    other = trainer(tmp_path / "r", data, hands, vqvae_steps=5)
    with pytest.raises(GGNError, match="vqvae_steps"):
        other.resume()


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory, data, hands) -> str:
    out = tmp_path_factory.mktemp("tro") / "ckpt"
    trainer(out, data, hands, steps=4, vqvae_steps=2).run()
    return str(out / "model.pt")


def test_generator_is_registered_and_says_how_to_train_when_the_shipped_checkpoint_is_missing(monkeypatch, tmp_path):
    assert "tro_grasp" in available_methods()
    monkeypatch.setattr("baselines.tro_grasp.generator.DEFAULT_CHECKPOINT", tmp_path / "missing.pt")
    with pytest.raises(GGNError, match="ggn-bench train tro_grasp"):
        TROGraspGenerator()
    with pytest.raises(GGNError, match="mode"):
        TROGraspGenerator(checkpoint="x.pt", mode="sideways")


@pytest.mark.parametrize("hand_name,mode", [("allegro", "unconditioned"), ("leap", "unconditioned"),
                                            ("allegro_wo_f2", "palm_conditioned")])
def test_generator_gives_valid_reproducible_grasps(tiny_checkpoint, objects, hand_name, mode):
    hand = load_hand(hand_name)
    gen = TROGraspGenerator(checkpoint=tiny_checkpoint, mode=mode, batch=3, ik_iters=8)
    gen.prepare(hand, objects["sphere"])
    a = gen.generate(hand, objects["sphere"], 4, seed=5)
    b = gen.generate(hand, objects["sphere"], 4, seed=5)
    assert all(p is None for p in problems(a, hand, 4))
    assert np.array_equal(a.q, b.q) and np.array_equal(a.palm_pose, b.palm_pose)
    assert not np.array_equal(a.q, gen.generate(hand, objects["sphere"], 4, seed=6).q)
    assert a.info["mode"] == mode and a.info["link_nodes"] == hand_graph(hand, TINY).n_links


def test_a_hand_with_more_links_than_link_nodes_is_refused_by_name(tmp_path, data, hands):
    small = dataclasses.replace(TINY, name="small", max_link_node=12)
    with pytest.raises(GGNError, match=r"allegro has \d+ links .* 12 link nodes"):
        hand_graph(hands["allegro"], small)


def test_upstream_model_state_loads_with_keys_checked(tmp_path):
    net = TROGraspNet(full())
    gen = torch.Generator().manual_seed(0)
    state = {k: torch.randn(v.shape, generator=gen).to(v.dtype) if v.is_floating_point() else v
             for k, v in net.state_dict().items()}
    doc = {"epoch": 300, "model_state": state, "optimizer_state": {}, "scheduler_state": {}}
    path = tmp_path / "multi_hand.pth"
    torch.save(doc, path)
    model, info = load_model(path)
    assert info.kind == "upstream" and model.cfg == full()
    w = "denoiser.graph_layers.2.rr_value_fc.0.weight"
    assert torch.equal(model.state_dict()[w], state[w])

    bad = dict(state)
    bad.pop("denoiser.v_robot_wide_fc.weight")
    bad["denoiser.extra.weight"] = torch.zeros(1)
    torch.save({"model_state": bad}, path)
    with pytest.raises(GGNError, match=r"missing tensors: denoiser\.v_robot_wide_fc\.weight.*unexpected tensors: "
                                       r"denoiser\.extra\.weight"):
        load_model(path)
    bad = dict(state)
    bad["link_token_encoder.0.weight"] = torch.zeros(64, 64)
    torch.save({"model_state": bad}, path)
    with pytest.raises(GGNError, match=r"shape mismatches.*link_token_encoder\.0\.weight \(64, 64\) vs \(128, 128\)"):
        load_model(path)
    torch.save({"something": 1}, path)
    with pytest.raises(GGNError, match="model_state"):
        load_model(path)


def test_max_minutes_stops_and_saves_a_resumable_checkpoint(tmp_path, data, hands):
    tr = trainer(tmp_path / "t", data, hands, max_minutes=0.0)
    res = tr.run()
    assert res.stopped_early and res.step == 1
    assert read_checkpoint(tmp_path / "t" / "last.pt")["step"] == 1


def test_the_command_is_mounted_and_the_config_parses() -> None:
    from ggn_bench.cli import build_app

    group = next(g for g in build_app("train").registered_groups if g.name == "train").typer_instance
    assert "tro_grasp" in {c.name for c in group.registered_commands}
    out = subprocess.run([sys.executable, "-m", "ggn_bench.cli", "train", "tro_grasp", "--help"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for option in ("--budget", "--resume", "--val-objects", "--max-minutes", "--vqvae-steps"):
        assert option in out.stdout
    cfg = TROTrainConfig.from_cli(data=["a"], hands="barrett, shadow", out=Path("x"), steps=5, budget="full",
                                  batch=None, max_minutes=None)
    assert cfg.hands == ("barrett", "shadow") and cfg.model_config().name == "full"
    assert cfg.model_config().width == 384 and cfg.model_config().batch_size == 16
    with pytest.raises(GGNError, match="--budget"):
        TROTrainConfig(budget="gpu")
    with pytest.raises(GGNError, match="--device"):
        TROTrainConfig(device="tpu")
    for option in ("--device",):
        assert option in out.stdout
