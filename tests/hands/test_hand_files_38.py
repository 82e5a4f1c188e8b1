"""Issue 38: hand files users bring (a mesh without triangles, a spec that is not UTF-8) are one
line naming the file, one such user hand never breaks the others, and ``hands add`` never
replaces a registered hand unasked."""

from __future__ import annotations

import json

from ggn_bench.hands import registry
from tests.hands.test_hand_input_errors import (
    FINGERS,
    GOOD_URDF,
    _own_user_hands,
    one_line_error,
    plant_user_hand,
)
from tests.hands.test_hands_cli import cli, write

__all__ = ["_own_user_hands"]  # the fixture: a user-hands folder of this test's own

MESH_LINK = '<link name="a2"><collision><geometry><mesh filename="empty.obj"/></geometry></collision></link>'
BOX_LINK = ('<link name="a2"><collision><origin xyz="0 0 0.02"/><geometry><box size="0.02 0.02 0.04"/>'
            '</geometry></collision></link>')


def test_a_collision_mesh_without_triangles_is_one_line(capsys, tmp_path):
    assert BOX_LINK in GOOD_URDF
    urdf = write(tmp_path, GOOD_URDF.replace(BOX_LINK, MESH_LINK))
    (tmp_path / "empty.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")  # vertices, no faces
    code, _, err = cli(capsys, "hands", "check", str(urdf))
    one_line_error(code, err, str(urdf), "link 'a2'", "empty.obj", "no triangles")


def test_a_user_hand_with_an_empty_mesh_does_not_break_hands_list(capsys, tmp_path):
    spec = plant_user_hand(tmp_path, "toyempty", "name: toyempty\nurdf: hand.urdf\n" + FINGERS)
    (tmp_path / "hand.urdf").write_text(GOOD_URDF.replace(BOX_LINK, MESH_LINK))
    (tmp_path / "empty.obj").write_text("v 0 0 0\n")
    code, out, err = cli(capsys, "hands", "list", "--json")
    assert code == 0, err
    rows = {r["name"]: r for r in json.loads(out)}
    assert rows["allegro"]["dof"] == 16 and "no triangles" in rows["toyempty"]["error"]
    code, out, err = cli(capsys, "hands", "list")
    assert code == 0 and "shadow" in out and "Traceback" not in err
    broken = [line for line in err.splitlines() if "toyempty" in line]
    assert len(broken) == 1 and "no triangles" in " ".join(err.split()), err
    assert spec.is_file()


def test_a_spec_that_is_not_utf8_is_one_line_and_breaks_no_other_hand(capsys, tmp_path):
    spec = plant_user_hand(tmp_path, "toylatin", "name: toylatin\nurdf: hand.urdf\n" + FINGERS)
    spec.write_bytes(spec.read_bytes() + "description: caf\xe9\n".encode("latin-1"))
    code, _, err = cli(capsys, "hands", "check", str(spec))
    one_line_error(code, err, str(spec), "not UTF-8")
    assert registry.hand_names("base") == ["allegro", "barrett", "leap", "shadow"]
    code, out, err = cli(capsys, "hands", "list", "--json")
    assert code == 0, err
    rows = {r["name"]: r for r in json.loads(out)}
    assert rows["shadow"]["dof"] > 0 and "not UTF-8" in rows["toylatin"]["error"]


def test_hands_add_refuses_to_replace_a_user_hand_without_force(capsys, tmp_path):
    urdf = write(tmp_path, GOOD_URDF)
    code, _, err = cli(capsys, "hands", "add", "toytwice", "--urdf", str(urdf))
    assert code == 0, err
    spec = tmp_path / "user-hands" / "toytwice" / "spec.yaml"
    before = spec.read_bytes()
    other = tmp_path / "spec.yaml"
    other.write_text("name: toytwice\nurdf: hand.urdf\ndescription: another\n" + FINGERS)
    code, _, err = cli(capsys, "hands", "add", "toytwice", "--urdf", str(urdf), "--spec", str(other))
    one_line_error(code, err, str(spec), "registered already", "--force")
    assert spec.read_bytes() == before
    code, _, err = cli(capsys, "hands", "add", "toytwice", "--urdf", str(urdf), "--spec", str(other), "--force")
    assert code == 0, err
    assert "another" in spec.read_text()
