"""Bad hand descriptions (URDF + spec.yaml) from a user probe: each is one line naming the
file (and line, field or finger) with exit code 2, and one broken user hand never breaks the
others."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ggn_bench import errors
from ggn_bench.errors import HandError, URDFError
from ggn_bench.hands import registry
from ggn_bench.hands.model import HandModel
from ggn_bench.hands.spec import FingerSpec, load_spec
from ggn_bench.hands.urdf import read_urdf_tree
from tests.hands.test_hands_cli import TOY_URDF, cli, write

GOOD_URDF = TOY_URDF.format(mimic="")
FINGERS = (
    "fingers:\n"
    "  - {id: F1, name: a, root_joint: ja1, tip_link: a2}\n"
    "  - {id: F2, name: b, root_joint: jb1, tip_link: b2}\n"
)
GOOD_SPEC = "name: toy\nurdf: hand.urdf\n" + FINGERS


@pytest.fixture(autouse=True)
def _own_user_hands(tmp_path, monkeypatch):
    """A user-hands folder of this test's own (the shipped hands and their variants are shared)."""
    monkeypatch.setenv("GGN_BENCH_HANDS", str(tmp_path / "user-hands"))
    monkeypatch.setattr(errors, "_warned", set())  # each test sees its own warnings
    registry._load_hand_cached.cache_clear()


def one_line_error(code: int, err: str, *needles: str) -> str:
    """The CLI failed with exit code 2 and one stderr line (no traceback) holding ``needles``."""
    assert code == 2, err
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], (n, err)
    return lines[0]


def user_hands(tmp_path: Path) -> list[str]:
    folder = tmp_path / "user-hands"
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


# ---- D5: non-numeric or non-finite numbers in a URDF ------------------------------------------
LIMIT_JA1 = '<limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>\n  <joint name="ja2"'
MIMIC = '<mimic joint="jb1" multiplier="0.5" offset="0.1"/>'
INERTIAL = ('<link name="palm"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/>'
            '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>')

# case: (old text, new text, line of the bad element, owner, attribute shown)
BAD_NUMBERS = {
    "limit_upper_abc": (LIMIT_JA1, LIMIT_JA1.replace('upper="1.5"', 'upper="abc"'), 8, "joint 'ja1'", 'upper="abc"'),
    "limit_lower_nan": (LIMIT_JA1, LIMIT_JA1.replace('lower="0"', 'lower="nan"'), 8, "joint 'ja1'", 'lower="nan"'),
    "limit_effort_inf": (LIMIT_JA1, LIMIT_JA1.replace('effort="1"', 'effort="inf"'), 8, "joint 'ja1'", 'effort="inf"'),
    "limit_velocity_word": (LIMIT_JA1, LIMIT_JA1.replace('velocity="1"', 'velocity="fast"'), 8, "joint 'ja1'",
                            'velocity="fast"'),
    "origin_xyz_word": ('<origin xyz="0 0 0.04"/>', '<origin xyz="0 zero 0.04"/>', 9, "joint 'ja2'",
                        'xyz="0 zero 0.04"'),
    "origin_xyz_nan": ('<origin xyz="0 0 0.04"/>', '<origin xyz="0 nan 0.04"/>', 9, "joint 'ja2'", 'xyz="0 nan 0.04"'),
    "origin_rpy_short": ('<origin xyz="0 0 0.04"/>', '<origin xyz="0 0 0.04" rpy="0 1"/>', 9, "joint 'ja2'",
                         'rpy="0 1"'),
    "axis_word": ('<axis xyz="0 1 0"/>', '<axis xyz="0 one 0"/>', 8, "joint 'ja1'", 'xyz="0 one 0"'),
    "mimic_multiplier": ('{mimic}', MIMIC.replace('multiplier="0.5"', 'multiplier="half"'), 11, "joint 'jb2'",
                         'multiplier="half"'),
    "mimic_offset_inf": ('{mimic}', MIMIC.replace('offset="0.1"', 'offset="-inf"'), 11, "joint 'jb2'", 'offset="-inf"'),
    "mass_word": ('<link name="palm">', INERTIAL.replace('value="0.1"', 'value="heavy"'), 3, "link 'palm'",
                  'value="heavy"'),
    "inertia_nan": ('<link name="palm">', INERTIAL.replace('iyy="1e-4"', 'iyy="nan"'), 3, "link 'palm'", 'iyy="nan"'),
}


def bad_number_urdf(case: str) -> str:
    old, new, *_ = BAD_NUMBERS[case]
    text = TOY_URDF if old == "{mimic}" else GOOD_URDF
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize("case", sorted(BAD_NUMBERS))
def test_urdf_bad_number_is_one_line_error(capsys, tmp_path, case):
    _, _, line, owner, attr = BAD_NUMBERS[case]
    urdf = write(tmp_path, bad_number_urdf(case))
    with pytest.raises(URDFError) as exc:
        read_urdf_tree(urdf)
    assert exc.value.line == line
    assert owner in exc.value.problem and attr in exc.value.problem
    needles = (f"hand.urdf:{line}:", owner, attr)
    code, _, err = cli(capsys, "hands", "check", str(urdf))
    one_line_error(code, err, *needles)
    code, _, err = cli(capsys, "hands", "add", "toynum", "--urdf", str(urdf))
    one_line_error(code, err, *needles)
    assert user_hands(tmp_path) == []


def test_urdf_good_numbers_still_pass(capsys, tmp_path):
    text = TOY_URDF.replace('<link name="palm">', INERTIAL, 1).format(mimic=MIMIC)
    urdf = write(tmp_path, text)
    code, out, err = cli(capsys, "hands", "check", str(urdf))
    assert code == 0, err
    assert "3 actuated DoF, 1 mimic" in " ".join(out.split())


# ---- D6: spec fields of the wrong type or shape -----------------------------------------------
# case: (spec text, field named in the message)
BAD_FIELDS = {
    "palm_xyz_word": (GOOD_SPEC + "palm_frame: {xyz: [0, zero, 0.01]}\n", "'palm_frame.xyz'"),
    "palm_rpy_mapping": (GOOD_SPEC + "palm_frame: {rpy: {r: 0}}\n", "'palm_frame.rpy'"),
    "palm_frame_list": (GOOD_SPEC + "palm_frame: [0, 0, 0]\n", "'palm_frame'"),
    "fingers_int": ("name: toy\nurdf: hand.urdf\nfingers: 42\n", "'fingers'"),
    "finger_not_mapping": ("name: toy\nurdf: hand.urdf\nfingers: [ja1, jb1]\n", "'fingers[0]'"),
    "finger_root_joint_list": (GOOD_SPEC.replace("root_joint: jb1", "root_joint: [jb1]"), "'fingers[1].root_joint'"),
    "finger_tip_point_word": (GOOD_SPEC.replace("tip_link: b2}", "tip_link: b2, tip_point: [0, x, 0]}"),
                              "'fingers[1].tip_point'"),
    "abduction_joints_string": (GOOD_SPEC + "abduction_joints: ja1\n", "'abduction_joints'"),
    "excluded_links_mapping": (GOOD_SPEC + "excluded_links: {a1: true}\n", "'excluded_links'"),
    "open_q_word": (GOOD_SPEC + "open_q: {ja1: open}\n", "'open_q.ja1'"),
    "open_q_list": (GOOD_SPEC + "open_q: [0, 0]\n", "'open_q'"),
    "squeeze_default_short": (GOOD_SPEC + "squeeze_link_dir: {default: [0, 1]}\n", "'squeeze_link_dir.default'"),
    "squeeze_overrides_list": (GOOD_SPEC + "squeeze_link_dir: {overrides: [ja1]}\n", "'squeeze_link_dir.overrides'"),
    "squeeze_link_dir_number": (GOOD_SPEC + "squeeze_link_dir: 1\n", "'squeeze_link_dir'"),
    "contact_candidates_flat": (GOOD_SPEC + "contact_candidates: {a1: [0, 0, 0]}\n", "'contact_candidates.a1[0]'"),
    "contact_candidates_number": (GOOD_SPEC + "contact_candidates: {a1: 3}\n", "'contact_candidates.a1'"),
    "ablations_number": (GOOD_SPEC + "ablations: 1\n", "'ablations'"),
    "reference_string": (GOOD_SPEC + "reference: other.urdf\n", "'reference'"),
    "urdf_list": ("name: toy\nurdf: [hand.urdf]\n" + FINGERS, "'urdf'"),
}


@pytest.mark.parametrize("case", sorted(BAD_FIELDS))
def test_spec_field_of_wrong_type_is_one_line_error(capsys, tmp_path, case):
    text, field = BAD_FIELDS[case]
    write(tmp_path, GOOD_URDF)
    spec = write(tmp_path, text, "spec.yaml")
    with pytest.raises(HandError) as exc:
        load_spec(spec)
    assert str(exc.value).startswith(f"{spec}: ") and f"field {field}" in str(exc.value)
    code, _, err = cli(capsys, "hands", "check", str(spec))
    one_line_error(code, err, "spec.yaml", f"field {field}")
    code, _, err = cli(capsys, "hands", "add", "toyfield", "--urdf", str(tmp_path / "hand.urdf"), "--spec", str(spec))
    one_line_error(code, err, "spec.yaml", f"field {field}")
    assert user_hands(tmp_path) == []


def test_spec_yaml_numbers_and_names_still_read(tmp_path):
    """What YAML gives for ordinary specs keeps working: bare-number joint names (LEAP's '1'),
    exponents PyYAML leaves as strings (1e-3), empty fields."""
    write(tmp_path, GOOD_URDF)
    spec = write(tmp_path, GOOD_SPEC + "palm_frame: {xyz: [1e-3, 0, 0.01]}\nopen_q: {ja1: 2e-1}\n"
                 "abduction_joints:\nexcluded_links: []\nsqueeze_link_dir: {default: [0, 0, 1]}\n", "spec.yaml")
    s = load_spec(spec)
    assert s.palm_xyz == (0.001, 0.0, 0.01) and s.open_q == {"ja1": 0.2}
    assert s.abduction_joints == () and s.excluded_links == ()
    assert HandModel(s).dof == 4


# ---- D7: ablations naming an unknown finger; a broken user hand breaks nothing else --------------
ABL_SPEC = "name: toyabl\nurdf: hand.urdf\n" + FINGERS + "ablations: [F9]\n"


def test_spec_ablation_of_unknown_finger_is_rejected(capsys, tmp_path):
    urdf = write(tmp_path, GOOD_URDF)
    spec = write(tmp_path, ABL_SPEC, "spec.yaml")
    with pytest.raises(HandError) as exc:
        load_spec(spec)
    assert str(spec) in str(exc.value) and "unknown finger 'F9'" in str(exc.value)
    assert "F1 (a), F2 (b)" in str(exc.value)
    code, _, err = cli(capsys, "hands", "check", str(spec))
    one_line_error(code, err, "spec.yaml", "ablations", "unknown finger 'F9'")
    code, _, err = cli(capsys, "hands", "add", "toyabl", "--urdf", str(urdf), "--spec", str(spec))
    one_line_error(code, err, "spec.yaml", "ablations", "unknown finger 'F9'")
    assert user_hands(tmp_path) == []
    # the same finger twice (by id and by name), or any ablation of a one-finger hand, neither
    spec.write_text(ABL_SPEC.replace("ablations: [F9]", "ablations: [F1, a]"))
    code, _, err = cli(capsys, "hands", "check", str(spec))
    one_line_error(code, err, "spec.yaml", "finger F1 is listed twice")
    spec.write_text("name: one\nurdf: hand.urdf\nfingers:\n  - {root_joint: ja1, tip_link: a2}\nablations: [F1]\n")
    code, _, err = cli(capsys, "hands", "check", str(spec))
    one_line_error(code, err, "spec.yaml", "ablations", "one finger")


def plant_user_hand(tmp_path: Path, name: str, spec_text: str) -> Path:
    """A hand in the user-hands folder as an older version or a hand edit may have left it."""
    urdf = tmp_path / "hand.urdf"
    if not urdf.exists():
        urdf.write_text(GOOD_URDF)
    out = tmp_path / "user-hands" / name / "spec.yaml"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(spec_text.replace("urdf: hand.urdf", f"urdf: {urdf}"))
    return out


def test_broken_user_hand_does_not_break_other_hands(capsys, tmp_path):
    broken = plant_user_hand(tmp_path, "toyabl", ABL_SPEC)
    good = tmp_path / "good.yaml"
    good.write_text(GOOD_SPEC)
    code, _, err = cli(capsys, "hands", "add", "toygood", "--urdf", str(tmp_path / "hand.urdf"), "--spec", str(good))
    assert code == 0, err

    # resolving and loading other hands works (a warning names the broken file, once)
    assert registry.hand_names("base") == ["allegro", "barrett", "leap", "shadow"]
    assert registry.hand_names("allegro") == ["allegro"]
    assert registry.hand_names("user") == ["toygood"]
    assert "toyabl" not in registry.hand_names("all") and "allegro_wo_f1" in registry.hand_names("all")
    assert registry.load_hand("allegro").dof == 16
    assert registry.load_hand("toygood_wo_f1").dof == 2
    err = capsys.readouterr().err
    assert err.count(str(broken)) == 1 and "unknown finger 'F9'" in err

    # the broken hand itself: the clear error naming its file
    for name in ("toyabl", "toyabl_wo_f1"):
        with pytest.raises(HandError) as exc:
            registry.load_hand(name)
        assert str(exc.value).startswith(f"{broken}: ") and "unknown finger 'F9'" in str(exc.value)
        code, _, err = cli(capsys, "hands", "show", name)
        one_line_error(code, err, str(broken), "unknown finger 'F9'")

    # hands list: the good hands, and the broken one marked with its error
    code, out, err = cli(capsys, "hands", "list", "--json")
    assert code == 0, err
    rows = {r["name"]: r for r in json.loads(out)}
    assert rows["allegro"]["dof"] == 16 and rows["toygood"]["dof"] == 4 and "toygood_wo_f1" not in rows
    assert rows["toyabl"]["kind"] == "user" and str(broken) in rows["toyabl"]["error"]
    code, out, err = cli(capsys, "hands", "list")
    assert code == 0, err
    assert "shadow_wo_f4" in out and "toygood" in out and "toyabl" in out and "broken" in out
    assert str(broken) in err and "unknown finger 'F9'" in err and "Traceback" not in err

    # and it can be removed
    code, _, err = cli(capsys, "hands", "remove", "toyabl")
    assert code == 0, err
    code, out, err = cli(capsys, "hands", "list")
    assert code == 0 and "toyabl" not in out and err == ""


def test_user_hand_whose_urdf_went_missing_does_not_break_list(capsys, tmp_path):
    spec = plant_user_hand(tmp_path, "toygone", "name: toygone\nurdf: hand.urdf\n" + FINGERS)
    (tmp_path / "hand.urdf").unlink()
    assert registry.hand_names("base") == ["allegro", "barrett", "leap", "shadow"]
    code, out, err = cli(capsys, "hands", "list", "--json")
    assert code == 0, err
    rows = {r["name"]: r for r in json.loads(out)}
    assert rows["barrett"]["dof"] == 4 and "URDF file not found" in rows["toygone"]["error"]
    code, _, err = cli(capsys, "hands", "show", "toygone")
    one_line_error(code, err, "hand.urdf", "URDF file not found")
    assert spec.is_file()


# ---- D8: duplicate fingers --------------------------------------------------------------------
DUPLICATES = {
    "same_id": (GOOD_SPEC.replace("id: F2", "id: F1"), "fingers[1].id 'F1' is already fingers[0].id"),
    "same_id_other_case": (GOOD_SPEC.replace("id: F2", "id: f1"), "fingers[1].id 'f1' is already fingers[0].id"),
    "same_name": (GOOD_SPEC.replace("name: b", "name: a"), "fingers[1].name 'a' is already fingers[0].name"),
    "name_is_other_id": (GOOD_SPEC.replace("name: b", "name: F1"), "fingers[1].name 'F1' is already fingers[0].id"),
    "same_root_joint": (GOOD_SPEC.replace("root_joint: jb1, tip_link: b2", "root_joint: ja1, tip_link: a2"),
                        "have the same root_joint 'ja1'"),
}


@pytest.mark.parametrize("case", sorted(DUPLICATES))
def test_duplicate_fingers_are_rejected(capsys, tmp_path, case):
    text, needle = DUPLICATES[case]
    urdf = write(tmp_path, GOOD_URDF)
    spec = write(tmp_path, text, "spec.yaml")
    with pytest.raises(HandError) as exc:
        HandModel(load_spec(spec))
    assert str(spec) in str(exc.value) and needle in str(exc.value)
    code, _, err = cli(capsys, "hands", "check", str(spec))
    one_line_error(code, err, "spec.yaml", needle)
    code, _, err = cli(capsys, "hands", "add", "toydup", "--urdf", str(urdf), "--spec", str(spec))
    one_line_error(code, err, "spec.yaml", needle)
    assert user_hands(tmp_path) == []


def test_overlapping_fingers_are_rejected(capsys, tmp_path):
    """A finger rooted inside another finger (ja2 is below ja1) is the same finger twice."""
    write(tmp_path, GOOD_URDF)
    spec = write(tmp_path, GOOD_SPEC.replace("root_joint: jb1, tip_link: b2", "root_joint: ja2, tip_link: a2"),
                 "spec.yaml")
    code, _, err = cli(capsys, "hands", "check", str(spec))
    one_line_error(code, err, "spec.yaml", "fingers F1 and F2 overlap")


def test_duplicate_finger_ids_rejected_for_specs_built_in_python(tmp_path):
    urdf = write(tmp_path, GOOD_URDF)
    spec = registry.default_spec("toy", urdf)
    f1 = spec.fingers[0]
    twin = FingerSpec(id=f1.id, name="twin", root_joint=spec.fingers[1].root_joint, tip_link=spec.fingers[1].tip_link)
    with pytest.raises(HandError, match="fingers\\[1\\].id 'F1' is already fingers\\[0\\].id"):
        HandModel(spec.replace(fingers=(f1, twin)))


# ---- D9: a wrong root_link --------------------------------------------------------------------
def test_root_link_that_is_not_a_link(capsys, tmp_path):
    urdf = write(tmp_path, GOOD_URDF)
    spec = write(tmp_path, GOOD_SPEC + "root_link: base_link\n", "spec.yaml")
    with pytest.raises(HandError) as exc:
        HandModel(load_spec(spec))
    msg = str(exc.value)
    assert "root_link 'base_link' is not a link of hand.urdf" in msg and "palm, a1, a2" in msg
    assert "finger root joints" not in msg
    for args in (("check", str(spec)), ("add", "toyroot", "--urdf", str(urdf), "--spec", str(spec))):
        code, _, err = cli(capsys, "hands", *args)
        one_line_error(code, err, "spec.yaml", "root_link 'base_link' is not a link of hand.urdf", "palm, a1")
    assert user_hands(tmp_path) == []


def test_root_link_above_no_finger(capsys, tmp_path):
    """root_link names a real link that is not the hand's root: the fingers' joints are in the
    URDF, so the message must not say they are not."""
    write(tmp_path, GOOD_URDF)
    spec = write(tmp_path, GOOD_SPEC + "root_link: a1\n", "spec.yaml")
    code, _, err = cli(capsys, "hands", "check", str(spec))
    line = one_line_error(code, err, "spec.yaml", "ja1, jb1 are in hand.urdf but not below root_link 'a1'",
                          "root link is 'palm'")
    assert "not in hand.urdf" not in line


def test_missing_finger_joint_reported_alone(capsys, tmp_path):
    """Only the joints really missing are reported as missing (not those merely cut off)."""
    write(tmp_path, GOOD_URDF)
    spec = write(tmp_path, GOOD_SPEC.replace("root_joint: jb1", "root_joint: jX") + "root_link: a1\n", "spec.yaml")
    code, _, err = cli(capsys, "hands", "check", str(spec))
    line = one_line_error(code, err, "spec.yaml")
    assert line.endswith("finger root joints not in hand.urdf: jX"), line
