"""The ``approach`` recipe (no optimiser) and the thumb-finger opposition term."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from ggn_bench.data.energy import HandGeometry, grasp_energy, opposition, thumb_fingers
from ggn_bench.data.format import GraspDataset
from ggn_bench.data.runner import SynthJob, run_synthesis
from ggn_bench.data.synth import RECIPES, PairSynthesizer, approach_recipe
from ggn_bench.hands import load_hand
from ggn_bench.objects import load_object
from tests.data.replay import assert_every_grasp_replays

HAND, OBJECT = "allegro", "proc40/cylinder_medium"
CFG = dataclasses.replace(approach_recipe(), per_object=8, batch=32, max_rounds=3)
# Measured on this cylinder: about half the judged approach candidates pass (allegro).
PASS_FLOOR = 0.2


def test_thumbs_are_found_by_name_on_every_base_hand():
    for name, expected in (("allegro", [3]), ("shadow", [4]), ("barrett", [2]), ("leap", [3]),
                           ("allegro_wo_f2", [2])):
        assert thumb_fingers(load_hand(name)) == expected, name
    assert thumb_fingers(load_hand("allegro_wo_f4")) == []


def test_opposition_is_zero_for_opposed_normals_and_one_otherwise():
    n = torch.tensor([[[1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0]]])
    thumb = torch.tensor([[True, False, False]])
    assert opposition(n, thumb, ~thumb).item() == pytest.approx(0.0, abs=1e-7)
    same = torch.tensor([[[1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]]])
    assert opposition(same, thumb, ~thumb).item() == pytest.approx(1.0)
    sideways = torch.tensor([[[1.0, 0, 0], [0, 1.0, 0], [0, 1.0, 0]]])
    assert opposition(sideways, thumb, ~thumb).item() == pytest.approx(0.5)
    nobody = torch.zeros(1, 3, dtype=torch.bool)
    assert opposition(n, nobody, ~thumb).item() == 1.0  # no thumb contact: no opposition


def test_the_opposition_weight_enters_the_total_energy():
    import trimesh

    from ggn_bench.contact.sdf import SDFQuery, compute_sdf
    from ggn_bench.data.energy import EnergyWeights

    hand = load_hand("allegro")
    sdf = SDFQuery(compute_sdf([trimesh.creation.icosphere(radius=0.03)], resolution=24))
    geo = HandGeometry.build(hand)
    pose = torch.zeros(2, 9 + hand.dof)
    pose[:, 3], pose[:, 7] = 1.0, 1.0  # identity 6D rotation
    pose[:, 2] = -0.08
    thumb = torch.nonzero(geo.cand_thumb).flatten()
    other = torch.nonzero(~geo.cand_thumb & (geo.cand_finger >= 0)).flatten()
    contacts = torch.stack([torch.stack([thumb[0], other[0], other[1], other[2]]),
                            torch.stack([other[0], other[1], other[2], other[3]])])
    base = grasp_energy(hand, geo, sdf, pose, contacts)
    weighted = grasp_energy(hand, geo, sdf, pose, contacts, EnergyWeights(opp=10.0))
    assert base.terms["opp"][1].item() == 1.0  # no thumb among the contacts
    torch.testing.assert_close(weighted.total - base.total, 10.0 * base.terms["opp"])


def test_the_filter_drops_candidates_without_the_thumb():
    hand, obj = load_hand(HAND), load_object(OBJECT)
    ps = PairSynthesizer(hand, obj, CFG)
    c = ps.candidates(32, 0, 1)
    thumb = thumb_fingers(hand)
    keep = ps.passes_filters(c)
    assert keep.any() and (~keep).any()
    assert c.touching[keep][:, thumb].any(axis=1).all()
    assert (c.touching[keep].sum(axis=1) >= CFG.min_fingers_touching).all()
    no_filters = dataclasses.replace(CFG, thumb_touching=False, min_fingers_touching=0)
    assert PairSynthesizer(hand, obj, no_filters).passes_filters(c).sum() > keep.sum()


@pytest.fixture(scope="module")
def approach_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("approach") / "set"
    return out, run_synthesis(SynthJob(hands=(HAND,), objects=(OBJECT,), out=out, config=CFG))


def test_approach_candidates_pass_and_resimulate_in_the_full_protocol(approach_set, tmp_path):
    """Validated with early give-up; every kept grasp must hold under the benchmark's full trial."""
    out, summary = approach_set
    (report,) = summary.reports
    assert report.kept == CFG.per_object and report.pass_rate >= PASS_FLOOR, report
    assert report.optimize_s < report.simulate_s  # simulation-bound
    assert_every_grasp_replays(out, HAND, OBJECT, CFG.per_object, tmp_path / "results")


def test_approach_grasps_vary(approach_set):
    from ggn_bench.diversity import grasp_diversity

    out, _ = approach_set
    df = GraspDataset(out).load(HAND, OBJECT)
    d = grasp_diversity(df["palm_pose"].tolist(), df["q"].tolist())
    assert d.translation_cm > 1.0 and d.rotation_rad > 0.3 and d.joints_rad > 0.02, d
    assert len({tuple(np.round(p, 6)) for p in df["palm_pose"]}) == len(df)


def test_unknown_recipe_is_a_clear_error(tmp_path, capsys):
    from ggn_bench.cli import main as cli_main

    assert set(RECIPES) == {"fast", "approach", "learned", "dexgraspnet"}
    with pytest.raises(SystemExit) as exc:
        cli_main(["data", "synth", "--hands", HAND, "--objects", OBJECT, "--out", str(tmp_path / "x"),
                  "--recipe", "magic"])
    assert exc.value.code == 2
    assert "unknown recipe 'magic'" in capsys.readouterr().err


def test_synth_prints_progress_lines_into_a_log(tmp_path, capsys):
    """Under nohup or CI a live bar never redraws: each finished pair may print one line."""
    from ggn_bench.cli import main as cli_main

    cli_main(["data", "synth", "--hands", "barrett", "--objects", OBJECT, "--per-object", "2",
              "--out", str(tmp_path / "set")])
    err = capsys.readouterr().err
    assert "progress: 1/1 pairs, 2 grasps kept" in err, err
