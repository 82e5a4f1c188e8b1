"""The ``learned`` recipe's candidate source: a registered generator's grasps as the initial
states of synthesis (``SynthConfig.start_method``), kept exactly, NaN proposals replaced,
wrong shapes refused, and a pair synthesized from them end to end."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from ggn_bench.data.energy import palm_matrix
from ggn_bench.data.initialization import initial_states
from ggn_bench.data.synth import PairSynthesizer, fast_recipe, learned_recipe, start_generator
from ggn_bench.errors import GGNError
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.generators.heuristic import HeuristicGenerator
from ggn_bench.geometry import pose_to_matrix
from ggn_bench.hands import load_hand
from ggn_bench.objects import load_object

HAND, OBJECT = "allegro", "proc40/cylinder_medium"
HERE = "tests.data.test_learned_start"


class NaNEveryThird(HeuristicGenerator):
    """The heuristic's grasps with every third one NaN: a generator that sometimes fails."""

    def generate(self, hand, obj, n, seed):
        b = super().generate(hand, obj, n, seed)
        q = np.array(b.q, dtype=np.float64)
        q[::3] = np.nan
        return GraspBatch(b.hand, b.palm_pose, q, info=b.info)


class TooFew(HeuristicGenerator):
    def generate(self, hand, obj, n, seed):
        return super().generate(hand, obj, max(n - 1, 1), seed)


@pytest.fixture(scope="module")
def pair():
    return load_hand(HAND), load_object(OBJECT)


def synthesizer(pair, method: str, **changes) -> PairSynthesizer:
    hand, obj = pair
    cfg = dataclasses.replace(fast_recipe(), start_method=method, start_options={}, batch=8, **changes)
    return PairSynthesizer(hand, obj, cfg)


def test_the_learned_recipe_starts_from_graspgraphnet_refined():
    cfg = learned_recipe()
    assert cfg.start_method == "graspgraphnet" and cfg.start_options == {"refine": True}
    assert dataclasses.replace(cfg, start_method=None, start_options={}) == fast_recipe()


def test_start_states_are_the_generators_grasps(pair):
    hand, obj = pair
    syn = synthesizer(pair, "heuristic")
    x = syn.start_states(8, np.random.default_rng(3))
    rng = np.random.default_rng(3)  # start_states draws the hull states first, then the seed
    initial_states(hand, syn.hull, 8, rng, syn.cfg.init)
    ref = start_generator("heuristic", ()).generate(hand, obj, 8, seed=int(rng.integers(2**31)))
    T = pose_to_matrix(torch.as_tensor(np.asarray(ref.palm_pose, dtype=np.float64)))
    assert torch.allclose(palm_matrix(torch.as_tensor(x)), T, atol=1e-9)
    assert np.allclose(x[:, 9:], np.clip(ref.q, hand.lower, hand.upper))
    # the hull start draws something else entirely
    hull = synthesizer(pair, None).start_states(8, np.random.default_rng(3))
    assert not np.allclose(hull[:, :3], x[:, :3])


def test_non_finite_proposals_become_hull_states_and_wrong_counts_fail(pair):
    x = synthesizer(pair, f"{HERE}:NaNEveryThird").start_states(9, np.random.default_rng(0))
    hull = synthesizer(pair, None).start_states(9, np.random.default_rng(0))
    assert np.isfinite(x).all()
    assert np.array_equal(x[::3], hull[::3]) and not np.allclose(x[1::3, :3], hull[1::3, :3])
    with pytest.raises(GGNError, match=r"returned 7 grasps .* wanted 8"):
        synthesizer(pair, f"{HERE}:TooFew").start_states(8, np.random.default_rng(0))


def test_a_pair_synthesized_from_generator_starts_keeps_valid_grasps(pair):
    hand, obj = pair
    syn = synthesizer(pair, "heuristic", per_object=4, max_rounds=2)
    df, report = syn.run(seed=5)
    assert report.candidates >= 8 and report.simulated > 0
    assert 0 < len(df) <= 4 and bool(df["sim_success"].all())
    assert (df["penetration_mm"] <= syn.cfg.max_penetration_mm).all()
    again, _ = synthesizer(pair, "heuristic", per_object=4, max_rounds=2).run(seed=5)
    assert np.array_equal(np.stack(df["q"]), np.stack(again["q"]))  # deterministic for a seed


def test_start_options_need_a_start_generator(tmp_path, capsys):
    from ggn_bench.cli import main as cli_main

    with pytest.raises(SystemExit) as exc:
        cli_main(["data", "synth", "--hands", HAND, "--objects", OBJECT, "--out", str(tmp_path / "x"),
                  "--start-opt", "checkpoint=x.pt"])
    assert exc.value.code == 2
    assert "applies only to a recipe that starts from a generator" in capsys.readouterr().err
