"""CMapDataset import: a tiny file in the dataset's exact layout round-trips by FK."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from ggn_bench.data.cmap import import_cmap, read_cmap, reference_model
from ggn_bench.data.format import GraspDataset
from ggn_bench.errors import GGNError
from ggn_bench.geometry import pose_to_matrix
from ggn_bench.hands import get_spec, load_hand

OFFSET = np.array([0.01, -0.02, 0.03])  # source frame -> object frame of the stub asset


def _lookup(cmap_id: str):
    return f"cmap/{cmap_id}", "stubhash", 1.0, OFFSET


def _cmap_q(hand_name: str, hand_source, n: int, rng) -> tuple[np.ndarray, object]:
    """Random grasps as CMapDataset stores them: 6 virtual joints + reference joints (URDF order)."""
    hand = load_hand(hand_name)
    ref = reference_model(get_spec(hand_name), hand_source)
    q = hand.random_q(n, seed=int(rng.integers(1000)))
    full = dict(zip(hand.movable_joint_names, hand.full_q(torch.as_tensor(q)).numpy().T))
    qr = np.stack([full.get(j, np.zeros(n)) for j in ref.actuated_joint_names], axis=1)  # wrist: 0
    virtual = np.concatenate([rng.uniform(-0.2, 0.2, (n, 3)), rng.uniform(-np.pi, np.pi, (n, 3))], axis=1)
    return np.concatenate([virtual, qr], axis=1), ref


def _reference_frames(ref, q_cmap: np.ndarray) -> np.ndarray:
    """Link positions the original placed, with an independent Euler implementation (scipy)."""
    T = np.tile(np.eye(4), (len(q_cmap), 1, 1))
    T[:, :3, :3] = Rotation.from_euler("XYZ", q_cmap[:, 3:6]).as_matrix()  # upper case: intrinsic
    T[:, :3, 3] = q_cmap[:, :3]
    return ref.forward_kinematics(torch.as_tensor(q_cmap[:, 6:]), torch.as_tensor(T)).numpy()


@pytest.mark.shared_data
def test_cmap_import_round_trips_by_fk(tmp_path, reference_hands):
    rng = np.random.default_rng(0)
    q_allegro, ref_allegro = _cmap_q("allegro", reference_hands, 4, rng)
    q_barrett, ref_barrett = _cmap_q("barrett", reference_hands, 3, rng)
    broken = q_barrett[:1].copy()
    broken[0, 6 + list(ref_barrett.actuated_joint_names).index("bh_j33_joint")] += 0.5  # breaks the mimic
    metadata = [(torch.tensor(q), "contactdb+apple", "allegro") for q in q_allegro]
    metadata += [(torch.tensor(q), "contactdb+apple", "barrett") for q in np.concatenate([q_barrett, broken])]
    metadata += [(torch.zeros(6 + 9), "contactdb+apple", "ezgripper")]
    path = tmp_path / "cmap_dataset.pt"
    torch.save({"metadata": metadata}, path)

    report = import_cmap(path, tmp_path / "out", reference_hands, object_lookup=_lookup)
    assert report.read == 9 and report.written == 7
    assert report.rejected_fk["barrett"] == 1 and report.unknown_robot["ezgripper"] == 1

    ds = GraspDataset(tmp_path / "out")
    for name, q_src, ref in (("allegro", q_allegro, ref_allegro), ("barrett", q_barrett, ref_barrett)):
        df = ds.load(name, "cmap/contactdb+apple")
        assert list(df["source"].unique()) == ["import:cmap"] and len(df) == len(q_src)
        hand = load_hand(name)
        palm = pose_to_matrix(torch.as_tensor(np.stack(df["palm_pose"].to_numpy())))
        palm[:, :3, 3] -= torch.as_tensor(OFFSET)  # back to the mesh file's frame
        ours = hand.forward_kinematics(torch.as_tensor(np.stack(df["q"].to_numpy())),
                                       hand.root_pose_from_palm(palm)).numpy()
        theirs = _reference_frames(ref, q_src)
        idx = [(hand.link_names.index(lk), ref.link_names.index(lk)) for lk in hand.link_names]
        err = np.linalg.norm(ours[:, [a for a, _ in idx], :3, 3] - theirs[:, [b for _, b in idx], :3, 3], axis=-1)
        assert err.max() < 1e-3, f"{name}: a link is {1000 * err.max():.3f} mm from where the original put it"


@pytest.mark.shared_data
def test_cmap_shadow_folds_the_wrist_into_the_palm(tmp_path, reference_hands):
    rng = np.random.default_rng(1)
    q, ref = _cmap_q("shadow", reference_hands, 3, rng)
    wrist = [list(ref.actuated_joint_names).index(j) for j in ("WRJ2", "WRJ1")]
    q[:, [6 + k for k in wrist]] = rng.uniform(-0.4, 0.2, (3, 2))
    path = tmp_path / "cmap_dataset.pt"
    torch.save({"metadata": [(torch.tensor(x), "ycb+pear", "shadowhand") for x in q]}, path)
    report = import_cmap(path, tmp_path / "out", reference_hands, object_lookup=_lookup)
    assert report.written == 3 and report.rejected_fk["shadow"] == 0
    assert report.max_error_m["shadow"] < 1e-3


def test_cmap_file_layout_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.pt"
    torch.save({"metadata": [(torch.zeros(3), 5, "allegro")]}, bad)
    with pytest.raises(GGNError, match="metadata\\[0\\]"):
        read_cmap(bad)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(GGNError, match="junk.pt: not a readable torch file"):
        read_cmap(junk)
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(GGNError, match="'metadata'"):
        read_cmap(tmp_path / "list.pt")


@pytest.mark.shared_data
def test_import_cmap_cli(tmp_path, reference_hands, monkeypatch, capsys):
    from ggn_bench.cli import main as cli_main
    from ggn_bench.data import cmap

    q, _ = _cmap_q("allegro", reference_hands, 2, np.random.default_rng(2))
    path = tmp_path / "cmap_dataset.pt"
    torch.save({"metadata": [(torch.tensor(x), "contactdb+apple", "allegro") for x in q]}, path)
    monkeypatch.setattr(cmap, "default_object_lookup", _lookup)
    cli_main(["data", "import-cmap", str(path), "--out", str(tmp_path / "out"), "--hand-source", str(reference_hands)])
    err = capsys.readouterr().err
    assert "wrote 2 of 2 grasps" in err and "allegro: max FK error" in err
    cli_main(["data", "stats", str(tmp_path / "out"), "--json"])
    doc = __import__("json").loads(capsys.readouterr().out)
    assert doc["hands"][0]["source"] == "import:cmap" and doc["hands"][0]["sim_success_pct"] is None
