"""Training: the loss goes down, runs are deterministic and resume exactly; data readers."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
import torch

from ggn_bench.data.format import GRASP_SCHEMA, GraspDataset
from ggn_bench.data.training_set import data_hash, read_grasps
from ggn_bench.errors import GGNError
from ggn_bench.graspgraphnet.config import ModelConfig, TrainConfig
from ggn_bench.graspgraphnet.train import Trainer

from .conftest import tiny_config


def _eval_loss(trainer: Trainer, steps=(0, 1)) -> float:
    trainer.model.eval()
    with torch.no_grad():
        return float(np.mean([float(trainer.batch_loss(s)[0]["loss"]) for s in steps]))


def test_tiny_training_lowers_the_loss(tmp_path, tiny_set, hands):
    cfg = tiny_config(tmp_path, steps=30, hands=("barrett",))
    tr = Trainer(cfg, tiny_set, hands)
    before = _eval_loss(tr)
    res = tr.run()
    after = _eval_loss(tr)
    assert res.step == 30
    assert after < 0.7 * before, (before, after)
    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert log[-1]["step"] == 30 and {"loss", "loss_palm", "loss_q", "lr", "samples_per_s"} <= set(log[-1])
    assert (tmp_path / "loss.png").stat().st_size > 0
    assert (tmp_path / "model.pt").is_file() and (tmp_path / "last.pt").is_file()


def test_tiny_training_on_rollout_states_lowers_the_loss_and_is_deterministic(tmp_path, tiny_set, hands):
    cfg = dataclasses.replace(tiny_config(tmp_path / "a", steps=30, hands=("barrett",)), rollout_fraction=0.5)
    tr = Trainer(cfg, tiny_set, hands)
    before = _eval_loss(tr)  # the straight-line objective (eval mode draws no rollouts)
    tr.run()
    assert _eval_loss(tr) < 0.7 * before
    again = Trainer(dataclasses.replace(cfg, out=str(tmp_path / "b")), tiny_set, hands)
    again.run(until=3)
    first = Trainer(dataclasses.replace(cfg, out=str(tmp_path / "c")), tiny_set, hands)
    first.run(until=3)
    plain = Trainer(dataclasses.replace(cfg, out=str(tmp_path / "d"), rollout_fraction=0.0), tiny_set, hands)
    plain.run(until=3)
    weights = [dict(m.model.state_dict()) for m in (again, first, plain)]
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert any(not torch.equal(weights[0][k], weights[2][k]) for k in weights[0])


def test_training_is_deterministic_and_resumes_exactly(tmp_path, tiny_set, hands):
    full = Trainer(tiny_config(tmp_path / "a", steps=4), tiny_set, hands)
    full.run()
    again = Trainer(tiny_config(tmp_path / "b", steps=4), tiny_set, hands)
    again.run()
    half = Trainer(tiny_config(tmp_path / "c", steps=4), tiny_set, hands)
    assert half.run(until=2).step == 2
    resumed = Trainer(tiny_config(tmp_path / "c", steps=4), tiny_set, hands)
    assert resumed.resume() and resumed.step == 2
    resumed.run(resume=False)
    for (k, a), b, c in zip(full.model.state_dict().items(), again.model.state_dict().values(),
                            resumed.model.state_dict().values()):
        assert torch.equal(a, b), k
        assert torch.equal(a, c), k
    with pytest.raises(GGNError, match=r"other settings \(lr=0\.001\)"):
        Trainer(dataclasses.replace(tiny_config(tmp_path / "c", steps=4), lr=5e-4), tiny_set, hands).resume()
    # the precision is the hardware's choice, as the device is: a stretch may switch bf16 off
    assert Trainer(dataclasses.replace(tiny_config(tmp_path / "c", steps=4), bf16=True), tiny_set, hands).resume()


def test_hand_cycle_sets_the_hand_of_each_step(tmp_path, tiny_set, hands, monkeypatch):
    tr = Trainer(dataclasses.replace(tiny_config(tmp_path), hand_cycle=("allegro", "barrett", "barrett")),
                 tiny_set, hands)
    seen = []
    monkeypatch.setattr(tr, "_loss", lambda hand, *a: seen.append(hand))
    for step in range(6):
        tr.batch_loss(step)
    assert seen == ["allegro", "barrett", "barrett"] * 2
    plain = Trainer(tiny_config(tmp_path / "plain"), tiny_set, hands)
    assert plain.hand_cycle == ("barrett", "allegro")  # the default: each hand in turn
    with pytest.raises(GGNError, match=r"--hand-cycle barrett,shadow: shadow not among .*; allegro would never"):
        Trainer(dataclasses.replace(tiny_config(tmp_path / "bad"), hand_cycle=("barrett", "shadow")), tiny_set, hands)


def test_a_setting_added_later_resumes_at_its_default(tmp_path):
    cfg = tiny_config(tmp_path, steps=4)
    older = {k: v for k, v in cfg.to_dict().items() if k != "hand_cycle"}  # a state written before the field
    assert cfg.changed_settings(older) == []
    assert dataclasses.replace(cfg, hand_cycle=("allegro", "barrett")).changed_settings(older) == ["hand_cycle"]


def test_resume_refuses_other_data(tmp_path, tiny_set, hands):
    Trainer(tiny_config(tmp_path, steps=1), tiny_set, hands).run()
    tr = Trainer(tiny_config(tmp_path, steps=2), tiny_set, hands)
    tr.data.hash, old = "0" * 16, tr.data.hash
    try:
        with pytest.raises(GGNError, match="trained on data"):
            tr.resume()
    finally:
        tr.data.hash = old


def test_init_from_starts_with_that_checkpoints_weights(tmp_path, tiny_set, hands, tiny_checkpoint):
    from ggn_bench.graspgraphnet.checkpoint import read_checkpoint

    warm = Trainer(dataclasses.replace(tiny_config(tmp_path / "w", steps=2), init_from=str(tiny_checkpoint)),
                   tiny_set, hands)
    assert warm.step == 0 and warm.opt.state_dict()["state"] == {}  # fresh optimiser
    for k, v in read_checkpoint(tiny_checkpoint)["model"].items():
        assert torch.equal(warm.model.state_dict()[k], v), k
    cold = Trainer(tiny_config(tmp_path / "c", steps=2), tiny_set, hands)
    assert not all(torch.equal(a, b) for a, b in zip(cold.model.state_dict().values(),
                                                     warm.model.state_dict().values()))
    with pytest.raises(GGNError, match=r"init-from needs a checkpoint of the same model config"):
        Trainer(dataclasses.replace(tiny_config(tmp_path / "x", steps=2, cross_attention=False),
                                    init_from=str(tiny_checkpoint)), tiny_set, hands)


def test_held_out_objects_give_a_validation_loss_and_best_model(tmp_path, tiny_set, hands):
    from ggn_bench.graspgraphnet.train import split_objects

    train, val = split_objects(tiny_set, 1, seed=0)
    for hand in hands:
        assert len(train[hand]) == 1 and len(val[hand]) == 1
        assert train[hand][0].object != val[hand][0].object
    cfg = dataclasses.replace(tiny_config(tmp_path, steps=20, hands=("barrett",)), val_objects=1, checkpoint_every=5)
    tr = Trainer(cfg, tiny_set, hands)
    assert tr.validation_loss() == tr.validation_loss(), "validation draws are fixed"
    tr.run()
    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    val_steps = [r["step"] for r in log if "val_loss" in r]
    assert val_steps == [5, 10, 15, 20]
    summary = json.loads((tmp_path / "log_summary.json").read_text())
    assert summary["best_val_step"] in val_steps and summary["records"] == 10
    assert (tmp_path / "best.pt").is_file()
    with pytest.raises(GGNError, match="the data has 2 objects"):
        split_objects(tiny_set, 2, seed=0)


def test_shipping_takes_the_held_out_best_model(tmp_path, tiny_set, hands):
    from ggn_bench.graspgraphnet.train import ship_checkpoint

    plain = Trainer(tiny_config(tmp_path / "plain", steps=2), tiny_set, hands)
    plain.run()
    shipped = ship_checkpoint(tmp_path / "plain", tmp_path / "ship-plain")
    assert shipped.read_bytes() == (tmp_path / "plain" / "model.pt").read_bytes()
    cfg = dataclasses.replace(tiny_config(tmp_path / "val", steps=6, hands=("barrett",)), val_objects=1,
                              checkpoint_every=2)
    Trainer(cfg, tiny_set, hands).run()
    shipped = ship_checkpoint(tmp_path / "val", tmp_path / "ship-val")
    assert shipped.read_bytes() == (tmp_path / "val" / "best.pt").read_bytes()
    assert json.loads((tmp_path / "ship-val" / "log_summary.json").read_text())["best_val_step"] in (2, 4, 6)
    with pytest.raises(GGNError, match="no best.pt or model.pt"):
        ship_checkpoint(tmp_path / "nothing", tmp_path / "ship-none")


def test_loss_at_a_fixed_flow_time(tmp_path, tiny_set, hands):
    """Direct regression trains at t = 0, so its loss at t = 0 is its loss; a flow's varies with t."""
    cfg = dataclasses.replace(tiny_config(tmp_path / "d", steps=1, hands=("barrett",)), val_objects=1)
    direct = Trainer(dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, direct_regression=True)),
                     tiny_set, hands)
    assert direct.validation_loss(fixed_t=0.0) == direct.validation_loss()
    flow = Trainer(dataclasses.replace(cfg, out=str(tmp_path / "f")), tiny_set, hands)
    at = [flow.validation_loss(fixed_t=t)["val_loss"] for t in (0.0, 0.5, 0.9)]
    assert len(set(at)) == 3 and all(np.isfinite(at))


def test_endpoint_error_on_held_out_objects(tmp_path, tiny_set, hands):
    cfg = dataclasses.replace(tiny_config(tmp_path / "e", steps=1, hands=("barrett",)), val_objects=1)
    flow = Trainer(cfg, tiny_set, hands)
    k1, k3 = flow.validation_endpoint_error(1), flow.validation_endpoint_error(3)
    assert set(k3) == {"val_endpoint_palm", "val_endpoint_q"} and all(np.isfinite(list(k3.values())))
    assert k3 == flow.validation_endpoint_error(3) and k1 != k3  # same draws; the path depends on K
    direct = Trainer(dataclasses.replace(cfg, out=str(tmp_path / "g"),
                                         model=dataclasses.replace(cfg.model, direct_regression=True)), tiny_set, hands)
    assert direct.validation_endpoint_error(1) == direct.validation_endpoint_error(10)  # one pass whatever K


def test_no_held_out_objects_changes_nothing(tmp_path, tiny_set, hands):
    a = Trainer(tiny_config(tmp_path / "a", steps=3), tiny_set, hands)
    a.run()
    assert a.val_pairs == {} and not (tmp_path / "a" / "best.pt").exists()
    assert not any("val_loss" in line for line in (tmp_path / "a" / "log.jsonl").read_text().splitlines())


def _rows(hand, obj, n, **extra):
    return pd.DataFrame({"hand": hand, "object": obj, "palm_pose": [[0.0, 0, 0.1, 1, 0, 0, 0]] * n,
                         "q": [[0.1] * 4] * n, **extra})


def test_reads_results_runs_and_grasp_datasets(tmp_path):
    run = tmp_path / "results" / "run-a" / "chunks" / "barrett"
    run.mkdir(parents=True)
    _rows("barrett", "o1", 4, success=[True, True, False, True], penetration_mm=[1.0, 9.0, 0.0, np.nan],
          failure=[None] * 4).to_parquet(run / "o1.parquet")
    ds = GraspDataset(tmp_path / "ds")
    rows = _rows("barrett", "o2", 3, hand_hash="h", object_hash="o", source="synth", energy=0.0, energy_terms="{}",
                 sim_success=[True, False, True], final_displacement_m=0.0, penetration_mm=[0.0, 0.0, 6.0],
                 contact_links=3)
    ds.write("barrett", "o2", rows[GRASP_SCHEMA.names])
    df = read_grasps([tmp_path / "results", tmp_path / "ds"], hands=["barrett"])
    assert sorted(df.groupby("object").size().items()) == [("o1", 2), ("o2", 1)]
    assert data_hash(df) == data_hash(df.iloc[::-1])
    with pytest.raises(GGNError, match="no training grasps"):
        read_grasps([tmp_path / "nothing"])


@pytest.mark.parametrize("cone_deg, min_angle_deg", [(30.0, None), (180.0, 150.0)])
def test_start_cone_bounds_the_approach(cone_deg, min_angle_deg):
    """cone 30: every start within 30 degrees of its target's approach; cone 180: the starts
    cover the sphere (as the generator's uniform starts do), including the far side."""
    from ggn_bench.graspgraphnet.flow import start_palms

    gen = torch.Generator().manual_seed(0)
    pts = torch.randn(256, 3, dtype=torch.float64) * 0.03
    axis = torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64).expand(2000, 3)
    T = start_palms(pts, 2000, gen, (0.02, 0.06), axis, cone_deg)
    d = torch.nn.functional.normalize(T[:, :3, 3], dim=1)
    angle = torch.rad2deg(torch.arccos((d * axis).sum(1).clamp(-1, 1)))
    assert torch.allclose(T[:, :3, 2], -d, atol=1e-9), "palm normal faces the object"
    assert float(angle.max()) <= cone_deg + 1e-6
    if min_angle_deg is not None:
        assert float(angle.max()) >= min_angle_deg
        assert abs(float(d[:, 2].mean())) < 0.05, "uniform: no bias towards the target's side"


def test_start_joints_spread_around_the_open_hand_within_the_limits(hands):
    from ggn_bench.graspgraphnet.flow import start_joints
    from ggn_bench.graspgraphnet.handgraph import HandGraph

    hg = HandGraph.from_hand(hands["allegro"], 10.0)
    open_q = hg.open_q.to(torch.float64)
    fixed = start_joints(hg, 50, torch.Generator().manual_seed(0))
    assert torch.equal(fixed, open_q.expand(50, -1)), "spread 0 is the paper's open hand"
    q = start_joints(hg, 4000, torch.Generator().manual_seed(0), spread=0.3)
    dn = hg.normalize_q(q) - hg.normalize_q(open_q)
    assert float(dn.abs().max()) <= 0.3 + 1e-9
    assert float(dn.abs().max()) > 0.29, "the whole spread is used"
    assert bool((q >= hg.lower.double() - 1e-9).all() and (q <= hg.upper.double() + 1e-9).all())


def test_joint_cost_pairs_on_the_joints_too():
    """Two targets with one palm and different joints: the palm alone cannot tell them apart, a
    joint cost picks the one whose joints the start is closest to."""
    from ggn_bench.graspgraphnet.flow import nearest_targets

    T0, T1 = torch.eye(4, dtype=torch.float64).expand(3, 4, 4), torch.eye(4, dtype=torch.float64).expand(2, 4, 4)
    T1 = T1.clone()
    T1[1, 0, 3] = 1e-4  # target 1 a hair farther in the palm
    qn0 = torch.tensor([[0.9, 0.9], [-0.9, -0.9], [0.8, 0.7]], dtype=torch.float64)
    qn1 = torch.tensor([[-1.0, -1.0], [1.0, 1.0]], dtype=torch.float64)
    assert nearest_targets(T0, T1, 10.0, 0.5).tolist() == [0, 0, 0]
    assert nearest_targets(T0, T1, 10.0, 0.5, qn0, qn1, joint_cost=1.0).tolist() == [1, 0, 1]


def test_t0_fraction_puts_that_share_of_the_batch_at_time_zero(tmp_path, tiny_set, hands):
    from ggn_bench.graspgraphnet.flow import training_states

    tr = Trainer(tiny_config(tmp_path, hands=("barrett",)), tiny_set, hands)
    rng, gen = np.random.default_rng(0), torch.Generator().manual_seed(0)
    hg, fp, ob = tr._batch("barrett", tr.train_pairs["barrett"], rng, gen)
    octx, hctx = tr.model.encode_objects(ob), tr.model.hand_context(hg)
    def times(frac):
        return training_states(tr.model, hg, hctx, octx, fp, torch.Generator().manual_seed(1), t0_fraction=frac)
    t_plain, xt_plain, _ = times(0.0)
    t, xt, target = times(1.0)
    assert bool((t == 0).all()) and torch.equal(xt, fp.x0) and torch.allclose(target, fp.x1 - fp.x0)
    assert bool((t_plain > 0).all()), "0 keeps t ~ U(0, 1)"
    t_half, _, _ = times(0.5)
    assert 0 < int((t_half == 0).sum()) < len(t_half)
    assert torch.equal(t_half[t_half > 0], t_plain[t_half > 0]), "the other samples keep their times"


def test_rollout_repair_targets_the_grasp_nearest_to_the_rollout_state(tmp_path, tiny_set, hands):
    """With every sample a rollout state, repairing sends each towards the annotated grasp nearest
    to where the sampler is (checked against a brute-force search), and without it towards x1."""
    from ggn_bench.graspgraphnet.flow import nearest_states, training_states

    tr = Trainer(tiny_config(tmp_path, hands=("barrett",)), tiny_set, hands)
    rng, gen = np.random.default_rng(0), torch.Generator().manual_seed(0)
    hg, fp, ob = tr._batch("barrett", tr.train_pairs["barrett"], rng, gen)
    octx, hctx = tr.model.encode_objects(ob), tr.model.hand_context(hg)
    plain = training_states(tr.model, hg, hctx, octx, fp, torch.Generator().manual_seed(1), rollout_fraction=1.0)
    repaired = training_states(tr.model, hg, hctx, octx, fp, torch.Generator().manual_seed(1), rollout_fraction=1.0,
                               rollout_repair=True)
    assert torch.equal(plain[0], repaired[0]) and torch.equal(plain[1], repaired[1]), "the same states and times"
    t, xt, target = repaired
    goal = xt + (1 - t[:, None]) * target
    assert torch.allclose(plain[1] + (1 - t[:, None]) * plain[2], fp.x1, atol=1e-5)
    near = nearest_states(hg, xt, fp.sample_obj, fp)
    assert torch.allclose(goal, near, atol=1e-5)
    from ggn_bench.graspgraphnet.model import grasp_from_state

    T, _ = grasp_from_state(hg, xt.double(), fp.pairing.scale, clip=True)
    for i in range(len(xt)):  # brute force: the object's grasp of least translation + rotation cost
        T1, _ = fp.targets[int(fp.sample_obj[i])]
        R0, R1 = T[i, :3, :3].numpy(), T1[:, :3, :3].numpy()
        angle = np.arccos(np.clip((np.einsum("ij,bij->b", R0, R1) - 1) / 2, -1, 1))
        cost = np.linalg.norm((T1[:, :3, 3].numpy() - T[i, :3, 3].numpy()) * fp.pairing.scale, axis=1)
        cost = cost + fp.pairing.rotation_cost * angle
        Tn, _ = grasp_from_state(hg, near[i:i + 1].double(), fp.pairing.scale)
        chosen = np.argmin(np.abs(T1[:, :3, 3].numpy() - Tn[0, :3, 3].numpy()).sum(axis=1))
        assert cost[chosen] <= cost.min() + 1e-9, i
    assert not torch.allclose(near, fp.x1), "the rollout states are not all nearest to their x0's target"


def test_repair_at_endpoint_targets_the_grasp_nearest_to_the_predicted_end_point(tmp_path, tiny_set, hands):
    """The same rollout states and times as repairing at the state, but each goal is the grasp
    nearest to x_k + (1 - t) v(x_k), the end point the model's own velocity predicts."""
    from ggn_bench.graspgraphnet.flow import nearest_states, training_states

    tr = Trainer(tiny_config(tmp_path, hands=("barrett",)), tiny_set, hands)
    rng, gen = np.random.default_rng(0), torch.Generator().manual_seed(0)
    hg, fp, ob = tr._batch("barrett", tr.train_pairs["barrett"], rng, gen)
    octx, hctx = tr.model.encode_objects(ob), tr.model.hand_context(hg)
    at_state = training_states(tr.model, hg, hctx, octx, fp, torch.Generator().manual_seed(1), rollout_fraction=1.0,
                               rollout_repair=True)
    t, xt, target = training_states(tr.model, hg, hctx, octx, fp, torch.Generator().manual_seed(1),
                                    rollout_fraction=1.0, repair_at_endpoint=True)
    assert torch.equal(at_state[0], t) and torch.equal(at_state[1], xt), "the same states and times"
    with torch.no_grad():
        v = tr.model(hg, hctx, octx, fp.sample_obj, xt, t).float()
    expected = nearest_states(hg, xt + (1 - t[:, None]) * v, fp.sample_obj, fp)
    assert torch.allclose(xt + (1 - t[:, None]) * target, expected, atol=1e-5)
    # an untrained model's end points are not where the states are: some goals differ
    assert not torch.allclose(expected, nearest_states(hg, xt, fp.sample_obj, fp))


def test_generator_starts_joints_as_the_run_trained(tmp_path, tiny_set, hands, objects, tiny_checkpoint, monkeypatch):
    """A checkpoint trained with spread start joints starts inference from spread joints; one
    trained without (the tiny checkpoint) from the open hand. The flow is replaced by the
    identity so that the generated joints are the start joints."""
    from ggn_bench.generators.registry import create_generator
    from ggn_bench.graspgraphnet import generator as module

    monkeypatch.setattr(module, "integrate", lambda model, hg, hctx, octx, sample_obj, x0, *a: x0)
    cfg = dataclasses.replace(tiny_config(tmp_path, steps=1, hands=("barrett",)), start_joint_spread=0.5)
    Trainer(cfg, tiny_set, hands).run()
    hand, obj = hands["barrett"], objects["sphere"]
    spread, plain = (create_generator("graspgraphnet", checkpoint=str(c))
                     for c in (tmp_path / "model.pt", tiny_checkpoint))
    assert (spread.start_joint_spread, plain.start_joint_spread) == (0.5, 0.0)
    q_spread, q_plain = (np.asarray(g.generate(hand, obj, 64, seed=1).q) for g in (spread, plain))
    half_range = (hand.upper - hand.lower) / 2
    assert np.allclose(q_plain, hand.open_q, atol=1e-5)
    dev = np.abs(q_spread - hand.open_q) / half_range
    assert dev.max() <= 0.5 + 1e-5 and dev.max() > 0.3
    assert np.array_equal(q_spread, np.asarray(spread.generate(hand, obj, 64, seed=1).q)), "deterministic for a seed"


def _cli_config(monkeypatch, *args: str) -> TrainConfig:
    """The config ``ggn-bench train graspgraphnet ARGS`` trains with (training itself stubbed out)."""
    from typer.testing import CliRunner

    from ggn_bench.cli import build_app
    from ggn_bench.graspgraphnet import cli

    seen = []
    monkeypatch.setattr(cli, "train", lambda cfg, resume, ship=None: seen.append(cfg))
    res = CliRunner().invoke(build_app("train"), ["train", "graspgraphnet", *args])
    assert res.exit_code == 0, res.output
    return seen[0]


def _cli_options() -> dict[str, object]:
    """Each option of the training command (not --resume or --ship) -> its default."""
    import typer

    from ggn_bench.cli import build_app

    command = typer.main.get_command(build_app("train")).commands["train"].commands["graspgraphnet"]
    return {p.name: p.default for p in command.params if p.name not in ("resume", "ship")}


def test_cli_defaults_are_the_dataclass_defaults(monkeypatch):
    defaults, cfg = TrainConfig(), _cli_config(monkeypatch)
    for f in dataclasses.fields(TrainConfig):
        assert getattr(cfg, f.name) == getattr(defaults, f.name), f.name
    for name, value in _cli_options().items():  # the defaults --help shows, one option at a time
        assert TrainConfig.from_cli(**{name: value}) == defaults, name


def test_cli_builds_the_config_of_its_options(monkeypatch, tmp_path):
    cfg = _cli_config(monkeypatch, "--data", "a", "--data", "b", "--hands", "allegro, shadow,", "--out", str(tmp_path),
                      "--steps", "10", "--objects-per-batch", "2", "--grasps-per-object", "4", "--lr", "1e-3",
                      "--seed", "3", "--bf16", "--max-minutes", "1.5", "--device", "cpu", "--threads", "2",
                      "--checkpoint-every", "5", "--log-every", "2", "--no-cross-attention", "--no-world-edges",
                      "--direct-regression", "--cone-deg", "180", "--val-objects", "1",
                      "--init-from", str(tmp_path / "m.pt"), "--rollout-fraction", "0.5", "--rollout-steps", "4",
                      "--state-dir", str(tmp_path / "state"), "--start-joint-spread", "0.3", "--joint-cost", "2",
                      "--t0-fraction", "0.25", "--rollout-repair", "--lambda-q", "0.3",
                      "--repair-at-endpoint", "--hand-cycle", "allegro, shadow,shadow")
    assert cfg == TrainConfig(data=("a", "b"), hands=("allegro", "shadow"), out=str(tmp_path), steps=10,
                              objects_per_batch=2, grasps_per_object=4, lr=1e-3, seed=3, bf16=True, max_minutes=1.5,
                              device="cpu", threads=2, checkpoint_every=5, log_every=2, cone_deg=180.0,
                              val_objects=1, init_from=str(tmp_path / "m.pt"), rollout_fraction=0.5,
                              rollout_steps=4, state_dir=str(tmp_path / "state"), start_joint_spread=0.3,
                              joint_cost=2.0, t0_fraction=0.25, rollout_repair=True, lambda_q=0.3,
                              repair_at_endpoint=True, hand_cycle=("allegro", "shadow", "shadow"),
                              model=ModelConfig(cross_attention=False, world_edges=False, direct_regression=True))
    assert TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg  # as a checkpoint records it
    defaults, fields = TrainConfig(), {f.name for f in dataclasses.fields(TrainConfig)}
    changed = {k for k in fields if getattr(cfg, k) != getattr(defaults, k)}
    assert changed == (set(_cli_options()) & fields) | {"model"}, "every option above is set off its default"
