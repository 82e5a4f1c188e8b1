"""Synthesis end to end on one object: pass rate, replay, resume, determinism, damaged files."""

from __future__ import annotations

import dataclasses
import json
import shutil

import pandas as pd
import pytest

from ggn_bench.cli import main as cli_main
from ggn_bench.data.format import GraspDataset
from ggn_bench.data.optimizer import AnnealingParams
from ggn_bench.data.runner import SynthJob, run_synthesis
from ggn_bench.data.summary import dataset_stats
from ggn_bench.data.synth import SynthConfig
from ggn_bench.errors import GGNError
from tests.data.replay import assert_every_grasp_replays

HAND, OBJECT = "allegro", "proc40/cube_medium"
CFG = SynthConfig(per_object=6, batch=24, max_rounds=3, annealing=AnnealingParams(steps=60))
# Measured: 40-70 % of judged candidates pass on this cube (allegro, 60 steps); the floor
# leaves room for platform differences in the physics.
PASS_FLOOR = 0.2


def _job(out, **kw) -> SynthJob:
    return SynthJob(hands=(HAND,), objects=(OBJECT,), out=out, config=kw.pop("config", CFG), **kw)


@pytest.fixture(scope="module")
def synth_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "set"
    summary = run_synthesis(_job(out))
    return out, summary


def test_synthesized_set_passes_the_simulation(synth_set):
    out, summary = synth_set
    (report,) = summary.reports
    assert report.kept == CFG.per_object
    assert report.pass_rate >= PASS_FLOOR, report
    df = GraspDataset(out).load(HAND, OBJECT)
    assert len(df) == CFG.per_object and df["sim_success"].all()
    assert (df["penetration_mm"] <= CFG.max_penetration_mm).all()
    terms = json.loads(df["energy_terms"].iloc[0])
    assert set(terms) == {"fc", "dis", "pen", "spen", "joint", "opp"}
    manifest = GraspDataset(out).manifest()
    assert manifest["pairs"][f"{HAND}/{OBJECT}"]["kept"] == CFG.per_object
    st = dataset_stats(out)
    assert st["grasps"] == CFG.per_object and st["hands"][0]["sim_success_pct"] == 100.0


def test_every_stored_grasp_resimulates_to_success(synth_set, tmp_path):
    out, _ = synth_set
    assert_every_grasp_replays(out, HAND, OBJECT, CFG.per_object, tmp_path / "results")


def test_resume_skips_finished_pairs(synth_set):
    out, _ = synth_set
    path = GraspDataset(out).path(HAND, OBJECT)
    before = path.stat().st_mtime_ns
    again = run_synthesis(_job(out))
    assert again.pairs_done_before == 1 and again.reports == []
    assert path.stat().st_mtime_ns == before


def test_a_different_config_into_the_same_folder_is_refused(synth_set):
    out, _ = synth_set
    with pytest.raises(GGNError, match="another synthesis config"):
        run_synthesis(_job(out, config=dataclasses.replace(CFG, batch=25)))


def test_a_different_count_per_object_extends_the_same_set(synth_set, tmp_path):
    """How many grasps a pair wants is not how they are made: 100 on some objects, 30 on others."""
    out, _ = synth_set
    more = tmp_path / "more"
    shutil.copytree(out, more)
    s = run_synthesis(SynthJob(hands=(HAND,), objects=(OBJECT, "proc40/sphere_medium"), out=more,
                               config=dataclasses.replace(CFG, per_object=3)))
    assert s.pairs_done_before == 1 and len(s.reports) == 1
    pairs = GraspDataset(more).manifest()["pairs"]
    assert pairs[f"{HAND}/{OBJECT}"]["wanted"] == CFG.per_object
    assert pairs[f"{HAND}/proc40/sphere_medium"]["wanted"] == 3


def test_a_manifest_from_before_a_config_field_existed_still_resumes(synth_set):
    """A field added later at its default (here ``contact_rule``) must not lock old sets."""
    out, _ = synth_set
    path = GraspDataset(out).manifest_path
    manifest = json.loads(path.read_text())
    del manifest["config"]["contact_rule"]
    path.write_text(json.dumps(manifest))
    assert run_synthesis(_job(out)).pairs_done_before == 1
    with pytest.raises(GGNError, match="another synthesis config"):
        run_synthesis(_job(out, config=dataclasses.replace(CFG, contact_rule="per_finger")))


def test_same_seed_gives_identical_files(tmp_path):
    small = dataclasses.replace(CFG, per_object=2, batch=8, max_rounds=2)
    a = run_synthesis(_job(tmp_path / "a", config=small, seed=3))
    b = run_synthesis(_job(tmp_path / "b", config=small, seed=3))
    pa, pb = (GraspDataset(s.out).path(HAND, OBJECT) for s in (a, b))
    assert pa.read_bytes() == pb.read_bytes()
    assert a.reports[0].candidates == b.reports[0].candidates


def test_corrupt_dataset_file_is_one_clear_error(synth_set, tmp_path, capsys):
    out, _ = synth_set
    bad = tmp_path / "bad"
    df = GraspDataset(out).load(HAND, OBJECT)
    GraspDataset(bad).write(HAND, OBJECT, df)
    path = GraspDataset(bad).path(HAND, OBJECT)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(GGNError, match=r"allegro/proc40_cube_medium\.parquet: corrupt grasp file|corrupt grasp file"):
        GraspDataset(bad).load(HAND, OBJECT)
    with pytest.raises(SystemExit) as exc:
        cli_main(["data", "stats", str(bad)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "corrupt grasp file" in err and str(path.name) in err and "Traceback" not in err


def test_stats_cli_json(synth_set, capsys):
    out, _ = synth_set
    cli_main(["data", "stats", str(out), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert doc["hands"][0]["hand"] == HAND and doc["pairs"][0]["grasps"] == CFG.per_object
    # diversity as the report computes it, of the stored grasps
    from ggn_bench.diversity import grasp_diversity

    df = GraspDataset(out).load(HAND, OBJECT)
    d = grasp_diversity(df["palm_pose"].tolist(), df["q"].tolist())
    h = doc["hands"][0]
    assert h["diversity_translation_cm"] == pytest.approx(d.translation_cm) and d.translation_cm > 0
    assert h["diversity_joints_rad"] == pytest.approx(d.joints_rad) and d.joints_rad > 0
    cli_main(["data", "stats", str(out), "--by-object"])
    assert "cube" in capsys.readouterr().out


@pytest.mark.slow
def test_two_workers_give_the_same_files_as_one(synth_set, tmp_path):
    out, _ = synth_set
    two = run_synthesis(SynthJob(hands=(HAND,), objects=(OBJECT, "proc40/sphere_medium"), out=tmp_path / "two",
                                 config=CFG, workers=2))
    assert len(two.reports) == 2
    a = pd.read_parquet(GraspDataset(out).path(HAND, OBJECT))
    b = pd.read_parquet(GraspDataset(tmp_path / "two").path(HAND, OBJECT))
    pd.testing.assert_frame_equal(a, b)


def test_shards_merge_into_the_set_one_run_makes(synth_set, tmp_path):
    """Two shards (other objects each) merge byte for byte into what one run writes."""
    out, _ = synth_set
    other = "proc40/sphere_medium"
    run_synthesis(SynthJob(hands=(HAND,), objects=(other,), out=tmp_path / "shard-b", config=CFG))
    cli_main(["data", "merge", str(out), str(tmp_path / "shard-b"), "--out", str(tmp_path / "merged")])
    merged = GraspDataset(tmp_path / "merged")
    assert {(p.hand, p.object) for p in merged.pairs()} == {(HAND, OBJECT), (HAND, other)}
    assert merged.path(HAND, OBJECT).read_bytes() == GraspDataset(out).path(HAND, OBJECT).read_bytes()
    assert set(merged.manifest()["pairs"]) == {f"{HAND}/{OBJECT}", f"{HAND}/{other}"}
    # the merged set resumes like one run: nothing left to do
    assert run_synthesis(SynthJob(hands=(HAND,), objects=(OBJECT, other), out=tmp_path / "merged",
                                  config=CFG)).reports == []


def test_a_corrupt_shard_is_refused_naming_the_file(synth_set, tmp_path, capsys):
    out, _ = synth_set
    bad = tmp_path / "bad-shard"
    shutil.copytree(out, bad)
    path = GraspDataset(bad).path(HAND, OBJECT)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(SystemExit) as exc:
        cli_main(["data", "merge", str(bad), "--out", str(tmp_path / "merged")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert str(path) in err and "corrupt grasp file" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "merged").exists()  # nothing written


def test_shards_with_another_config_are_refused(synth_set, tmp_path):
    from ggn_bench.data.merge import merge_datasets

    out, _ = synth_set
    run_synthesis(SynthJob(hands=(HAND,), objects=("proc40/sphere_medium",), out=tmp_path / "b",
                           config=dataclasses.replace(CFG, batch=16)))
    with pytest.raises(GGNError, match="another synthesis config"):
        merge_datasets([out, tmp_path / "b"], tmp_path / "merged")


def test_overlapping_shards_with_other_grasps_are_refused(synth_set, tmp_path):
    from ggn_bench.data.merge import merge_datasets

    out, _ = synth_set
    other = tmp_path / "other"
    shutil.copytree(out, other)
    df = GraspDataset(other).load(HAND, OBJECT)
    df["q"] = df["q"].map(lambda q: [v + 1e-3 for v in q])
    GraspDataset(other).write(HAND, OBJECT, df)
    with pytest.raises(GGNError, match="also in .* with other grasps"):
        merge_datasets([out, other], tmp_path / "merged")
    assert not (tmp_path / "merged").exists()
    # the same bytes twice is no conflict
    assert merge_datasets([out, out], tmp_path / "same").pairs_added == 1
