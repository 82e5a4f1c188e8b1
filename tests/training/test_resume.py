"""The shared training kit: every learned method, stopped and continued in a fresh process from
its committed state folder, ends with the weights of an uninterrupted run; a resume of other
data, other settings or another method's state is refused with the reason."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ggn_bench.errors import GGNError
from ggn_bench.training.checkpoint_io import torch_load
from ggn_bench.training.log import read_log
from tests.training.fixture import TOTAL_STEPS, tiny_set, trainer

ROOT = Path(__file__).resolve().parents[2]
METHODS = ("graspgraphnet", "dro_grasp", "tro_grasp", "gendexgrasp")
STOP_AT = {"graspgraphnet": 2, "dro_grasp": 2, "tro_grasp": 3, "gendexgrasp": 4}  # TRO: in stage 2, GenDex: mid-epoch


def stretch(method: str, state_dir: Path, until: int) -> str:
    """One stretch of the run in a fresh process, as a second `ggn-bench train` command would be;
    its last line says where it started and ended."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-m", "tests.training.fixture", method, str(state_dir), str(until)],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("method", METHODS)
def test_a_run_continued_in_a_fresh_process_equals_an_uninterrupted_one(tmp_path, method) -> None:
    whole = trainer(method, tmp_path / "whole")
    whole.run()
    assert whole.step == TOTAL_STEPS[method]
    state = tmp_path / "state"
    trainer(method, state).run(until=STOP_AT[method])
    assert {p.name for p in state.iterdir()} >= {"last.pt", "config.json", "data.json", "log.jsonl"}
    said = stretch(method, state, TOTAL_STEPS[method])  # the same command again: it continues, unasked
    assert said == f"from step {STOP_AT[method]} to step {TOTAL_STEPS[method]}"
    doc = torch_load(state / "last.pt", method)
    assert doc["step"] == TOTAL_STEPS[method]
    ours = whole.model.state_dict()
    assert doc["model"].keys() == ours.keys()
    for k, v in doc["model"].items():
        assert torch.equal(v, ours[k].cpu()), k
    assert read_log(state / "log.jsonl")[-1]["step"] == TOTAL_STEPS[method]


def test_resume_is_refused_for_other_data_settings_or_method(tmp_path) -> None:
    state = tmp_path / "dro"
    trainer("dro_grasp", state).run(until=2)
    with pytest.raises(GGNError, match=r"last\.pt: trained on data \w+, the data now hashes to \w+"):
        trainer("dro_grasp", state, data=tiny_set(drop_last=True)).resume()
    with pytest.raises(GGNError, match=r"last\.pt: was trained with other settings \(seed=0\)"):
        trainer("dro_grasp", state, seed=1).resume()
    with pytest.raises(GGNError, match=r"last\.pt: was trained with other settings \(val_objects=1\)"):
        trainer("dro_grasp", state, val_objects=0).resume()
    with pytest.raises(GGNError, match=r"not a TRO-Grasp project checkpoint "
                                       r".*'dro-grasp-checkpoint' \(another method's\)"):
        trainer("tro_grasp", state).resume()
    with pytest.raises(GGNError, match=r"not a GraspGraphNet checkpoint .*'dro-grasp-checkpoint' \(another method's\)"):
        trainer("graspgraphnet", state).run()
    # what may differ between stretches: where, how long, how often
    again = trainer("dro_grasp", state, max_minutes=5.0, checkpoint_every=3, log_every=1, threads=1)
    assert again.resume() and again.step == 2


def test_sigterm_checkpoints_the_step_it_is_in_and_the_run_continues_exactly(tmp_path) -> None:
    """`kill PID` on a background run (which ignores SIGINT): it ends the step it is in, writes
    last.pt there rather than at the last periodic checkpoint, and the next stretch ends where an
    uninterrupted run does."""
    import signal

    settings = dict(log_every=1, checkpoint_every=100)
    whole = trainer("dro_grasp", tmp_path / "whole", **settings)
    whole.run()

    def kill_after_step_1(rec: dict) -> None:
        if rec.get("step") == 1 and "total" in rec:
            os.kill(os.getpid(), signal.SIGTERM)

    state = tmp_path / "state"
    before = signal.getsignal(signal.SIGTERM)
    res = trainer("dro_grasp", state, **settings).run(progress=kill_after_step_1)
    assert signal.getsignal(signal.SIGTERM) is before  # handlers restored
    assert res.stopped_early and res.step == 2
    assert torch_load(state / "last.pt", "dro_grasp")["step"] == 2
    assert [r["step"] for r in read_log(state / "log.jsonl") if "total" in r] == [1, 2]
    assert stretch("dro_grasp", state, TOTAL_STEPS["dro_grasp"]) == f"from step 2 to step {TOTAL_STEPS['dro_grasp']}"
    doc, ours = torch_load(state / "last.pt", "dro_grasp"), whole.model.state_dict()
    for k, v in doc["model"].items():
        assert torch.equal(v, ours[k].cpu()), k


def test_a_second_stop_signal_stops_at_once() -> None:
    import signal

    from ggn_bench.training.loop import stop_requests

    with stop_requests() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop == [signal.SIGTERM]
        with pytest.raises(KeyboardInterrupt, match="second SIGINT"):
            os.kill(os.getpid(), signal.SIGINT)
