"""Controlled grasp errors (the precision map of issue 35): sizes, independence, round trips."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ggn_bench.errors import GGNError
from ggn_bench.generators.perturb import (
    apply_errors,
    grasp_errors,
    nearest_references,
    random_errors,
    sampled_errors,
)
from ggn_bench.generators.replay import ReplayGenerator
from ggn_bench.geometry import matrix_to_quat
from ggn_bench.hands import load_hand


def _grasps(n: int, dof: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return np.concatenate([rng.normal(scale=0.05, size=(n, 3)), quat], axis=1), rng.uniform(0.1, 0.5, size=(n, dof))


def _angle(R: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1))


def test_random_errors_have_exactly_the_asked_sizes():
    err = random_errors(50, 16, seed=3, translate_m=0.005, rotate_rad=np.deg2rad(5), joint_rad=0.1)
    assert np.allclose(np.linalg.norm(err.dt, axis=1), 0.005)
    assert np.allclose(_angle(err.dR), np.deg2rad(5))
    assert np.allclose(np.abs(err.dq), 0.1)
    assert 0.3 < (err.dq > 0).mean() < 0.7  # random signs, not one direction


def test_turning_one_component_on_does_not_change_the_draws_of_another():
    a = random_errors(20, 16, seed=7, translate_m=0.002)
    b = random_errors(20, 16, seed=7, translate_m=0.002, rotate_rad=0.1, joint_rad=0.05)
    assert np.array_equal(a.dt, b.dt)
    assert not np.array_equal(random_errors(20, 16, seed=8, translate_m=0.002).dt, a.dt)


def test_a_measured_error_applied_to_its_reference_gives_the_grasp_back():
    palm, q = _grasps(10, 16, seed=1)
    ref_palm, ref_q = _grasps(10, 16, seed=2)
    err = grasp_errors(palm, q, ref_palm, ref_q)
    back, back_q = apply_errors(ref_palm, ref_q, err, np.full(16, -10.0), np.full(16, 10.0))
    assert np.allclose(back[:, :3], palm[:, :3]) and np.allclose(back_q, q)
    same_rotation = np.abs(np.sum(back[:, 3:] * palm[:, 3:], axis=1))  # q and -q are one rotation
    assert np.allclose(same_rotation, 1.0)


def test_the_palm_turns_about_its_own_origin_and_joints_stay_in_their_limits():
    palm, q = _grasps(5, 4)
    err = random_errors(5, 4, seed=0, rotate_rad=0.3, joint_rad=1.0)
    out, out_q = apply_errors(palm, q, err, np.zeros(4), np.full(4, 0.6))
    assert np.array_equal(out[:, :3], palm[:, :3])
    assert (out_q >= 0).all() and (out_q <= 0.6).all() and not np.allclose(out_q, q)


def test_a_zero_error_leaves_the_stored_grasp_bit_identical():
    palm, q = _grasps(6, 16)
    palm[:, 3:] = matrix_to_quat(np.eye(3)[None].repeat(6, 0))  # a quaternion the round trip could alter
    palm[:, 3] = 0.7
    out, out_q = apply_errors(palm, q, random_errors(6, 16, seed=0), np.zeros(16), np.full(16, 0.3))
    assert np.array_equal(out, palm) and np.array_equal(out_q, q)  # q above the limit is not clipped


def test_errors_are_drawn_from_a_measured_table_part_by_part():
    palm, q = _grasps(8, 3)
    ref, ref_q = _grasps(8, 3, seed=5)
    table = grasp_errors(palm, q, ref, ref_q).to_frame("h")
    only_t = sampled_errors(table, 30, 3, seed=0, parts="t")
    assert np.all(only_t.dq == 0) and np.allclose(only_t.dR, np.eye(3))
    assert {tuple(np.round(t, 12)) for t in only_t.dt} <= {tuple(np.round(t, 12)) for t in table["dt"]}
    with pytest.raises(GGNError, match="3 joints, the hand 7"):
        sampled_errors(table, 3, 7, seed=0)
    with pytest.raises(GGNError, match="letters of 'trq'"):
        sampled_errors(table, 3, 3, seed=0, parts="tx")


def test_replay_perturbs_from_the_run_seed(tmp_path):
    hand = load_hand("allegro")
    palm, _ = _grasps(4, hand.dof)
    q = np.tile(hand.open_q, (4, 1))
    file = tmp_path / "g.parquet"
    pd.DataFrame({"hand": hand.name, "object": "o", "palm_pose": list(palm), "q": list(q)}).to_parquet(file)

    class Obj:
        name = "o"

    plain = ReplayGenerator(path=str(file)).generate(hand, Obj(), 4, seed=0)
    assert np.array_equal(plain.palm_pose, palm)
    moved = ReplayGenerator(path=str(file), translate_mm=2.0).generate(hand, Obj(), 4, seed=0)
    assert np.allclose(np.linalg.norm(moved.palm_pose[:, :3] - palm[:, :3], axis=1), 0.002)
    again = ReplayGenerator(path=str(file), translate_mm=2.0).generate(hand, Obj(), 4, seed=0)
    assert np.array_equal(moved.palm_pose, again.palm_pose)
    with pytest.raises(GGNError, match="translate_mm must be a number >= 0, got nan"):
        ReplayGenerator(path=str(file), translate_mm=float("nan"))


def test_the_nearest_reference_of_a_grasp_is_itself():
    hand = load_hand("allegro")
    palm, _ = _grasps(3, hand.dof)
    q = np.tile(hand.open_q, (3, 1)) + np.array([[0.0], [0.2], [0.4]])
    idx, dist = nearest_references(hand, palm[[2, 0]], q[[2, 0]], palm, q)
    assert list(idx) == [2, 0] and np.allclose(dist, 0)
