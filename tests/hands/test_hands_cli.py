"""`ggn-bench hands ...`: listing, JSON, ablation bytes, user hands, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.clirun import cli

TOY_URDF = """<?xml version="1.0"?>
<robot name="toy">
  <link name="palm"><collision><geometry><box size="0.08 0.08 0.02"/></geometry></collision></link>
  <link name="a1"><collision><origin xyz="0 0 0.02"/><geometry><box size="0.02 0.02 0.04"/></geometry></collision></link>
  <link name="a2"><collision><origin xyz="0 0 0.02"/><geometry><box size="0.02 0.02 0.04"/></geometry></collision></link>
  <link name="b1"><collision><origin xyz="0 0 0.02"/><geometry><box size="0.02 0.02 0.04"/></geometry></collision></link>
  <link name="b2"><collision><origin xyz="0 0 0.02"/><geometry><box size="0.02 0.02 0.04"/></geometry></collision></link>
  <joint name="ja1" type="revolute"><parent link="palm"/><child link="a1"/><origin xyz="0.03 0 0.01"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="ja2" type="revolute"><parent link="a1"/><child link="a2"/><origin xyz="0 0 0.04"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="jb1" type="revolute"><parent link="palm"/><child link="b1"/><origin xyz="-0.03 0 0.01"/><axis xyz="0 -1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="jb2" type="revolute"><parent link="b1"/><child link="b2"/><origin xyz="0 0 0.04"/><axis xyz="0 -1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/>{mimic}</joint>
</robot>
"""  # noqa: E501



def write(tmp_path: Path, text: str, name: str = "hand.urdf") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def assert_one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    text = " ".join(err.split())  # rich may wrap long lines
    for n in needles:
        assert n in text, (n, err)


def test_list_json_has_eleven_hands_with_sizes(capsys):
    code, out, _ = cli(capsys, "hands", "list", "--json")
    assert code == 0
    rows = json.loads(out)
    by_name = {r["name"]: r for r in rows}
    assert len(rows) == 11
    assert by_name["allegro"]["dof"] == 16 and by_name["barrett"]["dof"] == 4
    assert by_name["shadow"]["dof"] == 22 and by_name["leap"]["dof"] == 16
    assert by_name["allegro_wo_f2"]["dof"] == 12 and by_name["shadow_wo_f4"]["dof"] == 17
    for r in rows:
        assert Path(r["urdf"]).is_file()
        assert len(r["actuated_joints"]) == r["dof"]
        assert all(j["lower"] <= j["upper"] for j in r["actuated_joints"])


def test_list_table_and_show(capsys):
    code, out, _ = cli(capsys, "hands", "list")
    assert code == 0 and "allegro_wo_f3" in out and "shadow_wo_f1" in out
    code, out, _ = cli(capsys, "hands", "show", "barrett")
    assert code == 0 and "bh_j32_joint" in out
    code, out, _ = cli(capsys, "hands", "show", "allegro_wo_f2", "--json")
    s = json.loads(out)
    assert [f["id"] for f in s["fingers"]] == ["F1", "F3", "F4"]
    assert "joint_4.0" not in [j["name"] for j in s["actuated_joints"]]


def test_ablate_writes_identical_bytes(capsys, tmp_path):
    outs = []
    for k in range(2):
        d = tmp_path / f"run{k}"
        code, out, err = cli(capsys, "hands", "ablate", "allegro", "--remove", "F2", "--out", str(d))
        assert code == 0, err
        outs.append({p.name: p.read_bytes() for p in (d / "allegro_wo_f2").iterdir()})
    assert outs[0] == outs[1]
    assert set(outs[0]) == {"allegro_wo_f2.urdf", "spec.yaml"}
    code, out, err = cli(capsys, "hands", "check", str(tmp_path / "run0" / "allegro_wo_f2" / "spec.yaml"))
    assert code == 0 and "12 actuated DoF" in " ".join(out.split())


def test_user_hand_add_show_remove(capsys, tmp_path):
    urdf = write(tmp_path, TOY_URDF.format(mimic=""))
    code, out, err = cli(capsys, "hands", "add", "toyhand", "--urdf", str(urdf))
    assert code == 0, err
    code, out, _ = cli(capsys, "hands", "show", "toyhand", "--json")
    s = json.loads(out)
    assert s["dof"] == 4 and len(s["fingers"]) == 2
    code, out, err = cli(capsys, "hands", "show", "toyhand_wo_f1", "--json")
    assert code == 0, err
    assert json.loads(out)["dof"] == 2
    code, _, _ = cli(capsys, "hands", "remove", "toyhand")
    assert code == 0
    code, _, err = cli(capsys, "hands", "show", "toyhand")
    assert_one_line_error(code, err, "unknown hand 'toyhand'")


def test_check_counts_mimic(capsys, tmp_path):
    urdf = write(tmp_path, TOY_URDF.format(mimic='<mimic joint="jb1" multiplier="0.5"/>'))
    code, out, err = cli(capsys, "hands", "check", str(urdf))
    assert code == 0, err
    assert "3 actuated DoF, 1 mimic" in " ".join(out.split())


BAD_URDFS = {
    "malformed": (TOY_URDF.format(mimic="").replace("</link>\n  <link name=\"a2\">", "\n  <link name=\"a2\">", 1),
                  ["hand.urdf:", "malformed XML"]),
    "missing_mesh": (TOY_URDF.format(mimic="").replace('<box size="0.08 0.08 0.02"/>',
                                                       '<mesh filename="meshes/nothere.obj"/>'),
                     ["hand.urdf:3", "mesh file not found", "nothere.obj"]),
    "no_limits": (TOY_URDF.format(mimic="").replace('<limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>\n'
                                                    '  <joint name="ja2"', '</joint>\n  <joint name="ja2"'),
                  ["hand.urdf:8", "revolute joint 'ja1' has no <limit"]),
    "cycle": (TOY_URDF.format(mimic="").replace('<parent link="palm"/><child link="a1"/>',
                                                '<parent link="a2"/><child link="a1"/>'),
              ["hand.urdf", "kinematic cycle"]),
    "duplicate_link": (TOY_URDF.format(mimic="").replace('<link name="b2">', '<link name="b1">'),
                       ["hand.urdf:7", "duplicate link name 'b1'"]),
    "duplicate_joint": (TOY_URDF.format(mimic="").replace('name="jb2"', 'name="jb1"'),
                        ["hand.urdf:11", "duplicate joint name 'jb1'"]),
    "unknown_link": (TOY_URDF.format(mimic="").replace('<child link="b2"/>', '<child link="b3"/>'),
                     ["hand.urdf:11", "child link 'b3' is not defined"]),
}


@pytest.mark.parametrize("case", sorted(BAD_URDFS))
def test_bad_urdf_gives_one_line_error(capsys, tmp_path, case):
    text, needles = BAD_URDFS[case]
    urdf = write(tmp_path, text)
    code, _, err = cli(capsys, "hands", "check", str(urdf))
    assert_one_line_error(code, err, *needles)
    code, _, err = cli(capsys, "hands", "add", f"bad_{case}", "--urdf", str(urdf))
    assert_one_line_error(code, err, "hand.urdf")


def test_unknown_hand_and_finger(capsys):
    code, _, err = cli(capsys, "hands", "show", "robotiq")
    assert_one_line_error(code, err, "unknown hand 'robotiq'", "allegro")
    code, _, err = cli(capsys, "hands", "ablate", "allegro", "--remove", "F9")
    assert_one_line_error(code, err, "no finger 'F9'", "F4 (thumb)")
    code, _, err = cli(capsys, "hands", "show", "allegro_wo_f7")
    assert_one_line_error(code, err, "no finger 'F7'")


def test_spec_with_joint_not_in_urdf(capsys, tmp_path):
    urdf = write(tmp_path, TOY_URDF.format(mimic=""))
    spec = write(tmp_path, (
        "name: toy\nurdf: hand.urdf\nfingers:\n"
        "  - {id: F1, name: a, root_joint: ja1, tip_link: a2}\n"
        "  - {id: F2, name: b, root_joint: jX, tip_link: b2}\n"
        "abduction_joints: [ja9]\n"
    ), "spec.yaml")
    assert urdf.exists()
    code, _, err = cli(capsys, "hands", "check", str(spec))
    assert_one_line_error(code, err, "spec.yaml", "finger root joints not in hand.urdf: jX")


def test_spec_bad_yaml(capsys, tmp_path):
    spec = write(tmp_path, "name: toy\nurdf: [unclosed\n", "spec.yaml")
    code, _, err = cli(capsys, "hands", "check", str(spec))
    assert_one_line_error(code, err, "spec.yaml:", "not valid YAML")


def test_usage_error_is_not_a_traceback(capsys):
    code, _, err = cli(capsys, "hands", "list", "--bogus")
    assert code == 2 and "Traceback" not in err and "--bogus" in err
