"""Issue 38, the rest: checkpoints whose header matches but whose keys do not, a page of runs
whose meta.json was edited, ``$...$`` in names, NaN and infinity for every numeric option,
graspgraphnet's options, a URDF with links ``f0``/``f1``, ``render --out x``, where user hands
live, an open mesh's mass, and the page's cost in the number of runs.

Each test fails on the code before the fix (traceback, KeyError, a silent NaN, a wrong path)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
import trimesh

from ggn_bench.errors import GGNError
from ggn_bench.paths import REPO_DIR
from ggn_bench.store import TRIAL_SCHEMA, RunMeta, open_run
from tests.clirun import cli
from tests.scripts import load_script
from tests.test_robustness_38 import refused

ALLEGRO_DOF = 16


def write_run(root: Path, method: str = "heuristic", *, hand: str = "allegro", objects=("proc40/cube_medium",),
              grasps: int = 2, options: dict | None = None) -> Path:
    """A real run (written through the store) whose trials can be drawn: ``hand``'s joints, a
    palm 12 cm above the object; the first trial of each pair succeeds."""
    meta = RunMeta(method=method, method_version="1", options=options or {}, protocol={"threshold_m": 0.02},
                   protocol_hash="p0", seed=0, grasps=grasps)
    run = open_run(root, meta)
    for obj in objects:
        ok = np.arange(grasps) == 0
        rows = pd.DataFrame({
            "run_id": run.run_id, "method": method, "hand": hand, "hand_hash": "h", "object": obj,
            "object_hash": "o", "protocol_hash": "p0", "seed": 0, "grasp_index": np.arange(grasps),
            "palm_pose": [[0.0, 0.0, 0.12, 0.0, 1.0, 0.0, 0.0]] * grasps, "q": [[0.1] * ALLEGRO_DOF] * grasps,
            "seconds_per_grasp": 0.01, "success": ok, "final_displacement_m": np.where(ok, 0.0, 0.1),
            "squeeze_displacement_m": 0.0, "penetration_mm": 1.0, "contact_links": 3, "sim_seconds": 0.1,
            "failure": None, "sim_backend": "sapien", "stopped_at_step": None,
        }, columns=TRIAL_SCHEMA.names)
        run.write_chunk(hand, obj, rows)
    return run.path


# ---- cause 4: a checkpoint whose header matches but whose keys do not ------------------------------
def _dro():
    from baselines.dro_grasp.checkpoint import load_model, save_checkpoint
    from baselines.dro_grasp.config import cpu_budget
    from baselines.dro_grasp.network import build_model

    return "dro_config", "emb_dim", load_model, lambda p: save_checkpoint(
        p, build_model(cpu_budget(), seed=0), budget="cpu", hands={"allegro": "h"}, data_hash="d", step=0)


def _tro():
    from baselines.tro_grasp.checkpoint import load_model, save_checkpoint
    from baselines.tro_grasp.config import cpu_budget
    from baselines.tro_grasp.network import build_model

    return "tro_config", "width", load_model, lambda p: save_checkpoint(
        p, build_model(cpu_budget(), seed=0), budget="cpu", hands={"allegro": "h"}, data_hash="d", step=0)


def _ggn():
    from ggn_bench.graspgraphnet.checkpoint import load_checkpoint, save_checkpoint
    from ggn_bench.graspgraphnet.config import ModelConfig
    from ggn_bench.graspgraphnet.model import GraspGraphNet

    return "model_config", "hidden", load_checkpoint, lambda p: save_checkpoint(
        p, GraspGraphNet(ModelConfig(hidden=32)), hands={"allegro": "h"}, data_hash="d", step=0)


METHODS = {"dro_grasp": _dro, "tro_grasp": _tro, "graspgraphnet": _ggn}


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> dict[str, tuple[str, str, object, dict]]:
    """Per method: (config key, an int config field, its load function, a valid checkpoint dict)."""
    out = {}
    for name, make in METHODS.items():
        key, field, load, save = make()
        path = tmp_path_factory.mktemp(name) / "ok.pt"
        save(path)
        load(path)  # the untouched file loads
        out[name] = (key, field, load, torch.load(path, weights_only=True))
    return out


def _drop(doc, key):
    doc.pop(key)


CASES = {  # case -> (change to the checkpoint dict, the message expected after "<file>: ")
    "no weights": (lambda d, k, f: _drop(d, "model"), r"checkpoint without 'model'"),
    "weights a list": (lambda d, k, f: d.__setitem__("model", [1, 2]), r"'model' must be a mapping, got list"),
    "a weight a string": (lambda d, k, f: d["model"].__setitem__(next(iter(d["model"])), "x"),
                          r"'model\[[^]]+\]' must be a tensor, got str 'x'"),
    "no config": (lambda d, k, f: _drop(d, k), r"checkpoint without '{key}'"),
    "a config field missing": (lambda d, k, f: _drop(d[k], f), r"'{key}' lacks '{field}'"),
    "a config field mistyped": (lambda d, k, f: d[k].__setitem__(f, "abc"),
                                r"'{key}\.{field}' must be an integer, got str 'abc'"),
    "step a string": (lambda d, k, f: d.__setitem__("step", "abc"), r"'step' must be an integer, got str 'abc'"),
    "hands a list": (lambda d, k, f: d.__setitem__("hands", ["allegro"]), r"'hands' must be a mapping, got list"),
    "a settings list": (lambda d, k, f: d.__setitem__("train_config", [1]), r"'train_config' must be a mapping"),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("method", list(METHODS))
def test_a_checkpoint_with_missing_or_mistyped_keys_is_one_line_naming_file_and_key(checkpoints, tmp_path,
                                                                                       method, case):
    key, field, load, good = checkpoints[method]
    change, expected = CASES[case]
    doc = {k: (dict(v) if isinstance(v, dict) else v) for k, v in good.items()}
    change(doc, key, field)
    path = tmp_path / f"{case.replace(' ', '_')}.pt"
    torch.save(doc, path)
    with pytest.raises(GGNError) as info:
        load(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    assert re.search(expected.format(key=key, field=field), message), message


@pytest.mark.parametrize("key", ["hands", "data_hash", "step"])
def test_graspgraphnet_needs_what_its_loader_reads(checkpoints, tmp_path, key):
    *_, load, good = checkpoints["graspgraphnet"]
    doc = dict(good)
    doc.pop(key)
    torch.save(doc, tmp_path / "c.pt")
    with pytest.raises(GGNError, match=rf"c\.pt: a GraspGraphNet checkpoint without '{key}'"):
        load(tmp_path / "c.pt")


def test_a_damaged_checkpoint_is_one_line_through_run(capsys, checkpoints, tmp_path):
    *_, good = checkpoints["graspgraphnet"]
    doc = dict(good)
    doc.pop("model")
    torch.save(doc, tmp_path / "c.pt")
    line = refused(capsys, "run", "-m", "graspgraphnet", "--opt", f"checkpoint={tmp_path / 'c.pt'}",
                   "--objects", "proc40/cube_medium", "--hand", "allegro", "--out", str(tmp_path / "out"))
    assert f"{tmp_path / 'c.pt'}: a GraspGraphNet checkpoint without 'model'" in line


# ---- cause 4: the page of a run whose meta.json was edited after the run ---------------------------
def test_the_page_of_a_renamed_and_edited_run_is_written(capsys, tmp_path):
    run = write_run(tmp_path / "runs", options={"steps": 3})
    meta = json.loads((run / "meta.json").read_text())
    meta["options"] = {"steps": 5}  # edited after the run: its id no longer matches the rows'
    del meta["resolved_options"]
    (run / "meta.json").write_text(json.dumps(meta))
    run.rename(run.parent / "renamed")
    code, _, md_err = cli(capsys, "report", str(tmp_path / "runs"))
    assert code == 0, md_err
    page = tmp_path / "r.html"
    code, _, err = cli(capsys, "report", str(tmp_path / "runs"), "--format", "html", "--out", str(page),
                       "--renders", "1", "--max-3d", "1")
    assert code == 0 and "Traceback" not in err, err
    text = page.read_text()
    assert "which is neither a run folder here nor the id of one&#x27;s meta.json" in text  # drill and viewer
    assert text.count("not drawn: its rows name run") == 1 and "not shown: its rows name run" in text


# ---- cause 4: a name with $...$ (matplotlib's mathtext) -------------------------------------------------
MATH = r"$\frac$ x"


def test_a_mathtext_name_draws_in_plots_the_page_and_render(capsys, tmp_path):
    run = write_run(tmp_path / "runs", method=MATH)
    code, _, err = cli(capsys, "report", str(run), "--plots", str(tmp_path / "plots"))
    assert code == 0 and (tmp_path / "plots" / "success.png").is_file(), err
    code, _, err = cli(capsys, "report", str(run), "--format", "html", "--out", str(tmp_path / "r.html"),
                       "--renders", "1", "--max-3d", "0")
    assert code == 0 and "1 drawn" in err, err
    # render's --out without .png writes NAME.png, and says so (it printed NAME before)
    code, _, err = cli(capsys, "render", str(run), "--hand", "allegro", "--object", "proc40/cube_medium",
                       "--count", "1", "--out", str(tmp_path / "drawn"))
    assert code == 0, err
    assert (tmp_path / "drawn.png").is_file() and not (tmp_path / "drawn").exists()
    assert f"wrote {tmp_path / 'drawn.png'} (1 grasps)" in err


def test_every_text_of_a_figure_is_drawn_as_written(tmp_path):
    from matplotlib.figure import Figure
    from matplotlib.text import Text

    from ggn_bench.figures import save_png

    fig = Figure()
    ax = fig.add_subplot()
    ax.bar([0, 1], [1, 2], label=MATH)
    ax.set_xticks([0, 1], [MATH, "$x$"])
    ax.legend()
    fig.suptitle(MATH)
    assert save_png(fig, tmp_path / "f.png", 50) == tmp_path / "f.png"
    assert all(not t.get_parse_math() for t in fig.findobj(Text))


# ---- cause 5: every numeric option has a range, NaN and infinity in none -------------------------------
def numeric_options() -> list[tuple[tuple[str, ...], str, type]]:
    """(command path, flag, int or float) of every numeric option of the command line."""
    from typer.main import get_command

    from ggn_bench.cli import build_app

    def walk(cmd, path=()):
        if hasattr(cmd, "commands"):
            for name, sub in cmd.commands.items():
                yield from walk(sub, (*path, name))
            return
        for p in cmd.params:
            kind = p.type_descriptor.annotation
            if p.param_type_name == "option" and kind in (int, float):
                yield path, p.opts[0], kind

    return sorted(walk(get_command(build_app())))


FLOATS = [(path, flag) for path, flag, kind in numeric_options() if kind is float]


def test_every_numeric_option_declares_a_range():
    from typer.main import get_command

    from ggn_bench.cli import build_app

    root = get_command(build_app())
    unranged = []
    for path, flag, _ in numeric_options():
        cmd = root
        for name in path:
            cmd = cmd.commands[name]
        p = next(p for p in cmd.params if p.opts[0] == flag)
        if p.callback is None and p.min is None and p.max is None:
            unranged.append(f"{' '.join(path)} {flag}")
    assert not unranged, unranged
    assert len(FLOATS) >= 15  # the walk found the options (train's, run's, objects', data's, verify's)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
@pytest.mark.parametrize("path, flag", FLOATS, ids=[f"{' '.join(p)} {f}" for p, f in FLOATS])
def test_no_float_option_takes_nan_or_infinity(capsys, tmp_path, path, flag, value):
    positional = {"verify": [str(tmp_path)], "objects show": ["proc40/cube"], "data import-cmap": [str(tmp_path)],
                  "check": [str(tmp_path)]}.get(" ".join(path), [])
    line = refused(capsys, *path, *positional, f"{flag}={value}")
    assert flag in line, line
    assert not [p for p in tmp_path.iterdir()]


@pytest.mark.parametrize("args, needle", [
    (["train", "graspgraphnet", "--lr", "nan"], "--lr must be a positive number, got nan"),
    (["train", "graspgraphnet", "--cone-deg", "181"], "--cone-deg must be a number in [0, 180] (degrees), got 181"),
    (["train", "graspgraphnet", "--objects-per-batch", "0"], "--objects-per-batch must be an integer >= 1, got 0"),
    (["train", "tro_grasp", "--seed", "-1"], "--seed must be an integer in [0, 4294967295], got -1"),
    (["run", "-m", "heuristic", "--time-limit", "inf"], "--time-limit must be a positive number (seconds), got inf"),
    (["data", "synth", "--hands", "allegro", "--objects", "proc40", "--out", "OUT", "--seed", "-2"],
     "--seed must be an integer in [0, 4294967295], got -2"),
    (["objects", "show", "proc40/cube", "--scale", "nan"], "--scale must be a positive number, got nan"),
    (["run", "-m", "heuristic", "--opt", "standoff=.nan"], "--opt standoff must be a finite number, got nan"),
])
def test_the_message_names_the_option_the_range_and_the_value(capsys, tmp_path, args, needle):
    args = [str(tmp_path / "out") if a == "OUT" else a for a in args]
    assert needle in refused(capsys, *args, *(["--out", str(tmp_path / "run")] if args[0] in ("run", "train") else []))
    assert not (tmp_path / "out").exists() and not (tmp_path / "run").exists()


def test_a_range_in_a_config_is_the_command_lines():
    from ggn_bench.objects import load_object
    from ggn_bench.ranges import Range
    from ggn_bench.training.config import RunConfig

    assert 0 in Range(0) and 0 not in Range(0, low_open=True) and math.nan not in Range() and True not in Range()
    with pytest.raises(GGNError, match=r"^--max-minutes must be a number >= 0 \(minutes\), got inf$"):
        RunConfig(max_minutes=math.inf)
    with pytest.raises(GGNError, match=r"^density must be a positive number \(kg/m\^3\), got nan$"):
        load_object("proc40/cube", density=math.nan)


# ---- cause 6: graspgraphnet's options ------------------------------------------------------------------
@pytest.mark.parametrize("opt, needle", [
    ("stepz=3", "method 'graspgraphnet': unknown option 'stepz'; did you mean 'steps'? (it takes: allow_unseen_hands, "
                "checkpoint, direct_regression, no_cross_attention, no_world_edges, refine, standoff, "
                "static_world_edges, steps, threads)"),
    ("standoff=[0.02,0.04,0.06]", "--opt standoff=[0.02, 0.04, 0.06]: expected a list of 2 values"),
    ("standoff=0.03", "--opt standoff=0.03: expected a list of 2 values"),
    ("standoff=[0.02,abc]", "--opt standoff[1]='abc': expected a number"),
])
def test_graspgraphnet_options_are_checked_before_any_work(capsys, tmp_path, opt, needle):
    line = refused(capsys, "run", "-m", "graspgraphnet", "--opt", opt, "--out", str(tmp_path))
    assert needle in line, line
    assert not list(tmp_path.iterdir())


def test_a_start_generators_options_are_checked_before_the_dataset_is_made(capsys, tmp_path):
    out = tmp_path / "ds"
    line = refused(capsys, "data", "synth", "--hands", "allegro", "--objects", "proc40/cube", "--out", str(out),
                   "--recipe", "learned", "--start-opt", "stepz=2")
    assert "method 'graspgraphnet': unknown option 'stepz'; did you mean 'steps'?" in line
    assert not out.exists()  # the workers that build the generator never started


def test_a_fixed_size_option_is_a_tuple_of_its_types():
    from ggn_bench.generators.registry import check_options
    from ggn_bench.graspgraphnet.generator import GraspGraphNetGenerator, checked_standoff

    assert check_options("graspgraphnet", GraspGraphNetGenerator, {"standoff": [0, 0.05]}) == {"standoff": (0.0, 0.05)}
    assert check_options("graspgraphnet", GraspGraphNetGenerator, {"standoff": None}) == {"standoff": None}
    with pytest.raises(GGNError, match=r"standoff \[low, high\] must have low <= high, got \[0\.06, 0\.02\]"):
        checked_standoff((0.06, 0.02))
    with pytest.raises(GGNError, match=r"standoff must be a number in \[0, 0\.5\) \(metres\), got 2"):
        checked_standoff((0.0, 2.0))


# ---- cause 6: a URDF whose links are f0, f1 -----------------------------------------------------------
TWO_FINGERS = """<?xml version="1.0"?>
<robot name="two">
  <link name="palm"><collision><geometry><box size="0.08 0.08 0.02"/></geometry></collision></link>
  <link name="f0"><collision><origin xyz="0 0 0.02"/><geometry><box size="0.02 0.02 0.04"/></geometry></collision></link>
  <link name="f1"><collision><origin xyz="0 0 0.02"/><geometry><box size="0.02 0.02 0.04"/></geometry></collision></link>
  <joint name="j0" type="revolute"><parent link="palm"/><child link="f0"/><origin xyz="0.03 0 0.01"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="j1" type="revolute"><parent link="palm"/><child link="f1"/><origin xyz="-0.03 0 0.01"/>
    <axis xyz="0 -1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
</robot>
"""  # noqa: E501


def test_a_urdf_with_links_f0_f1_is_checked_and_added_without_a_spec(capsys, tmp_path, monkeypatch):
    from ggn_bench.hands import registry

    monkeypatch.setenv("GGN_BENCH_HANDS", str(tmp_path / "user-hands"))
    registry._load_hand_cached.cache_clear()
    urdf = tmp_path / "two.urdf"
    urdf.write_text(TWO_FINGERS)
    code, out, err = cli(capsys, "hands", "check", str(urdf))
    assert code == 0 and "2 fingers" in out, err
    code, out, err = cli(capsys, "hands", "add", "two", "--urdf", str(urdf))
    assert code == 0 and "registered 'two'" in out, err
    spec = registry.get_spec("two")
    assert [(f.id, f.name, f.root_joint) for f in spec.fingers] == [("F1", "f0", "j0"), ("F2", "link_f1", "j1")]
    assert registry.get_spec("two_wo_f2").removed_fingers == ("F2",)
    assert registry.finger_names(["F2", "f1", "thumb", "Thumb"]) == ["link_F2", "link_f1", "thumb", "link_Thumb"]
    registry._load_hand_cached.cache_clear()


# ---- cause 6: where user hands live is documented -------------------------------------------------------
def test_the_user_hands_folder_and_its_variable_are_documented(monkeypatch, tmp_path):
    from ggn_bench import paths

    monkeypatch.delenv("GGN_BENCH_HANDS", raising=False)
    monkeypatch.delenv("GGN_BENCH_CACHE", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert paths.user_hands_dir() == tmp_path / ".cache" / "ggn-bench-hands"
    for doc in ("README.md", "docs/hands.md"):
        text = (REPO_DIR / doc).read_text()
        assert "GGN_BENCH_HANDS" in text and "~/.cache/ggn-bench-hands" in text, doc
    assert "docs/hands.md" in (REPO_DIR / "README.md").read_text()


# ---- cause 6: an open mesh's mass ------------------------------------------------------------------------
def test_an_open_mesh_whose_parts_are_a_shell_is_said_so(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("GGN_BENCH_CACHE", str(tmp_path / "cache"))
    box = trimesh.creation.box((0.1, 0.08, 0.06))
    closed = tmp_path / "closed.stl"
    box.export(closed)
    box.update_faces(np.arange(len(box.faces)) >= 2)  # one side removed: open
    box.remove_unreferenced_vertices()
    open_box = tmp_path / "open.stl"
    box.export(open_box)
    code, out, err = cli(capsys, "objects", "show", str(open_box), "--json")
    assert code == 0, err
    shown = json.loads(out)
    assert not shown["watertight"] and shown["mass_warning"]
    warning = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warning) == 1 and f"{open_box}: the mesh is open (not watertight)" in warning[0]
    assert "CoACD made a shell of the open surface" in warning[0]
    code, out, err = cli(capsys, "objects", "show", str(closed), "--json")
    assert code == 0 and json.loads(out)["mass_warning"] is None and "warning" not in err


def test_the_open_shell_rule():
    from ggn_bench.objects.process import MIN_OPEN_FILL, open_shell_warning

    cube = trimesh.creation.box((0.1, 0.1, 0.1))
    assert open_shell_warning("m", True, [cube], 1e-9) is None  # a closed mesh: its parts are its volume
    assert open_shell_warning("m", False, [cube], 1e-3) is None
    assert open_shell_warning("m", False, [cube], 1e-3 * MIN_OPEN_FILL * 1.01) is None
    assert "5.0x less" in open_shell_warning("m", False, [cube], 2e-4)


# ---- cause 7: the page's cost in the number of runs -----------------------------------------------------
def _bench_script():
    """scripts/measurements/bench_report_scale.py as a module (scripts/ is no package)."""
    return load_script(REPO_DIR / "scripts" / "measurements" / "bench_report_scale.py")


def test_the_scale_bench_runs_at_a_small_size(tmp_path):
    bench = _bench_script()
    root = tmp_path / "runs"
    bench.make_runs(root, 12, 2)
    timings = [bench.time_report(root, fmt, tmp_path, 12) for fmt in bench.FORMATS]
    assert [t.code for t in timings] == [0, 0]
    assert "| 12 |" in bench.table(timings)
    page = (tmp_path / "report.html").read_text()
    assert page.count('class="drill"') == 24  # 12 runs x 2 objects, one drill-down each


def test_the_page_groups_trials_once_and_keeps_its_order(tmp_path):
    from ggn_bench.page.build import _pairs, one_chunk, page_trials
    from ggn_bench.store import find_runs, load_results

    bench = _bench_script()
    bench.make_runs(tmp_path, 12, 3)
    df, metas = load_results(find_runs([tmp_path]))
    assert df["hand"].array._pa_array.num_chunks == 24  # one per chunk file: what made the page quadratic
    fast = one_chunk(df)
    assert fast.equals(df) and fast["hand"].array._pa_array.num_chunks == 1
    trials = page_trials(fast, metas)
    pairs = _pairs(trials)
    labels = [label for label, _, _ in pairs]
    assert len(pairs) == 12 and labels.index("method0 [steps=2]") == labels.index("method0 [steps=1]") + 1
    for label, hand, objects in pairs:
        rate = trials[(trials["label"] == label) & (trials["hand"] == hand)].groupby("object")["ok"].mean()
        assert objects == sorted(rate.index, key=lambda o: (-rate[o], o))


def test_figures_of_many_rows_draw_the_first_few_and_say_so(tmp_path):
    from ggn_bench.report.frame import trials_frame
    from ggn_bench.report.plots import MOST_LABELS, _shown_labels
    from ggn_bench.store import find_runs, load_results

    bench = _bench_script()
    bench.make_runs(tmp_path, MOST_LABELS + 6, 1)
    df, metas = load_results(find_runs([tmp_path]))
    labels, note = _shown_labels(trials_frame(df, metas))
    assert len(labels) == MOST_LABELS and f"the first {MOST_LABELS} of {MOST_LABELS + 6} rows" in note
