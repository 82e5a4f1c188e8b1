"""The shipped hand descriptions against the literature's reference models (../shared)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ggn_bench.hands import get_spec, hand_names, load_hand
from ggn_bench.hands.model import HandModel
from ggn_bench.hands.names import PAPER_ORDER

pytestmark = pytest.mark.shared_data

BASE = sorted(PAPER_ORDER)


@pytest.mark.parametrize("name", BASE)
def test_matches_reference_model(name, reference_hands):
    ours = load_hand(name)
    ref = HandModel(get_spec(name, hand_source=reference_hands))
    assert ref.actuated_joint_names == ours.actuated_joint_names
    np.testing.assert_array_equal(ref.lower, ours.lower)
    np.testing.assert_array_equal(ref.upper, ours.upper)
    q = torch.as_tensor(ours.random_q(100, seed=11))
    fo, fr = ours.forward_kinematics(q), ref.forward_kinematics(q)
    common = [lk for lk in ours.link_names if lk in ref.link_names]
    assert len(common) == len(ours.link_names)
    # fixed base transform: both are expressed in the same root link
    io = [ours.link_names.index(lk) for lk in common]
    ir = [ref.link_names.index(lk) for lk in common]
    err = (fo[:, io, :3, 3] - fr[:, ir, :3, 3]).norm(dim=-1).max().item()
    assert err < 1e-3, f"link origins differ by {err * 1000:.3f} mm"
    tip_err = (ours.fingertips(q) - ref.fingertips(q)).norm(dim=-1).max().item()
    assert tip_err < 1e-3, f"fingertips differ by {tip_err * 1000:.3f} mm"


@pytest.mark.parametrize("name", BASE)
def test_reference_model_builds_from_hand_source(name, reference_hands):
    """``--hand-source`` builds a usable model from the reference URDF with its meshes."""
    ref = HandModel(get_spec(name, hand_source=reference_hands))
    assert np.isfinite(ref.graph.node_points).all()
    assert ref.graph.node_names[ref.graph.palm_hub] == ref.root_link


def test_ablation_of_reference_model(reference_hands):
    v = get_spec("shadow_wo_f2", hand_source=reference_hands)
    assert "reference" not in v.urdf.as_posix() or v.urdf.is_file()
    m = HandModel(v)
    assert m.dof == 18
    assert set(hand_names("ablations")) >= {"shadow_wo_f2"}
