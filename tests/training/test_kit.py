"""The parts of the training kit around the loop: the size limit of committed state, ending a
committed run, the shared options (budget names included), the RNG state, and a ``train`` group
that lists its commands without torch."""

from __future__ import annotations

import random
import subprocess
import sys

import numpy as np
import pytest
import torch

from ggn_bench.errors import GGNError
from ggn_bench.training import state as state_module
from ggn_bench.training.checkpoint_io import torch_load
from ggn_bench.training.cli import shipped_checkpoint_of
from ggn_bench.training.options import budget_callback
from ggn_bench.training.rng import capture_rng, restore_rng
from ggn_bench.training.state import finish_state
from tests.training.fixture import trainer

ROOT = state_module.Path(__file__).resolve().parents[2]


def test_committed_state_over_the_limit_is_refused_with_the_reason(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(state_module, "STATE_LIMIT_BYTES", 64 * 1024)
    with pytest.raises(GGNError, match=r"last\.pt: [\d.]+ MiB is over the 0.0625 MiB limit for training state kept "
                                       r"in the repository \(--state-dir\)"):
        trainer("dro_grasp", tmp_path / "state").run(until=2)
    assert not (tmp_path / "state" / "last.pt").exists()
    # the same run without a state folder has no limit
    tr = trainer("dro_grasp", tmp_path / "plain", state_dir=None, out=str(tmp_path / "plain"))
    assert tr.run(until=2).step == 2 and (tmp_path / "plain" / "last.pt").is_file()


def test_finish_exports_the_best_model_and_removes_the_state(tmp_path) -> None:
    from baselines.dro_grasp.checkpoint import load_model

    state = tmp_path / "training-state" / "dro_grasp" / "tiny"
    trainer("dro_grasp", state).run()
    best = torch_load(state / "best.pt", "DRO-Grasp")
    dest = finish_state(state, tmp_path / "shipped" / "dro_grasp_cpu.pt")
    doc = torch_load(dest, "DRO-Grasp")
    assert "training_state" not in doc and not state.exists()
    assert all(torch.equal(doc["model"][k], v) for k, v in best["model"].items())
    model, info = load_model(dest)
    assert info.kind == "project" and info.step == best["step"]
    with pytest.raises(GGNError, match="no best.pt or last.pt"):
        finish_state(tmp_path / "nothing", tmp_path / "x.pt")


def test_finish_command_writes_to_the_method_s_shipped_path_by_default() -> None:
    assert shipped_checkpoint_of("dro_grasp") == ROOT / "baselines" / "dro_grasp" / "checkpoints" / "dro_grasp_cpu.pt"
    assert shipped_checkpoint_of("graspgraphnet") == (ROOT / "ggn_bench" / "graspgraphnet" / "checkpoints"
                                                      / "graspgraphnet.pt")
    with pytest.raises(GGNError, match="names no shipped checkpoint"):
        shipped_checkpoint_of("no_such_method")


def test_budget_names_are_one_and_upstream_is_a_deprecated_alias(capsys) -> None:
    from baselines.dro_grasp.config import DROTrainConfig
    from baselines.gendexgrasp.config import GenDexTrainConfig
    from baselines.tro_grasp.config import TROTrainConfig

    assert GenDexTrainConfig(budget="upstream").budget == "full"
    assert GenDexTrainConfig(budget="full").model_config().epochs == 36
    for cfg in (DROTrainConfig, TROTrainConfig):
        assert cfg(budget="full").model_config().name == "full"
        with pytest.raises(GGNError, match="--budget 'upstream': choose one of cpu, full"):
            cfg(budget="upstream")
    assert budget_callback({"upstream": "full"})("upstream") == "full"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--budget upstream is deprecated" in err
    assert budget_callback({})("cpu") == "cpu" and capsys.readouterr().err == ""


def test_every_trainer_takes_the_shared_options() -> None:
    import typer

    from ggn_bench.cli import build_app

    group = typer.main.get_command(build_app("train")).commands["train"]
    shared = {"--data", "--hands", "--out", "--state-dir", "--val-objects", "--seed", "--max-minutes", "--threads",
              "--checkpoint-every", "--log-every", "--init-from", "--resume"}
    for name in ("graspgraphnet", "dro_grasp", "tro_grasp", "gendexgrasp"):
        flags = {f for p in group.commands[name].params for f in p.opts}
        assert shared <= flags, (name, shared - flags)
        assert ("--steps" in flags) == (name != "gendexgrasp")  # GenDexGrasp counts epochs
        assert ("--budget" in flags) == (name != "graspgraphnet")  # one size, the paper's
    assert "finish" in group.commands


def test_the_train_group_loads_no_torch() -> None:
    code = ("import sys; from ggn_bench.cli import build_app; build_app('train'); "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"


def test_the_rng_state_comes_back() -> None:
    saved = capture_rng()
    a = (torch.rand(3), np.random.rand(3), random.random())
    restore_rng(saved)
    b = (torch.rand(3), np.random.rand(3), random.random())
    assert torch.equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]


def test_the_same_command_continues_a_committed_run_and_finish_ships_it(tmp_path, monkeypatch) -> None:
    """`ggn-bench train dro_grasp --state-dir DIR ...` stopped by --max-minutes, run again (no
    --resume), then `ggn-bench train finish DIR --to PATH`."""
    from typer.testing import CliRunner

    import ggn_bench.training.loop as loop
    from baselines.dro_grasp.checkpoint import load_model
    from ggn_bench.cli import build_app
    from tests.training.fixture import tiny_set

    monkeypatch.setattr(loop, "load_training_set", lambda cfg, hands: tiny_set())
    app, state = build_app("train"), tmp_path / "training-state" / "dro_grasp" / "run1"
    command = ["train", "dro_grasp", "--data", "tiny", "--hands", "barrett,allegro", "--out", str(tmp_path / "out"),
               "--state-dir", str(state), "--steps", "2", "--batch", "2", "--val-objects", "1", "--val-batches", "1",
               "--checkpoint-every", "1"]
    first = CliRunner().invoke(app, [*command, "--max-minutes", "0"])  # out of time after one step
    assert first.exit_code == 0, first.output
    assert "stopped; rerun the same command to continue at step 1/2" in first.output
    second = CliRunner().invoke(app, command)
    assert second.exit_code == 0, second.output
    assert "done at step 2/2" in second.output
    assert torch_load(state / "last.pt", "DRO-Grasp")["step"] == 2
    shipped = tmp_path / "dro_grasp_cpu.pt"
    done = CliRunner().invoke(app, ["train", "finish", str(state), "--to", str(shipped)])
    assert done.exit_code == 0, done.output
    assert not state.exists() and load_model(shipped)[1].step == 2
